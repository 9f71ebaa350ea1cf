"""The driver's side of the link: which device it talks to, its sequence numbers, its reconnects.

At every connect the device's INFO is checked against the driver's settings
(:func:`device_watchdog_ms`: the encoders and the control period; the
watchdog timeout to CONFIGURE) and a :class:`DeviceSession` remembers what
the rest of the driver needs of it: the control period T, the pacing, the
boot id.  A reconnect to the same device boot keeps the sample counter's
continuity (the steps run on); after a reboot the counter restarted, and the
first sample of the new session is not compared with the last one.
"""

from __future__ import annotations

import math

from .driver_settings import WATCHDOG_LIMITS, DriverSettings
from .link import LinkError
from .protocol import UINT32_MODULUS, Capability, InfoPacket


class DeviceMismatch(LinkError):
    """The device is not the one configured (encoder resolution, period)."""


def device_watchdog_ms(settings: DriverSettings, info: InfoPacket) -> int:
    """Check the device against the settings; the watchdog timeout to CONFIGURE [ms].

    Raises:
        DeviceMismatch: another encoder resolution than configured, or no period.
    """
    problems = []
    for name, reported in (
        ("tire_counts_per_revolution", info.tire_counts_per_revolution),
        ("roller_counts_per_revolution", info.roller_counts_per_revolution),
    ):
        wanted = getattr(settings, name)
        if reported < 1:
            problems.append(f"device reports {name} = {reported}")
        elif wanted and wanted != reported:
            problems.append(f"'{name}' is {wanted} but the device reports {reported}")
    if not 100 <= info.control_period_us <= 100_000:
        problems.append(
            f"device control period {info.control_period_us} µs is outside [100, 100000] µs"
        )
    if problems:
        raise DeviceMismatch("refusing the device: " + "; ".join(problems))
    period = info.control_period_us * 1e-6
    host_paced = bool(info.capabilities & Capability.HOST_PACED)
    timeout = settings.command_timeout_for(period, host_paced)
    watchdog = settings.device_watchdog_timeout or max(0.05, 2.0 * timeout)
    watchdog = min(max(watchdog, WATCHDOG_LIMITS[0]), WATCHDOG_LIMITS[1])
    if watchdog <= timeout:
        raise DeviceMismatch(
            f"device watchdog {watchdog} s must exceed the command timeout {timeout} s"
        )
    return round(watchdog * 1e3)


class DeviceSession:
    """See the module docstring.

    Attributes:
        info: the connected (or last connected) device's INFO; None before the first.
        period: its control period T [s].
        host_paced: it waits for the host's answer to each sample (a simulator).
        last_sample: the last accepted sample's counter; None when nothing of this boot was.
        last_sample_wall: host wall-clock time of that sample [s].
        resume_pending: reconnected during a run; the next accepted sample resumes it.
    """

    def __init__(self) -> None:
        self.info: InfoPacket | None = None
        self.period = 1e-3
        self.host_paced = False
        self.last_sample: int | None = None
        self.last_sample_wall = -math.inf
        self.resume_pending = False
        self._boot_id: int | None = None
        self._request_seq = 0

    def next_request_seq(self) -> int:
        """The sequence number of the next request (CONFIGURE, CLEAR_FAULTS, SET_STATE)."""
        self._request_seq = (self._request_seq + 1) % UINT32_MODULUS
        return self._request_seq

    def begin(self, info: InfoPacket) -> None:
        """The handshake with this device succeeded."""
        self.info = info
        self.period = info.control_period_us * 1e-6
        self.host_paced = bool(info.capabilities & Capability.HOST_PACED)
        same_boot = self._boot_id == info.boot_id
        self._boot_id = info.boot_id
        if not same_boot:
            self.last_sample = None

    def accepted(self, sample: int, now: float) -> None:
        """Sample ``sample`` was accepted at host wall-clock time ``now`` [s]."""
        self.last_sample = sample
        self.last_sample_wall = now
