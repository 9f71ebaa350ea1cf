"""The record of one run's analysis: its signals by plant step, and what its report needs.

Kept apart from :mod:`tirebench_bringup.analysis` (which builds it from a bag)
so that :mod:`.report` and :mod:`.figures`, which read it, do not import the
analysis that calls them.  :class:`AnalysisError` is here too: every step of
the analysis (joining the topics, finding the bench) raises it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tirebench_bag import Bag
from tirebench_bringup.verdict import Verdict
from tirebench_control.metrics import RunMetrics
from tirebench_model.parameters import BenchParameters


class AnalysisError(RuntimeError):
    """A bag cannot be analysed; the message says why."""


def one_line(error: BaseException) -> str:
    """An error as one line (a message that spans lines is joined)."""
    return " ".join(str(error).split()) or type(error).__name__


@dataclass
class RunSignals:
    """One run's signals joined by plant step (arrays of equal length).

    Attributes:
        step: plant steps k of the analysed span.
        time: t_k − t_first [s] (on the step grid when the stamps are).
        control_period: T [s].
        plant / reference / controller / command: field → array (message field names).
        warnings: what did not line up (missing steps, late recorder, ...).
    """

    step: np.ndarray
    time: np.ndarray
    control_period: float
    plant: dict[str, np.ndarray]
    reference: dict[str, np.ndarray]
    controller: dict[str, np.ndarray]
    command: dict[str, np.ndarray]
    applied_next: np.ndarray
    warnings: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.step)


@dataclass
class RunAnalysis:
    """Everything the report of one bag needs.

    ``metrics`` are those of the valid part of the run only (``metric_steps``;
    None when no step of it is valid, ``metrics_unavailable`` says why);
    ``signals``/``series`` are the whole maneuver (the figures show what happened).
    """

    label: str
    bag: Bag
    signals: RunSignals
    series: dict[str, np.ndarray]
    metrics: RunMetrics | None
    params: BenchParameters
    notes: list[str]
    verdict: Verdict | None = None
    metric_steps: tuple[int, int] | None = None  # first, last step the metrics cover
    metrics_unavailable: str = ""

    @property
    def valid(self) -> bool | None:
        """The bag's verdict: True/False, None when the bag has none."""
        return None if self.verdict is None else bool(self.verdict.valid)

    @property
    def warnings(self) -> list[str]:
        return [*self.bag.warnings, *self.signals.warnings]
