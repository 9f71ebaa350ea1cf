"""No import cycle between any two modules of the product (issue 27).

.importlinter's ``acyclic_siblings`` contract finds cycles between the children of each
package; this test looks at the finest grain, the module graph itself, so it also sees a
package's ``__init__`` and one of its own modules importing each other, and cycles that run
through several packages.  The graph is grimp's (the library import-linter is built on), of
this checkout's sources, and like the contracts it counts every import statement: one inside
a function or under ``TYPE_CHECKING`` is still a dependency, and a cycle is removed by moving
code, not by hiding an import.

Each cycle is reported as its strongly connected component: the modules that all reach each
other, with the imports between them (module and line), so the report says where to cut.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

from architecture.product_tree import package_names, package_source_roots

#: Builds the graph in a fresh interpreter whose path starts with the checkout's packages (this
#: one has the installed copies imported already), and prints every product import.
_GRAPH_PROBE = r"""
import json, sys
import grimp
packages = sys.argv[1:]
graph = grimp.build_graph(*packages, include_external_packages=False, cache_dir=None)
edges = []
for importer in sorted(graph.modules):
    for imported in sorted(graph.find_modules_directly_imported_by(importer)):
        lines = sorted(
            detail["line_number"]
            for detail in graph.get_import_details(importer=importer, imported=imported)
        )
        edges.append([importer, imported, lines])
print(json.dumps({"modules": sorted(graph.modules), "edges": edges}))
"""


def product_import_graph() -> tuple[list[str], dict[str, dict[str, list[int]]]]:
    """(modules, importer → imported → line numbers) of the checkout's packages."""
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(str(root) for root in package_source_roots())
    completed = subprocess.run(
        [sys.executable, "-c", _GRAPH_PROBE, *package_names()],
        env=environment,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    graph = json.loads(completed.stdout)
    imports: dict[str, dict[str, list[int]]] = {module: {} for module in graph["modules"]}
    for importer, imported, lines in graph["edges"]:
        imports[importer][imported] = lines
    return graph["modules"], imports


def strongly_connected_components(
    modules: list[str], imports: dict[str, dict[str, list[int]]]
) -> list[list[str]]:
    """Tarjan's algorithm, iterative (the graph is deep enough to matter for recursion)."""
    index: dict[str, int] = {}
    lowlink: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0
    for root in modules:
        if root in index:
            continue
        work = [(root, iter(sorted(imports[root])))]
        index[root] = lowlink[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, successors = work[-1]
            advanced = False
            for successor in successors:
                if successor not in index:
                    index[successor] = lowlink[successor] = counter
                    counter += 1
                    stack.append(successor)
                    on_stack.add(successor)
                    work.append((successor, iter(sorted(imports[successor]))))
                    advanced = True
                    break
                if successor in on_stack:
                    lowlink[node] = min(lowlink[node], index[successor])
            if advanced:
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                lowlink[parent] = min(lowlink[parent], lowlink[node])
            if lowlink[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                components.append(sorted(component))
    return components


def test_tarjan_finds_cycles_and_only_cycles() -> None:
    imports = {"a": {"b": [1]}, "b": {"c": [1]}, "c": {"a": [1]}, "d": {"a": [1]}, "e": {"e": [1]}}
    components = strongly_connected_components(sorted(imports), imports)
    assert sorted(components) == [["a", "b", "c"], ["d"], ["e"]]


def test_no_import_cycle_between_modules() -> None:
    modules, imports = product_import_graph()
    assert len(modules) > 100, f"only {len(modules)} modules in the graph"
    cycles = [
        component
        for component in strongly_connected_components(modules, imports)
        if len(component) > 1 or component[0] in imports[component[0]]
    ]
    reports = []
    for component in cycles:
        members = set(component)
        lines = [f"  cycle of {len(component)} modules: {', '.join(component)}"]
        for importer in component:
            for imported, numbers in sorted(imports[importer].items()):
                if imported in members:
                    where = ", ".join(f"l.{n}" for n in numbers)
                    lines.append(f"    {importer} -> {imported} ({where})")
        reports.append("\n".join(lines))
    assert not cycles, (
        f"{len(cycles)} import cycles in the product (remove them by moving code):\n"
        + "\n".join(reports)
    )
