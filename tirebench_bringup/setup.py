"""tirebench_bringup: The tirebench launcher, MCAP recording in rosbag2 layout, replay, analysis
and introspection tools.

An ament_python package that installs two ways (see README, "Installing"):
- colcon (a Jazzy install): setup.cfg sends the node console scripts to
  lib/tirebench_bringup/, where `ros2 run` looks.
- pip into a venv whose ROS comes from PyPI: pip ignores setup.cfg's
  install_scripts, so the wheel carries, as data files, one small launcher per
  node in lib/tirebench_bringup/ that starts the interpreter of the environment it is
  installed in (by a path relative to itself, whatever PATH says).
"""

import sys
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "tirebench_bringup"
# ros2 run tirebench_bringup <executable>  ->  module whose main() runs the node
EXECUTABLES = {
    "recorder_node": "tirebench_bringup.recorder_node",
    "live_view_node": "tirebench_bringup.live_view_node",
    "tirebench": "tirebench_bringup.cli",
}
HERE = Path(__file__).resolve().parent


def _wheel_node_launchers() -> list[str]:
    """Write the lib/tirebench_bringup/<executable> launchers a pip install needs."""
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
    # The Foxglove layout of the live view and of bags (README, "Watching a run live").
    (f"share/{PACKAGE}/layouts", [f"{PACKAGE}/layouts/tirebench_live.json"]),
]
if _building_wheel:
    data_files.append((f"lib/{PACKAGE}", _wheel_node_launchers()))
    console_scripts = ["tirebench = tirebench_bringup.cli:main"]  # on the venv's PATH
else:
    console_scripts = [f"{exe} = {module}:main" for exe, module in EXECUTABLES.items()]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={PACKAGE: ["**/*.yaml", "**/*.csv", "**/*.msg", "layouts/*.json"]},
    data_files=data_files,
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="tirebench developers",
    maintainer_email="tirebench@example.com",
    description="The tirebench launcher, MCAP recording in rosbag2 layout, replay, analysis and "
    "introspection tools.",
    license="Apache-2.0",
    entry_points={"console_scripts": console_scripts},
)
