"""One sample of the hardware bench as the driver publishes it: the plant's fields and the device's.

Each valid STATE k of the device becomes one :class:`PlantSample` (the driver
node publishes it as ``PlantState``, :mod:`tirebench_plant.plant_report`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from tirebench_model.bench_sample import NOT_IN_MESSAGE, BenchSample

from .protocol import Fault


@dataclass(frozen=True, kw_only=True, slots=True)
class PlantSample(BenchSample):
    """One hardware sample: the :class:`~tirebench_model.bench_sample.BenchSample` every plant
    publishes (docs/model.md symbols; SI units), with what only the device has.

    The bench fields as the hardware fills them: ω1, ω2 are encoder estimates;
    ``applied_voltage`` what the device applied over the period ending at t_k; the two
    trips include the device's own OVER_CURRENT fault; μ is estimated or measured
    (``friction_source``); F_n measured (load cell) or the set's.

    Attributes:
        sample: the device's sample counter (mod 2³²).
        device_faults: the device's latched :class:`~.protocol.Fault` bits.
    """

    sample: int = field(metadata=NOT_IN_MESSAGE)
    device_faults: int = field(metadata=NOT_IN_MESSAGE)

    @property
    def command_timeout(self) -> bool:
        """No valid command was fresh (host timeout) or the device's watchdog has stopped the
        motor."""
        return self.status.command_timeout or bool(self.device_faults & Fault.WATCHDOG)
