"""The one setup.py template of the tirebench ament_python packages.

Each package's ``setup.py`` calls :func:`ament_python_setup` with what is its
own (its node executables, the data it installs to ``share/``); the name,
version, description, maintainer and license come from its ``package.xml``,
the one place ROS tools read them from.  Every package directory holds
``ament_python_setup.py`` as a symbolic link to this file, so that each package
still builds on its own from its directory — ``colcon build`` (which runs
``setup.py`` in the package's directory, package by package) and
``pip install <package dir>`` both import the link from there — while the text
exists once.  (A copy of one package made with ``cp -rL`` or
``shutil.copytree`` carries the file itself.)

An ament_python package installs two ways (see README, "Installing"):

- colcon (a Jazzy install): the package's ``setup.cfg`` sends the node console
  scripts to ``lib/<package>/``, where ``ros2 run`` looks.
- pip into a venv whose ROS comes from PyPI: pip ignores setup.cfg's
  ``install_scripts``, so the wheel carries, as data files, one small launcher
  per node in ``lib/<package>/`` that starts the interpreter of the environment
  it is installed in (by a path relative to itself, whatever PATH says).

To make a new package use it: ``ln -s ../tools/ament_python_setup.py
<package>/ament_python_setup.py`` and a ``setup.py`` like the others'.
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ElementTree
from collections.abc import Mapping, Sequence
from pathlib import Path

from setuptools import find_packages, setup

#: Files every package ships inside its Python package (parameter sets, maneuvers, messages).
PACKAGE_DATA = ("**/*.yaml", "**/*.csv", "**/*.msg")


def _package_xml(here: Path) -> dict[str, str]:
    """name, version, description, maintainer, maintainer_email, license of ``package.xml``."""
    root = ElementTree.parse(here / "package.xml").getroot()

    def text(tag: str) -> str:
        element = root.find(tag)
        if element is None or not (element.text or "").strip():
            raise SystemExit(f"{here / 'package.xml'} has no <{tag}>")
        return " ".join((element.text or "").split())

    maintainer = root.find("maintainer")
    return {
        "name": text("name"),
        "version": text("version"),
        "description": text("description"),
        "maintainer": text("maintainer"),
        "maintainer_email": "" if maintainer is None else maintainer.get("email", ""),
        "license": text("license"),
    }


def _wheel_node_launchers(here: Path, package: str, executables: Mapping[str, str]) -> list[str]:
    """Write the lib/<package>/<executable> launchers a pip install needs."""
    out = here / "build" / "ros_executables"
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for executable, module in executables.items():
        path = out / executable
        path.write_text(
            "#!/bin/sh\n"
            f"# ros2 run {package} {executable} (installed by pip): start the venv's\n"
            "# interpreter, <prefix>/bin/python, found relative to this file.\n"
            'here=$(CDPATH= cd -- "$(dirname -- "$0")" && pwd)\n'
            f'exec "$here/../../bin/python" -m {module} "$@"\n'
        )
        path.chmod(0o755)
        paths.append(str(path.relative_to(here)))
    return paths


def _share_files(here: Path, package: str, globs: Sequence[str]) -> list[tuple[str, list[str]]]:
    """``share/<package>/<dir>`` ← the files of each glob (relative to the Python package)."""
    out = []
    for pattern in globs:
        directory = Path(pattern).parent
        files = sorted(str(p.relative_to(here)) for p in (here / package).glob(pattern))
        if not files:
            raise SystemExit(f"{package}: no file matches {pattern!r} under {here / package}")
        out.append((f"share/{package}/{directory}".rstrip("/."), files))
    return out


def ament_python_setup(
    setup_file: str,
    *,
    executables: Mapping[str, str] | None = None,
    on_path: Sequence[str] = (),
    share: Sequence[str] = (),
    package_data: Sequence[str] = (),
) -> None:
    """Run setuptools' ``setup`` for the ament_python package whose ``setup.py`` is ``setup_file``.

    Args:
        setup_file: the package's ``__file__`` (its directory is the package's).
        executables: ``ros2 run <package> <executable>`` → module whose ``main()`` runs it.
        on_path: executables that a pip install also puts on the venv's PATH
            (console scripts in ``bin/``), e.g. the ``tirebench`` CLI.
        share: globs under the Python package whose files go to
            ``share/<package>/<their directory>`` (parameter sets, maneuvers, layouts).
        package_data: globs shipped inside the Python package beyond :data:`PACKAGE_DATA`.
    """
    here = Path(setup_file).resolve().parent
    meta = _package_xml(here)
    package = meta["name"]
    executables = dict(executables or {})
    unknown = sorted(set(on_path) - set(executables))
    if unknown:
        raise SystemExit(f"{package}: on_path names no executable: {', '.join(unknown)}")
    data_files = [
        ("share/ament_index/resource_index/packages", [f"resource/{package}"]),
        (f"share/{package}", ["package.xml"]),
        *_share_files(here, package, share),
    ]
    if "bdist_wheel" in sys.argv:
        data_files.append((f"lib/{package}", _wheel_node_launchers(here, package, executables)))
        console_scripts = [f"{exe} = {executables[exe]}:main" for exe in on_path]
    else:
        console_scripts = [f"{exe} = {module}:main" for exe, module in executables.items()]
    setup(
        **meta,
        packages=find_packages(exclude=["test", "tests"]),
        package_data={package: [*PACKAGE_DATA, *package_data]},
        data_files=data_files,
        install_requires=["setuptools"],
        zip_safe=False,
        entry_points={"console_scripts": console_scripts},
    )
