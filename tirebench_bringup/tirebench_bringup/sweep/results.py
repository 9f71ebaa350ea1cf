"""A sweep's results as data: the tidy table, its loader, figures and the Markdown report.

``DIR/results.parquet`` (pyarrow) and ``DIR/results.csv`` hold one row per run:

- ``run`` (its position in the spec's expansion) and ``run_key`` (its cache key);
- every axis column (``maneuver``, ``parameter_set``, ``plant_friction``,
  ``controller_friction``, ``controller``, ``start``, ``maneuver_set``, and each
  ``gains.*`` / ``plant.*`` / ``params.*`` the sweep sets; empty where a run has none);
- ``status`` (``ok`` ran, ``infeasible`` refused by the feasibility check, ``failed``
  raised or was lost) and ``reason``;
- ``feasible`` and ``tightest_margin`` (the feasibility check);
- the run verdict: ``verdict_valid``, ``verdict`` (its headline), ``invalidating``,
  ``first_invalid_step``, ``verdict_events`` (YAML), ``trip_reason``;
- every docs/model.md §6 metric (:func:`tirebench_bringup.sweep.rows.metric_columns`),
  over ``metrics_steps`` steps (the valid part of an invalid run; 0 and n/a when
  nothing was measured); ``steps``;
- ``notes`` (the non-conservative motor of ``bench`` among them), ``elapsed_s``.

Per-run series, when kept, are ``DIR/series/<run_key>.parquet``
(:func:`load_series`).
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from tirebench_bringup.sweep.rows import Row, metric_columns
from tirebench_bringup.sweep.spec import SweepSpec
from tirebench_bringup.whole_files import written_whole

TABLE = "results.parquet"
RESULT_COLUMNS = (
    "status",
    "reason",
    "feasible",
    "tightest_margin",
    "verdict_valid",
    "verdict",
    "invalidating",
    "first_invalid_step",
    "trip_reason",
    "steps",
    "metrics_steps",
)
TAIL_COLUMNS = (
    "voltage_clip_count",
    "controller_description",
    "notes",
    "verdict_events",
    "elapsed_s",
)


def table(rows: list[Row], spec: SweepSpec) -> pd.DataFrame:
    """The tidy table of a sweep's rows (module docstring), one row per run, in run order."""
    records = []
    for row in rows:
        record = {k: v for k, v in row.items() if k not in ("verdict_record", "cached")}
        verdict = row.get("verdict_record")
        events = verdict.get("events", "") if isinstance(verdict, dict) else ""
        record["verdict_events"] = events if isinstance(events, str) else ""
        records.append(record)
    columns = [
        "run",
        "run_key",
        *spec.columns,
        *RESULT_COLUMNS,
        *metric_columns(),
        *TAIL_COLUMNS,
    ]
    frame = pd.DataFrame.from_records(records)
    for column in columns:
        if column not in frame:
            frame[column] = math.nan
    frame = frame[columns]
    for column in ("feasible", "verdict_valid"):
        frame[column] = frame[column].astype("boolean")
    for column in ("first_invalid_step", "steps", "metrics_steps", "voltage_clip_count"):
        frame[column] = pd.to_numeric(frame[column], errors="coerce").astype("Int64")
    for column in (*metric_columns(), "tightest_margin", "elapsed_s"):
        frame[column] = pd.to_numeric(frame[column], errors="coerce").astype(float)
    for column in frame.columns:
        if frame[column].dtype == object:
            frame[column] = frame[column].map(lambda v: "" if v is None or v != v else str(v))
    return frame.sort_values("run").reset_index(drop=True)


def write_table(frame: pd.DataFrame, out_dir: Path) -> tuple[Path, Path]:
    """``results.parquet`` (pyarrow) and ``results.csv``, each written whole then renamed."""
    out_dir.mkdir(parents=True, exist_ok=True)
    parquet, csv = out_dir / TABLE, out_dir / "results.csv"
    with written_whole(parquet) as partial:
        frame.to_parquet(partial, engine="pyarrow", index=False)
    with written_whole(csv) as partial:
        frame.to_csv(partial, index=False)
    return parquet, csv


def load_sweep(directory: str | Path) -> pd.DataFrame:
    """A sweep's results as a pandas DataFrame, one row per run (columns: module docstring).

    Args:
        directory: the ``--out`` directory of ``tirebench sweep``.

    Raises:
        FileNotFoundError: the directory holds no ``results.parquet``.
    """
    path = Path(directory) / TABLE
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no sweep results here (run `tirebench sweep` first)")
    return pd.read_parquet(path, engine="pyarrow")


def load_series(directory: str | Path, run_key: str) -> pd.DataFrame:
    """The kept per-sample series of one run (``keep_series`` / ``--series``)."""
    path = Path(directory) / "series" / f"{run_key}.parquet"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no series kept for run {run_key} (sweep with --series)")
    return pd.read_parquet(path, engine="pyarrow")


# -- figures and report -----------------------------------------------------------


def _numeric(series: pd.Series) -> bool:
    return bool(pd.api.types.is_numeric_dtype(series))


def figures(frame: pd.DataFrame, spec: SweepSpec, out_dir: Path) -> list[Path]:
    """Each report metric against each swept axis (a line per controller when it is swept),
    and a heatmap per metric when exactly two axes besides the controller are swept."""
    # matplotlib loads only when figures are drawn: load_sweep and the table go without it.
    import matplotlib  # noqa: PLC0415 — matplotlib, for the figures only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 — matplotlib, for the figures only

    directory = out_dir / "figures"
    directory.mkdir(parents=True, exist_ok=True)
    for stale in directory.glob("*.png"):  # of an earlier invocation: this one draws its own
        stale.unlink()
    ran = frame[(frame["status"] == "ok") & (frame["metrics_steps"].fillna(0) >= 2)]
    paths: list[Path] = []
    if ran.empty:
        return paths
    overlay = "controller" if "controller" in spec.swept else None
    axes = [a for a in spec.swept if a != "controller"] or (["controller"] if overlay else [])
    for metric in spec.metrics:
        for axis in axes:
            fig, ax = plt.subplots(figsize=(6, 3.6))
            groups = ran.groupby(overlay) if overlay and axis != "controller" else [("", ran)]
            for label, group in groups:
                other = [a for a in spec.swept if a not in (axis, overlay)]
                summary = group.groupby(axis)[metric].mean()
                if summary.empty:
                    continue  # this controller has no such gain
                x = summary.index if _numeric(group[axis]) else [str(v) for v in summary.index]
                ax.plot(x, summary.to_numpy(dtype=float), marker="o", label=str(label) or metric)
                if other:
                    ax.set_title(f"mean over {', '.join(other)}", fontsize=8)
            ax.set_xlabel(axis)
            ax.set_ylabel(metric)
            ax.grid(True, alpha=0.3)
            if overlay and axis != "controller":
                ax.legend(title=overlay, fontsize=8)
            fig.tight_layout()
            path = directory / f"{metric}_vs_{axis.replace('.', '_')}.png"
            with written_whole(path) as partial:  # PNG named: the temporary name is not .png
                fig.savefig(partial, dpi=110, format="png")
            plt.close(fig)
            paths.append(path)
        if len(axes) == 2:
            first, second = axes
            for key, group in ran.groupby(overlay) if overlay else [("", ran)]:
                tag = str(key)
                grid = group.pivot_table(index=first, columns=second, values=metric, aggfunc="mean")
                grid = grid.dropna(how="all").dropna(axis=1, how="all")
                if grid.shape[0] < 2 or grid.shape[1] < 2:
                    continue  # e.g. a gain this controller does not have: no 2-D grid to show
                fig, ax = plt.subplots(figsize=(6, 4))
                image = ax.imshow(grid.values, aspect="auto", origin="lower", cmap="viridis")
                ax.set_xticks(range(grid.shape[1]), [str(c) for c in grid.columns], fontsize=8)
                ax.set_yticks(range(grid.shape[0]), [str(i) for i in grid.index], fontsize=8)
                ax.set_xlabel(second)
                ax.set_ylabel(first)
                ax.set_title(f"{metric}" + (f" ({overlay} {tag})" if tag else ""), fontsize=9)
                fig.colorbar(image, ax=ax)
                fig.tight_layout()
                suffix = f"_{tag}" if tag else ""
                path = directory / f"{metric}_heatmap{suffix}.png"
                with written_whole(path) as partial:
                    fig.savefig(partial, dpi=110, format="png")
                plt.close(fig)
                paths.append(path)
    return paths


def _cell(value: object) -> str:
    if isinstance(value, float):
        return "n/a" if math.isnan(value) else f"{value:.4g}"
    if value is None or value is pd.NA:
        return "n/a"
    return str(value).replace("|", "/")


def report(
    frame: pd.DataFrame, spec: SweepSpec, out_dir: Path, figure_paths: list[Path], summary: str
) -> Path:
    """``DIR/report.md``: what ran, the verdicts, the table of report metrics, the figures."""
    counts = frame["status"].value_counts().to_dict()
    valid = int(frame["verdict_valid"].fillna(False).sum())
    lines = [
        f"# Sweep: {spec.name}",
        "",
        spec.description or "",
        "",
        f"Spec `{spec.source}`: {len(frame)} runs; swept: {', '.join(spec.swept) or 'nothing'}; "
        f"T = {spec.control_period * 1e3:g} ms. {summary}",
        "",
        "Every run is the offline closed loop (`run_closed_loop`) with the plant's safety "
        "rules and the launcher's run verdict; metrics of an invalid run cover the steps "
        "before its first invalidating event.",
        "",
        f"Status: {', '.join(f'{k} {v}' for k, v in sorted(counts.items()))}; "
        f"valid verdicts {valid}.",
        "",
    ]
    notes = sorted({n for cell in frame["notes"] for n in str(cell).split(" | ") if n})
    if notes:
        lines += ["Notes carried by the runs:", ""] + [f"- {n}" for n in notes] + [""]
    shown = [c for c in spec.swept] + ["status", "verdict", *spec.metrics]
    lines += ["| " + " | ".join(shown) + " |", "|" + "---|" * len(shown)]
    for _, row in frame.iterrows():
        cells = []
        for column in shown:
            value = row[column]
            if column in spec.metrics and (row["status"] != "ok" or not row["metrics_steps"]):
                cells.append(f"n/a ({row['status']})")
            else:
                cells.append(_cell(value))
        lines.append("| " + " | ".join(cells) + " |")
    failed = frame[frame["status"] != "ok"]
    if not failed.empty:
        lines += ["", "## Runs that did not run", ""]
        lines += [f"- run {r['run']}: {r['status']}: {r['reason']}" for _, r in failed.iterrows()]
    if figure_paths:
        lines += ["", "## Figures", ""]
        lines += [f"![{p.stem}](figures/{p.name})" for p in figure_paths]
    path = out_dir / "report.md"
    with written_whole(path) as partial:
        partial.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
