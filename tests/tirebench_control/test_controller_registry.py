"""The controller registry (issue 16): kinds, their gains records and builders."""

from __future__ import annotations

import pytest

from tirebench_control.backstepping import BacksteppingController
from tirebench_control.controller_factory import CONTROLLER_KINDS, build_controller
from tirebench_control.controller_registry import controller_kind, gains_for, labels
from tirebench_control.friction_observer import ObserverSettings
from tirebench_control.gains import BacksteppingGains, GainError, PIGains
from tirebench_control.pi_baseline import CascadedPIController
from tirebench_model.friction import make_friction_model
from tirebench_model.parameters import load_parameter_set


def test_kinds_gains_and_laws() -> None:
    bench = load_parameter_set("bench")
    mu_hat = make_friction_model(bench)
    assert CONTROLLER_KINDS == ("backstepping", "thesis_form", "pi")
    assert dict(labels())["pi"] == "PI baseline"
    assert gains_for("thesis_form") == BacksteppingGains(thesis_form=True)
    assert gains_for("backstepping", {"slip_gain": 40.0}) == BacksteppingGains(slip_gain=40.0)
    assert gains_for("pi", {"slip_bandwidth": 30.0}) == PIGains(slip_bandwidth=30.0)
    assert isinstance(build_controller("pi", bench, mu_hat), CascadedPIController)
    law = build_controller("thesis_form", bench, mu_hat)
    assert isinstance(law, BacksteppingController) and law.gains.thesis_form is True
    assert (
        controller_kind("pi").steps_per_period
        and not controller_kind("backstepping").steps_per_period
    )


def test_refusals_name_the_kind() -> None:
    bench = load_parameter_set("bench")
    mu_hat = make_friction_model(bench)
    with pytest.raises(GainError, match="cannot take thesis_form = false"):
        gains_for("thesis_form", {"thesis_form": False})
    with pytest.raises(
        GainError, match=r"'lqr' is not one of \('backstepping', 'thesis_form', 'pi'\)"
    ):
        build_controller("lqr", bench, mu_hat)
    with pytest.raises(GainError, match="controller 'pi' takes observer = none"):
        build_controller("pi", bench, mu_hat, observer=ObserverSettings("injection"))
