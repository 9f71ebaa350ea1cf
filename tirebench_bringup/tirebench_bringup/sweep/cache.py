"""The sweep's result cache: one file per run, keyed by its full spec and the installed sources.

The key of a run is the SHA-256 of

- the run's canonical spec (every axis, gain, limit and parameter it sets), the control
  period and the verdict's share rule;
- the content of every file the run names (a maneuver set, parameter set or friction
  preset given as a path);
- the installed sources and data of the code a run executes: every file of
  ``tirebench_plant``, ``tirebench_trajectory`` and ``tirebench_control`` as installed
  (the version number does not change between commits, the files do — shipped parameter
  sets and maneuver sets included), and of ``tirebench_bringup`` the modules a run's row
  comes from (:data:`BRINGUP_RUN_MODULES`: the verdict policy and the sweep's spec, bench,
  run, row and cache modules).  The launcher, the recorder and the sweep's engine, table and
  report code do not change a run's result, so editing them re-runs nothing.

A result is written (to a temporary name, then renamed) as soon as the engine has it, so
a sweep stopped at any point keeps every finished run.  Rows of runs that raised are
cached too (the same sources raise again); a run lost with its worker is not a result.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import math
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from tirebench_bringup.sweep.rows import Row
from tirebench_bringup.sweep.spec import RunSpec

SOURCE_PACKAGES = ("tirebench_plant", "tirebench_trajectory", "tirebench_control")
BRINGUP_RUN_MODULES = (
    "verdict.py",
    "sweep/__init__.py",
    "sweep/names.py",
    "sweep/spec.py",
    "sweep/bench.py",
    "sweep/runs.py",
    "sweep/rows.py",
    "sweep/cache.py",
)
FILE_AXES = ("maneuver_set", "parameter_set", "plant_friction", "controller_friction")


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """SHA-256 over the installed files of :data:`SOURCE_PACKAGES` (paths and contents)."""
    digest = hashlib.sha256()
    for package in SOURCE_PACKAGES:
        spec = importlib.util.find_spec(package)
        if spec is None or not spec.submodule_search_locations:
            digest.update(f"{package}: missing".encode())
            continue
        root = Path(next(iter(spec.submodule_search_locations)))
        for path in sorted(root.rglob("*")):
            if path.is_dir() or "__pycache__" in path.parts or path.suffix == ".pyc":
                continue
            digest.update(f"{package}/{path.relative_to(root).as_posix()}\0".encode())
            digest.update(hashlib.sha256(path.read_bytes()).digest())
    bringup = Path(__file__).resolve().parent.parent
    for name in BRINGUP_RUN_MODULES:
        digest.update(f"tirebench_bringup/{name}\0".encode())
        digest.update(hashlib.sha256((bringup / name).read_bytes()).digest())
    return digest.hexdigest()


def run_key(run: RunSpec, control_period: float, max_share: float) -> str:
    """The cache key of a run (module docstring)."""
    files = {}
    for axis in FILE_AXES:
        value = run.values.get(axis, "")
        if value and os.path.isfile(value):
            files[axis] = hashlib.sha256(Path(value).read_bytes()).hexdigest()
    text = json.dumps(
        {
            "run": run.canonical(),
            "files": files,
            "control_period": repr(float(control_period)),
            "max_share": repr(float(max_share)),
            "sources": source_digest(),
        },
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _plain(value: object) -> object:
    """``value`` as JSON holds it: numpy scalars as Python ones, NaN as null."""
    if isinstance(value, (np.floating, float)):
        number = float(value)
        return None if math.isnan(number) else number
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


class ResultCache:
    """``DIR/cache/<key>.json`` (the row) and ``DIR/series/<key>.parquet`` (kept series)."""

    def __init__(self, directory: Path) -> None:
        self.rows = directory / "cache"
        self.series = directory / "series"
        self.rows.mkdir(parents=True, exist_ok=True)

    def get(self, key: str, need_series: bool = False) -> Row | None:
        """The cached row of ``key`` (NaN where the JSON holds null); None when there is none,
        or when ``need_series`` and its series were not kept."""
        path = self.rows / f"{key}.json"
        try:
            row: Row = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None  # missing, or cut short by a crash while writing: run it again
        if need_series and row.get("status") == "ok" and not self.series_path(key).is_file():
            return None
        return {
            k: (math.nan if v is None and k not in ("feasible",) else v) for k, v in row.items()
        }

    def series_path(self, key: str) -> Path:
        return self.series / f"{key}.parquet"

    def put(self, key: str, row: Row) -> None:
        """Write ``row`` (its ``series``, when kept, to their Parquet file), each whole, then
        renamed into place."""
        series = row.pop("series", None)
        if isinstance(series, dict):
            self.series.mkdir(parents=True, exist_ok=True)
            table = pa.table({k: pa.array(np.asarray(v, dtype=float)) for k, v in series.items()})
            partial = self.series / f".{key}.parquet.partial"
            pq.write_table(table, partial)
            os.replace(partial, self.series_path(key))
        partial_row = self.rows / f".{key}.json.partial"
        partial_row.write_text(json.dumps(_plain(row), sort_keys=True), encoding="utf-8")
        os.replace(partial_row, self.rows / f"{key}.json")
