"""tirebench_params: setup through the shared ament_python template.

ament_python_setup.py is a symbolic link to tools/ament_python_setup.py (one
text for every package; its docstring says how colcon and pip install them).
Name, version and description come from package.xml.
"""

try:
    from ament_python_setup import ament_python_setup
except ModuleNotFoundError as error:  # a copy of the package that lost the link
    raise SystemExit(
        "ament_python_setup.py (a link to tools/ament_python_setup.py) is missing: build from "
        "the repository, or copy the package with links resolved (cp -rL)"
    ) from error

ament_python_setup(
    __file__,
)
