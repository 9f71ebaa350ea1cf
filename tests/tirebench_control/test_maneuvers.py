"""The four `bench` maneuvers in closed loop with the dynamic plant (issue 5 "done when").

Plant: ``lugre_distributed`` with its bristle state (the `bench` set; its
motor keeps K_f ≠ K_m, so no electrical figure here is an efficiency).
Controller: the corrected backstepping law with μ̂ = the plant's own
steady-state map, and with μ̂ = Burckhardt / Magic Formula maps fitted to
that map over |λ| ≤ 0.3, 2–10 m/s (model mismatch).  The thresholds bound
what "converges" and "stays stable" mean; the measured values are in
docs/thesis_comparison.md, and nothing here ranks the controllers.
"""

from __future__ import annotations

import numpy as np
import pytest

from tirebench_control.closed_loop import ClosedLoopResult
from tirebench_control.comparison import RunSpec, execute_all
from tirebench_control.map_fitting import fit_steady_map

#: The four speed-commanded maneuvers of the `bench` set (docs/model.md §4); conftest builds them.
BENCH_MANEUVERS = ("constant", "ramp", "sinusoid", "braking_ramp")

MAPS = ("plant", "burckhardt_fit", "magic_formula_fit")
#: Maneuvers that end in a steady cruise (the sinusoid keeps moving).
SETTLING_MANEUVERS = ("constant", "ramp", "braking_ramp")


@pytest.fixture(scope="module")
def runs() -> dict[tuple[str, str], ClosedLoopResult]:
    keys = [(m, mu) for mu in MAPS for m in BENCH_MANEUVERS]
    results = execute_all([RunSpec(m, controller_map=mu) for m, mu in keys], workers=2)
    return dict(zip(keys, results, strict=True))


def _window(result: ClosedLoopResult, name: str, start: float, stop: float = np.inf) -> np.ndarray:
    t = result.time
    return np.abs(result.series[name][(t >= start) & (t <= stop)])


@pytest.mark.parametrize("maneuver", BENCH_MANEUVERS)
def test_corrected_law_converges_with_the_dynamic_plant(runs: dict, maneuver: str) -> None:
    result = runs[maneuver, "plant"]
    assert result.voltage_clip_count == 0 and result.metrics.time_saturated == 0.0
    assert np.max(_window(result, "slip_velocity_error", 0.0)) < 0.08
    assert any("not energy-conserving" in note for note in result.notes)
    if maneuver in SETTLING_MANEUVERS:
        # After the speed changes: slip error at the discretisation floor of the
        # plant (N = 50 cells, ≈ 1e-3 m/s), roller-speed error small and not growing.
        assert np.max(_window(result, "slip_velocity_error", 8.0)) < 2e-3
        late, later = (
            np.max(_window(result, "roller_speed_error", 6.0, 8.0)),
            np.max(_window(result, "roller_speed_error", 8.0)),
        )
        assert later < 0.06 and later <= late * 1.01
    else:
        # docs/model.md §5: on the sinusoid a persistent s̃ of ≈ ±0.05 m/s remains (dynamic
        # friction lag).
        assert 0.03 < np.max(_window(result, "slip_velocity_error", 5.0)) < 0.06
        assert np.max(_window(result, "roller_speed_error", 0.0)) < 0.6


@pytest.mark.parametrize("maneuver", BENCH_MANEUVERS)
@pytest.mark.parametrize("mu_hat", ["burckhardt_fit", "magic_formula_fit"])
def test_fitted_controller_maps_stay_stable(runs: dict, maneuver: str, mu_hat: str) -> None:
    """Model mismatch: bounded errors, no saturation, no growth at the end of the run."""
    result = runs[maneuver, mu_hat]
    nominal = runs[maneuver, "plant"]
    assert result.voltage_clip_count == 0 and result.metrics.time_saturated == 0.0
    assert np.max(_window(result, "slip_velocity_error", 0.0)) < 0.1
    assert np.max(_window(result, "roller_speed_error", 0.0)) < 1.0
    assert np.max(result.lyapunov) < 10.0 * max(np.max(nominal.lyapunov), 1e-4)
    if maneuver in SETTLING_MANEUVERS:
        last = result.roller_speed_error[-1001:]
        assert abs(last[-1] - last[0]) < 0.05  # ω̃2 changes by < 0.05 rad/s over the final second


def test_fitted_maps_match_the_plant_map_where_fitted(bench) -> None:  # noqa: ANN001
    """The least-squares fits are close to the plant's steady state over |λ| ≤ 0.3 (RMS ≈ 0.02)."""
    for family in ("burckhardt", "magic_formula"):
        fit = fit_steady_map(bench, family)
        assert fit.rms_error < 0.03 and fit.max_error < 0.08
        assert fit.model.name == family
