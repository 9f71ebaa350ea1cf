"""tirebench_plant: The tire-roller bench model (friction models, motor, roller), the simulated
plant node and the hardware driver.

An ament_python package that installs two ways (see README, "Installing"):
- colcon (a Jazzy install): setup.cfg sends the node console scripts to
  lib/tirebench_plant/, where `ros2 run` looks.
- pip into a venv whose ROS comes from PyPI: pip ignores setup.cfg's
  install_scripts, so the wheel carries, as data files, one small launcher per
  node in lib/tirebench_plant/ that starts the interpreter of the environment it is
  installed in (by a path relative to itself, whatever PATH says).
"""

import sys
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "tirebench_plant"
# ros2 run tirebench_plant <executable>  ->  module whose main() runs the node
EXECUTABLES = {
    "plant_node": "tirebench_plant.plant_node",
    "driver_node": "tirebench_plant.driver_node",
}
HERE = Path(__file__).resolve().parent


def _wheel_node_launchers() -> list[str]:
    """Write the lib/tirebench_plant/<executable> launchers a pip install needs."""
    out = HERE / "build" / "ros_executables"
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for executable, module in EXECUTABLES.items():
        path = out / executable
        path.write_text(
            "#!/bin/sh\n"
            f"# ros2 run {PACKAGE} {executable} (installed by pip): start the venv's\n"
            "# interpreter, <prefix>/bin/python, found relative to this file.\n"
            'here=$(CDPATH= cd -- "$(dirname -- "$0")" && pwd)\n'
            f'exec "$here/../../bin/python" -m {module} "$@"\n'
        )
        path.chmod(0o755)
        paths.append(str(path.relative_to(HERE)))
    return paths


_building_wheel = "bdist_wheel" in sys.argv
data_files = [
    ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
    (f"share/{PACKAGE}", ["package.xml"]),
    (
        f"share/{PACKAGE}/parameter_sets",
        sorted(
            str(p.relative_to(HERE)) for p in (HERE / PACKAGE / "parameter_sets").glob("*.yaml")
        ),
    ),
    (
        f"share/{PACKAGE}/parameter_sets/friction",
        sorted(
            str(p.relative_to(HERE))
            for p in (HERE / PACKAGE / "parameter_sets" / "friction").glob("*.yaml")
        ),
    ),
]
if _building_wheel:
    data_files.append((f"lib/{PACKAGE}", _wheel_node_launchers()))
    console_scripts: list[str] = []
else:
    console_scripts = [f"{exe} = {module}:main" for exe, module in EXECUTABLES.items()]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={PACKAGE: ["**/*.yaml", "**/*.csv", "**/*.msg"]},
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="tirebench developers",
    maintainer_email="tirebench@example.com",
    description="The tire-roller bench model (friction models, motor, roller), the simulated plant "
    "node and the hardware driver.",
    license="Apache-2.0",
    entry_points={"console_scripts": console_scripts},
)
