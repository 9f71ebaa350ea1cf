"""Malformed parameter files for the reader, node and CLI tests (issue 14)."""

from __future__ import annotations

from pathlib import Path

#: Malformed parameter files: (name, content, the key the error must name).
MALFORMED = {
    "not_yaml": (b"/**:\n  ros__parameters:\n    tire_radius: [0.12,\n    name: : x\n", "line "),
    "binary": (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "(file)"),
    "latin1": ("/**:\n  ros__parameters:\n    name: caf\xe9\n".encode("latin-1"), "(file)"),
    "list": (b"- tire_radius: 0.12\n- name: bench\n", "(top level)"),
    "empty": (b"# nothing but a comment\n", "(file)"),
    "no_ros_parameters": (b"/**:\n  tire_radius: 0.12\n", "/**"),
    "null_value": (b"/**:\n  ros__parameters:\n    supply_voltage:\n", "supply_voltage"),
    "mixed_list": (b"/**:\n  ros__parameters:\n    topics: [a, 1]\n", "topics"),
    # YAML would keep the second value silently.
    "duplicate_key": (
        b"/**:\n  ros__parameters:\n    roller_inertia: 0.389\n    roller_inertia: 0.5\n",
        "'roller_inertia' is given twice",
    ),
    # A recursive alias recursed without end (RecursionError) in whatever walked it.
    "recursive_alias": (b"/**:\n  ros__parameters:\n    topics: &t [*t]\n", "alias *t"),
}


def write_malformed(directory: Path) -> dict[str, tuple[Path, str]]:
    files = {}
    for name, (content, key) in MALFORMED.items():
        path = directory / f"{name}.yaml"
        path.write_bytes(content)
        files[name] = (path, key)
    return files
