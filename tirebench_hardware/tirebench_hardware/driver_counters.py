"""What the hardware driver counts: samples, commands, link events (its diagnostics' figures)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class DriverCounters:
    """The driver's counters since it started (a reset clears the supervisor's, not these)."""

    samples_received: int = 0
    samples_published: int = 0
    lost_samples: int = 0  # gaps in the sample counter (frames lost or rejected)
    out_of_order_samples: int = 0  # a sample counter not newer than the last
    republished_samples: int = 0  # the first sample after a reset, unanswered, published again
    implausible_samples: int = 0  # counts the bench cannot have produced (sample_plausibility)
    encoder_rereferences: int = 0  # persistent jumps of an encoder's reference, re-referenced
    estimator_restarts: int = 0  # gaps of more than STALL_PERIODS: the estimators restarted
    reinitialising_samples: int = 0  # published with speed_estimate_reinitialising
    sample_rate_faults: int = 0  # the device's counter ran far faster than declared (episodes)
    warmup_samples: int = 0  # not published while the estimators settle after a reconnect
    commands_forwarded: int = 0
    ignored_commands: int = 0  # not running or not connected
    stale_commands: int = 0  # for a step before the last reset/reconnect, or already answered
    unexpected_commands: int = 0  # for a step not published yet
    late_commands: int = 0  # answered an older step than the last published
    send_failures: int = 0
    device_fault_events: int = 0
    reconnects: int = 0
