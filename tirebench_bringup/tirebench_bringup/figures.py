"""The thesis's Chapter 5 figure set, drawn from recorded runs (matplotlib, Agg, PNG).

Per run (docs/model.md §6, "Thesis figures to reproduce"): v_d, v̇_d, ω2d/ω2, ω̃2,
s_d/s, s̃, μ_d/μ, μ vs λ, i*/i, z̃, V — one PNG each, plus an overview sheet
with all eleven panels for the one-page report.  Several runs are overlaid
in one set (one colour per run; references dashed, measurements solid).

Long runs are drawn from a min/max envelope per pixel column (every peak
kept), so a 60 s run at 1 kHz draws as fast as a short one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from tirebench_bringup.run_analysis import RunAnalysis
from tirebench_bringup.whole_files import written_whole

COLORS = (
    "tab:blue",
    "tab:red",
    "tab:green",
    "tab:purple",
    "tab:orange",
    "tab:brown",
    "tab:pink",
    "tab:gray",
)
ENVELOPE_BUCKETS = 1500


@dataclass(frozen=True)
class Trace:
    """One curve of a panel: a label, a getter of its values, reference (dashed) or measured."""

    label: str
    values: Callable[[RunAnalysis], np.ndarray]
    reference: bool = False


@dataclass(frozen=True)
class Panel:
    """One figure of the set."""

    name: str
    title: str
    unit: str
    traces: tuple[Trace, ...]
    x: Callable[[RunAnalysis], np.ndarray] | None = None  # None: time
    x_label: str = "t [s]"


def _ref(name: str) -> Callable[[RunAnalysis], np.ndarray]:
    return lambda run: run.signals.reference[name]


def _plant(name: str) -> Callable[[RunAnalysis], np.ndarray]:
    return lambda run: run.signals.plant[name]


def _ctrl(name: str) -> Callable[[RunAnalysis], np.ndarray]:
    return lambda run: run.signals.controller[name]


def _ctrl_optional(name: str) -> Callable[[RunAnalysis], np.ndarray]:
    """A controller field that older bags lack (the observer's): NaN there, so nothing is drawn."""
    return lambda run: run.signals.controller.get(name, np.full(len(run.signals), np.nan))


PANELS: tuple[Panel, ...] = (
    Panel(
        "v_d",
        "desired roller surface speed v_d (and v)",
        "m/s",
        (
            Trace("v_d", _ref("roller_surface_speed"), True),
            Trace("v", _plant("roller_surface_speed")),
        ),
    ),
    Panel(
        "v_d_dot",
        "desired acceleration v̇_d",
        "m/s²",
        (Trace("v̇_d", _ref("roller_surface_acceleration"), True),),
    ),
    Panel(
        "omega2",
        "roller speed ω2d, ω2",
        "rad/s",
        (Trace("ω2d", _ref("roller_speed"), True), Trace("ω2", _plant("roller_speed"))),
    ),
    Panel(
        "omega2_error",
        "roller speed error ω̃2 = ω2 − ω2d",
        "rad/s",
        (Trace("ω̃2", _ctrl("roller_speed_error")),),
    ),
    Panel(
        "slip",
        "slip velocity s_d, s",
        "m/s",
        (Trace("s_d", _ref("slip_velocity"), True), Trace("s", _plant("slip_velocity"))),
    ),
    Panel(
        "slip_error", "slip error s̃ = s − s_d", "m/s", (Trace("s̃", _ctrl("slip_velocity_error")),)
    ),
    Panel(
        "mu",
        "friction coefficient μ_d, μ",
        "-",
        (
            Trace("μ_d", _ref("friction_coefficient"), True),
            Trace("μ", _plant("friction_coefficient")),
        ),
    ),
    Panel(
        "mu_lambda",
        "μ vs slip ratio λ",
        "μ [-]",
        (Trace("μ", _plant("friction_coefficient")),),
        x=_plant("slip_ratio"),
        x_label="λ [-]",
    ),
    Panel(
        "current",
        "current i*, i",
        "A",
        (Trace("i*", _ctrl("virtual_current"), True), Trace("i", _plant("current"))),
    ),
    Panel("current_error", "current error z̃ = i − i*", "A", (Trace("z̃", _ctrl("current_error")),)),
    Panel(
        "voltage",
        "armature voltage V (commanded, applied)",
        "V",
        (
            Trace("V commanded", _ctrl("unsaturated_voltage"), True),
            Trace("V applied", lambda run: run.series["voltage_applied"]),
        ),
    ),
    # docs/model.md §5.1: the friction the law used, the plant's, and the observer's innovation
    Panel(
        "friction_estimate",
        "friction μ, estimate μ̂, innovation μ_m − μ̂",
        "-",
        (
            Trace("μ", _plant("friction_coefficient")),
            Trace("μ̂", _ctrl("estimated_friction_coefficient"), True),
            Trace("μ_m − μ̂", _ctrl_optional("friction_innovation")),
        ),
    ),
    Panel(
        "bristle_state",
        "bristle state: plant mean z, observer ⟨ẑ⟩ (patch-weighted)",
        "m",
        (
            Trace("z (plant mean)", _plant("mean_bristle_deflection")),
            Trace("⟨ẑ⟩", _ctrl_optional("friction_state_estimate"), True),
        ),
    ),
)


def envelope(
    x: np.ndarray, y: np.ndarray, buckets: int = ENVELOPE_BUCKETS
) -> tuple[np.ndarray, np.ndarray]:
    """A min/max envelope of (x, y) in ``buckets`` columns (x increasing): every extreme kept."""
    n = len(x)
    if n <= 2 * buckets:
        return x, y
    edges = np.linspace(0, n, buckets + 1).astype(np.int64)
    starts = edges[:-1]
    finite = np.where(np.isfinite(y), y, np.nan)
    # reduceat on NaN-free copies, NaN where a whole bucket is NaN
    lo = np.fmin.reduceat(finite, starts)
    hi = np.fmax.reduceat(finite, starts)
    xs = np.repeat(x[starts], 2)
    ys = np.column_stack([lo, hi]).reshape(-1)
    return xs, ys


#: Fraction of the data's y range added above it per legend entry (one line of 6-pt text in a
#: panel of the sheet is ≈ 4 % of its height; the margin leaves room for the frame).
LEGEND_HEADROOM_PER_ENTRY = 0.12


def _draw(axes: Axes, panel: Panel, runs: Sequence[RunAnalysis]) -> None:
    many = len(runs) > 1
    for index, run in enumerate(runs):
        color = COLORS[index % len(COLORS)]
        for number, trace in enumerate(panel.traces):
            y = trace.values(run)
            if panel.x is not None:
                x = panel.x(run)
                axes.plot(
                    x,
                    y,
                    ".",
                    markersize=1.5,
                    color=color,
                    alpha=0.5,
                    label=f"{run.label}" if many else trace.label,
                    rasterized=True,
                )
                continue
            x, y = envelope(run.signals.time, y)
            style = "--" if trace.reference else "-"
            shade = color if many else ("0.35" if trace.reference else COLORS[number % len(COLORS)])
            label = f"{trace.label} ({run.label})" if many else trace.label
            axes.plot(
                x, y, style, color=shade, linewidth=1.0 if trace.reference else 1.2, label=label
            )
    if panel.name == "voltage" and runs:
        limit = runs[0].params.supply_voltage
        for sign in (1, -1):
            axes.axhline(
                sign * limit,
                color="0.6",
                linewidth=0.8,
                linestyle=":",
                label=f"±V_s = ±{limit:g} V" if sign > 0 else None,
            )
    axes.set_title(panel.title, fontsize=9)
    axes.set_xlabel(panel.x_label, fontsize=8)
    axes.set_ylabel(panel.unit, fontsize=8)
    axes.tick_params(labelsize=7)
    # Plain tick values (no "+7.999" offset): a reader compares them with the thesis's plots.
    for axis in (axes.xaxis, axes.yaxis):
        formatter = axis.get_major_formatter()
        if hasattr(formatter, "set_useOffset"):
            formatter.set_useOffset(False)
    axes.grid(True, linewidth=0.3)
    entries = len(axes.get_legend_handles_labels()[1])
    if entries > 1 or many:
        # Room above the data for the legend, so that it never covers a trace ("best" would
        # scan every point: slow on long runs, and it still covers data when there is no room).
        low, high = axes.get_ylim()
        span = (high - low) or 1.0
        axes.set_ylim(low, high + span * LEGEND_HEADROOM_PER_ENTRY * (entries + 1))
        axes.legend(fontsize=6, loc="upper right")


def draw_figure_set(
    runs: Sequence[RunAnalysis], directory: Path, *, dpi: int = 110
) -> dict[str, Path]:
    """Write ``overview.png`` and ``<name>.png`` per panel; returns name → path.

    The sheet is drawn once; each panel's PNG is cut from it (its axes with
    title and labels).  matplotlib spends most of its time laying out text
    and ticks, so drawing every panel a second time on its own figure would
    double the cost for the same pixels.
    """
    directory.mkdir(parents=True, exist_ok=True)
    rows = -(-len(PANELS) // 3)
    figure = Figure(figsize=(15.0, 2.75 * rows), dpi=dpi)
    # Fixed margins: a layout engine would re-measure every label.
    figure.subplots_adjust(left=0.05, right=0.99, bottom=0.05, top=0.93, wspace=0.28, hspace=0.5)
    axes_list = []
    for index, panel in enumerate(PANELS):
        axes = figure.add_subplot(rows, 3, index + 1)
        _draw(axes, panel, runs)
        axes_list.append(axes)
    title = runs[0].label if len(runs) == 1 else " vs ".join(r.label for r in runs)
    figure.suptitle(title, fontsize=11)
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    renderer = canvas.get_renderer()
    image = np.asarray(canvas.buffer_rgba())
    height, width = image.shape[:2]
    written: dict[str, Path] = {}
    for panel, axes in zip(PANELS, axes_list, strict=True):
        tight = axes.get_tightbbox(renderer)
        assert tight is not None  # None only for an axes that is not drawn; every panel is
        box = tight.padded(6)
        x0, x1 = max(int(box.x0), 0), min(int(np.ceil(box.x1)), width)
        y0, y1 = max(int(height - box.y1), 0), min(int(np.ceil(height - box.y0)), height)
        path = directory / f"{panel.name}.png"
        with written_whole(path) as partial:  # PNG named: the temporary name is not .png
            Image.fromarray(image[y0:y1, x0:x1, :3]).save(partial, "PNG", compress_level=3)
        written[panel.name] = path
    path = directory / "overview.png"
    with written_whole(path) as partial:
        Image.fromarray(image[:, :, :3]).save(partial, "PNG", compress_level=3)
    written["overview"] = path
    return written
