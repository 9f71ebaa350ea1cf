"""Which plant step k, at which bench time t_k, a device sample is.

The plant step of device sample s is ``base_step + (s − base_sample)`` (the
counter difference mod 2³²) and its bench time ``base_time + (k −
base_step)·T``, as the simulated plant counts.  A reset (or an autostart)
maps one future sample to the requested step and time (:class:`Rebase`, in
force from the first sample at or after it); after a reconnect to a device
that rebooted (its counter restarted) the steps go on from the wall-clock
length of the gap.
"""

from __future__ import annotations

from dataclasses import dataclass

from .protocol import UINT32_MODULUS, counter_delta


@dataclass
class Rebase:
    """A step mapping that takes effect at device sample ``from_sample``.

    Attributes:
        from_sample: the first device sample it maps (mod 2³²).
        step: the plant step k of that sample.
        time: its bench time t_k [s].
        warm_speeds: ω1, ω2 [rad/s] the device was set to (SET_STATE), or None.
    """

    from_sample: int
    step: int
    time: float
    warm_speeds: tuple[float, float] | None


class StepMapping:
    """See the module docstring; T = ``period`` [s], the device's control period."""

    def __init__(self) -> None:
        self.period = 1e-3
        self.base_sample = 0
        self.base_step = 0
        self.base_time = 0.0
        self.rebase: Rebase | None = None

    def step_of(self, sample: int) -> int:
        """The plant step k of device sample ``sample``."""
        return self.base_step + counter_delta(sample, self.base_sample)

    def time_of(self, step: int) -> float:
        """The bench time t_k [s] of plant step ``step``."""
        return self.base_time + (step - self.base_step) * self.period

    def sample_of(self, step: int) -> int:
        """The device sample (mod 2³²) of plant step ``step``."""
        return (self.base_sample + (step - self.base_step)) % UINT32_MODULUS

    def rebase_due(self, sample: int) -> bool:
        """A pending rebase takes effect at this sample."""
        rebase = self.rebase
        return rebase is not None and counter_delta(sample, rebase.from_sample) >= 0

    def apply_rebase(self) -> Rebase:
        """The pending rebase takes effect: its sample maps to its step and time."""
        rebase = self.rebase
        assert rebase is not None  # only called when rebase_due
        self.rebase = None
        self.base_sample = rebase.from_sample
        self.base_step = rebase.step
        self.base_time = rebase.time
        return rebase

    def continue_after_reboot(self, sample: int, last_step: int, silent_for: float) -> None:
        """The device rebooted: ``sample`` is the step after ``last_step`` plus the gap.

        Args:
            sample: the first device sample after the reconnect.
            last_step: the last plant step published before the link was lost.
            silent_for: host wall-clock time since the last accepted sample [s].
        """
        gap = max(1, round(silent_for / self.period))
        self.base_time += (last_step + gap - self.base_step) * self.period
        self.base_step = last_step + gap
        self.base_sample = sample
