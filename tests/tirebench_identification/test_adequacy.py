"""compare's adequacy rule: relative to the best model and to the noise floor (comparison.py)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from tirebench_identification import model_comparison as comparison
from tirebench_identification.model_comparison import (
    MU_RESOLUTION,
    excess_rms,
    is_adequate,
    noise_floor,
)


def _model(name: str, rms: float, quasi: float, dynamic: float) -> SimpleNamespace:
    return SimpleNamespace(
        model=name, fit=object(), rms=rms, quasi_static_rms=quasi, dynamic_rms=dynamic
    )


def test_excess_error_is_the_quadrature_difference() -> None:
    assert excess_rms(0.005, 0.003) == pytest.approx(0.004)  # a 3-4-5 triangle
    assert excess_rms(0.002, 0.003) == 0.0  # better than the best: no excess


def test_noise_free_data_do_not_split_models_below_the_resolution() -> None:
    # issue 20: lumped-with-rolling RMS 0.0004 against the simulating model's 0.0000
    assert is_adequate(0.0004, 0.0, noise=0.0)
    assert noise_floor(0.0) == MU_RESOLUTION and noise_floor(math.nan) == MU_RESOLUTION
    # a static map's 0.0124 on the same data is a real difference
    assert not is_adequate(0.0124, 0.0, noise=0.0)


def test_noisy_data_judge_relative_to_the_noise() -> None:
    noise = 0.004  # the default sensors' μ noise (docs/identification.md §4)
    assert is_adequate(0.0070, 0.0068, noise)  # the simulating model next to the best
    assert is_adequate(0.0071, 0.0060, noise)  # within 25 %
    # excess √(0.0180² − 0.0076²) = 0.0163 > 0.004: a static map on the transients
    assert not is_adequate(0.0180, 0.0076, noise)
    assert is_adequate(0.0084, 0.0068, noise)  # excess 0.0049 > 0.004, but within 25 % (0.0085)
    assert not is_adequate(0.0090, 0.0068, noise)  # excess 0.0059 > 0.004 and > 25 %


def test_the_rule_per_point_class() -> None:
    models = [
        _model("lugre_distributed", 0.0070, 0.0062, 0.0077),
        _model("lugre_lumped_rolling", 0.0068, 0.0060, 0.0076),
        _model("burckhardt", 0.0136, 0.0071, 0.0180),
    ]
    flags = comparison._adequacy(models, noise=0.004)  # type: ignore[arg-type]
    assert flags["lugre_distributed"] == {"all": True, "quasi_static": True, "dynamic": True}
    assert flags["burckhardt"] == {"all": False, "quasi_static": True, "dynamic": False}
