"""Roller load torque T_load(ω2) = C_ax·R2³·ω2|ω2| + B2·ω2 and its derivatives (docs/model.md
§2).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tirebench_model.parameters import BenchParameters
from tirebench_model.roller_load import (
    RollerLoad,
    roller_load_torque,
    roller_load_torque_derivatives,
)


def test_load_is_the_drag_force_times_the_roller_radius(bench: BenchParameters) -> None:
    v = 8.0
    w2 = v / bench.roller_radius
    # F_ax = C_ax·v² acts at the roller surface: T = R2·F_ax
    assert float(roller_load_torque(bench, w2)) == pytest.approx(
        bench.roller_radius * bench.load_coefficient * v * v, rel=1e-14
    )
    assert float(roller_load_torque(bench, -w2)) == pytest.approx(
        -bench.roller_radius * bench.load_coefficient * v * v, rel=1e-14
    )


def test_derivatives_match_finite_differences(bench: BenchParameters) -> None:
    params = dataclasses.replace(bench, roller_viscous_friction=0.013)
    speeds = np.array([-30.0, -2.0, 0.7, 22.2])
    load = roller_load_torque_derivatives(params, speeds)
    h = 1e-4
    for order, (_value, derivative) in enumerate(
        (
            (load.torque, load.d_roller_speed),
            (load.d_roller_speed, load.d2_roller_speed),
            (load.d2_roller_speed, load.d3_roller_speed),
        )
    ):
        names = ("torque", "d_roller_speed", "d2_roller_speed")
        ahead = getattr(roller_load_torque_derivatives(params, speeds + h), names[order])
        behind = getattr(roller_load_torque_derivatives(params, speeds - h), names[order])
        np.testing.assert_allclose(derivative, (ahead - behind) / (2 * h), rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(load.torque, roller_load_torque(params, speeds), rtol=0, atol=0)


def test_scalar_and_array_forms_agree(bench: BenchParameters) -> None:
    load = RollerLoad.from_parameters(bench)
    values = load.torque_derivatives(22.2, order=3)
    assert all(isinstance(v, float) for v in values)
    arrays = roller_load_torque_derivatives(bench, 22.2)
    assert values == pytest.approx(
        [float(arrays.torque), float(arrays.d_roller_speed), float(arrays.d2_roller_speed), 0.0],
        rel=1e-15,
    )
    assert len(load.torque_derivatives(22.2, order=1)) == 2
    with pytest.raises(ValueError, match="order"):
        load.torque_derivatives(1.0, order=4)
