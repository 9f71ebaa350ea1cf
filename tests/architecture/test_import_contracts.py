"""The import contracts of .importlinter hold on this checkout, and they bite.

``lint-imports`` runs on the packages' source directories (as ``./run lint`` does), once on
the checkout as it is — every contract kept — and once on a copy of the packages into which
one forbidden import of each kind was written: each must break the contract meant to catch
it, naming the import.  A contract that cannot fail would pass here too, so the second run is
what shows the first one means something.
"""

from __future__ import annotations

import configparser
import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pytest
from architecture.product_tree import REPO_ROOT, package_names, package_source_roots

CONFIG = REPO_ROOT / ".importlinter"
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def _contracts() -> configparser.ConfigParser:
    parser = configparser.ConfigParser()
    parser.read(CONFIG, encoding="utf-8")
    return parser


def contract_name(contract_id: str) -> str:
    return _contracts()[f"importlinter:contract:{contract_id}"]["name"]


def contract_modules(contract_id: str, option: str) -> list[str]:
    value = _contracts()[f"importlinter:contract:{contract_id}"][option]
    return [line.strip() for line in value.splitlines() if line.strip()]


def run_lint_imports(source_roots: Sequence[Path], cwd: Path) -> subprocess.CompletedProcess[str]:
    """lint-imports with ``source_roots`` first on the path, without cache or logo."""
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(str(root) for root in source_roots)
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache", "--no-logo", str(CONFIG)],
        cwd=cwd,
        env=environment,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def broken_contracts(output: str) -> dict[str, str]:
    """Contract name → the text of its report, for every contract the output reports broken."""
    _, found, reports = output.partition("Broken contracts\n----------------\n")
    if not found:
        return {}
    lines = reports.splitlines()
    headers = [
        index
        for index in range(len(lines) - 1)
        if lines[index].strip()
        and re.fullmatch(r"-+", lines[index + 1])
        and len(lines[index + 1]) == len(lines[index])
    ]
    sections = {}
    for position, start in enumerate(headers):
        end = headers[position + 1] if position + 1 < len(headers) else len(lines)
        sections[lines[start]] = "\n".join(lines[start + 2 : end])
    return sections


def test_the_checkout_keeps_every_contract(tmp_path: Path) -> None:
    completed = run_lint_imports(package_source_roots(), cwd=tmp_path)
    assert completed.returncode == 0, (
        "import contracts broken (.importlinter):\n" + completed.stdout + completed.stderr
    )


@dataclass(frozen=True)
class ForbiddenImport:
    """One import written at the end of a module of the copy, and what must report it."""

    module: str
    statement: str
    contract_ids: tuple[str, ...]
    reported: str

    @property
    def path(self) -> Path:
        package = self.module.split(".")[0]
        return Path(package, *self.module.split(".")).with_suffix(".py")


FORBIDDEN_IMPORTS = (
    ForbiddenImport(
        "tirebench_bag.writer",
        "import tirebench_bringup.report",
        ("bag-standalone", "layers"),
        "tirebench_bag.writer -> tirebench_bringup.report",
    ),
    ForbiddenImport(
        "tirebench_model.dynamics",
        "import rclpy",
        ("ros-free",),
        "tirebench_model.dynamics -> rclpy",
    ),
    ForbiddenImport(
        "tirebench_control.metrics",
        "import tirebench_control.controller_node",
        ("ros-free",),
        "tirebench_control.metrics -> tirebench_control.controller_node",
    ),
    ForbiddenImport(
        "tirebench_node.topic_names",
        "import tirebench_model.kinematics",
        ("node-layer-no-physics",),
        "tirebench_node.topic_names -> tirebench_model.kinematics",
    ),
    ForbiddenImport(
        "tirebench_params.ranges",
        "import tirebench_params.parameter_file",
        ("acyclic",),
        "No cycles are allowed in tirebench_params.",
    ),
)


@pytest.fixture(scope="module")
def broken_copy_report(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str]:
    """(exit status, output) of lint-imports on a copy of the packages with FORBIDDEN_IMPORTS."""
    copy = tmp_path_factory.mktemp("packages")
    for name in package_names():
        shutil.copytree(
            REPO_ROOT / name / name,
            copy / name / name,
            ignore=shutil.ignore_patterns("__pycache__"),
        )
    for forbidden in FORBIDDEN_IMPORTS:
        target = copy / forbidden.path
        assert target.is_file(), f"{forbidden.module} is not in the checkout any more"
        with target.open("a", encoding="utf-8") as module:
            module.write(f"\n{forbidden.statement}  # written by the architecture test\n")
    completed = run_lint_imports([copy / name for name in package_names()], cwd=copy)
    return completed.returncode, completed.stdout + completed.stderr


@pytest.mark.parametrize(
    "forbidden", FORBIDDEN_IMPORTS, ids=[f.module + "->" + f.statement for f in FORBIDDEN_IMPORTS]
)
def test_a_forbidden_import_breaks_its_contract(
    forbidden: ForbiddenImport, broken_copy_report: tuple[int, str]
) -> None:
    status, output = broken_copy_report
    assert status != 0, "lint-imports passed a tree with forbidden imports:\n" + output
    broken = broken_contracts(output)
    for contract_id in forbidden.contract_ids:
        name = contract_name(contract_id)
        assert name in broken, f"contract {name!r} not reported broken:\n{output}"
        assert forbidden.reported in broken[name], (
            f"contract {name!r} does not name {forbidden.reported!r}:\n{broken[name]}"
        )


#: External top-level packages that are ROS: the client library and its tools, interfaces.
_ROS_PACKAGE = re.compile(
    r"(rclpy|rpyutils|rosidl_\w+|rmw\w*|launch\w*|ament_\w+|rosbag2\w*|tf2\w*|\w+_msgs|\w+_srvs"
    r"|\w+_interfaces)"
)

_EXTERNALS_PROBE = r"""
import json, sys
import grimp
packages = sys.argv[1:]
graph = grimp.build_graph(*packages, include_external_packages=True, cache_dir=None)
print(json.dumps(sorted(m for m in graph.modules if m.split(".")[0] not in packages)))
"""


def product_externals() -> list[str]:
    """The external top-level packages the product imports (grimp, from the checkout)."""
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(str(root) for root in package_source_roots())
    completed = subprocess.run(
        [sys.executable, "-c", _EXTERNALS_PROBE, *package_names()],
        env=environment,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    externals: list[str] = json.loads(completed.stdout)
    return externals


def test_every_ros_package_the_product_imports_is_forbidden_to_the_libraries() -> None:
    # import-linter's wildcards replace whole names (no "*_msgs"), so the ROS packages are
    # listed one by one; a new one the product starts to import must join the list.
    ros = {name for name in product_externals() if _ROS_PACKAGE.fullmatch(name)}
    assert "rclpy" in ros, sorted(ros)
    forbidden = set(contract_modules("ros-free", "forbidden_modules"))
    assert ros <= forbidden, (
        "ROS packages the product imports that the ros-free contract does not forbid "
        f"(add them to .importlinter): {sorted(ros - forbidden)}"
    )


def test_the_node_side_is_declared_once() -> None:
    # A node module is both forbidden to the libraries and free to import ROS: the two lists
    # of the ros-free contract must name the same modules.
    internal = {
        name
        for name in contract_modules("ros-free", "forbidden_modules")
        if name.split(".")[0] in package_names()
    }
    allowed = {
        line.split("->")[0].strip().removesuffix(".**")
        for line in contract_modules("ros-free", "allowed_imports")
    }
    assert internal == allowed, (
        f"forbidden but not allowed to import: {sorted(internal - allowed)}; "
        f"allowed but not forbidden: {sorted(allowed - internal)}"
    )


def test_every_package_is_checked() -> None:
    # A package added to the repository must join the contracts, or they say nothing about it.
    packages = set(package_names())
    roots = {
        line.strip()
        for line in _contracts()["importlinter"]["root_packages"].splitlines()
        if line.strip()
    }
    layered = {
        name.strip()
        for layer in contract_modules("layers", "layers")
        for name in re.split(r"[|:]", layer)
    }
    acyclic = set(contract_modules("acyclic", "ancestors"))
    assert roots == packages, f"root_packages differ from the packages: {sorted(roots ^ packages)}"
    assert layered == packages, f"layers differ from the packages: {sorted(layered ^ packages)}"
    assert acyclic == packages, f"acyclic ancestors differ: {sorted(acyclic ^ packages)}"
