"""The decaying first-order linear recurrence z_{k+1} = e^{−x_k}·z_k + b_k, solved for all k at
once.

Every friction state the identification replays (the bristle deflection of
the lumped models, each contact-patch cell of the distributed one) obeys a
scalar linear ODE dz/dt = u(t) − λ(t)·z along a recorded run, and its exact
discretisation over one sample is this recurrence with x_k = λ̄_k·h_k ≥ 0
(:mod:`.friction_replay`).  A Python loop over 10⁴ samples per cell would
dominate every fit; the closed form

    z_k = e^{−L_k}·(z_0 + Σ_{q=1..k} b_{q−1}·e^{L_q}),   L_k = Σ_{i<k} x_i,

is a cumulative sum, but e^{L_q} overflows for long runs and a global sum
loses all precision to cancellation.  So the samples are cut into rows of M
steps over which L grows by at most :data:`ROW_SPAN`; within a row the sum
has only positive weights (no cancellation: the result carries the relative
precision of the terms), and the row-start states follow from a recurrence
with one step per row (a short loop).

x_k above :data:`FORGET_EXPONENT` is treated as that value in the decay
factor: e^{−40} ≈ 4·10⁻¹⁸ is below double precision relative to 1, so the
state's history is forgotten either way and the row length stays ≥ 15.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Largest growth of L within one row: e^{600} ≈ 10^{260} stays finite in float64.
ROW_SPAN = 600.0
#: Decay exponents above this forget the state to machine precision.
FORGET_EXPONENT = 40.0


class DecayingRecurrence:
    """The decay factors of one recurrence, shared by every forcing that uses them.

    The distributed model's cells all decay at the same rate; their forcings
    differ.  Building this once per replay and calling :meth:`solve` per
    cell saves the exponentials.

    Args:
        decay_exponent: x_k ≥ 0 for k = 0…n−1 (n steps, n + 1 states).

    Raises:
        ValueError: a negative or non-finite exponent (the recurrence would grow).
    """

    def __init__(self, decay_exponent: ArrayLike) -> None:
        x = np.asarray(decay_exponent, dtype=float).reshape(-1)
        if x.size == 0:
            raise ValueError("a recurrence needs at least one step")
        if not np.all(np.isfinite(x)) or np.any(x < 0.0):
            raise ValueError("decay exponents x_k = λ·h must be finite and ≥ 0 (a decaying state)")
        self.steps = x.size
        x = np.minimum(x, FORGET_EXPONENT)
        largest = float(x.max())
        self.row_length = int(
            min(self.steps, max(1, math.floor(ROW_SPAN / largest)) if largest > 0 else self.steps)
        )
        rows = -(-self.steps // self.row_length)
        padded = np.zeros(rows * self.row_length)
        padded[: self.steps] = x
        growth = np.cumsum(
            padded.reshape(rows, self.row_length), axis=1
        )  # L within each row, after q steps
        self._rows = rows
        self._growth_weights = np.exp(growth)  # e^{L_q}, q = 1…M
        self._decay = np.exp(-growth)  # e^{−L_q}
        self._row_decay = self._decay[:, -1].tolist()
        self._buffer = np.zeros((rows, self.row_length))

    def solve(
        self, forcing: ArrayLike, initial: float, out: FloatArray | None = None
    ) -> FloatArray:
        """States z_0 … z_n for z_0 = ``initial`` and the forcings b_0 … b_{n−1}.

        ``out`` (n + 1 values) receives the states if given (saves an allocation per call).
        """
        b = np.asarray(forcing, dtype=float).reshape(-1)
        if b.size != self.steps:
            raise ValueError(f"forcing has {b.size} values, the recurrence {self.steps} steps")
        buffer = self._buffer
        flat = buffer.reshape(-1)
        flat[: self.steps] = b
        flat[self.steps :] = 0.0
        np.multiply(buffer, self._growth_weights, out=buffer)
        np.cumsum(buffer, axis=1, out=buffer)
        starts = np.empty((self._rows, 1))
        state = float(initial)
        row_sums = buffer[:, -1].tolist()
        for row in range(self._rows):
            starts[row, 0] = state
            state = self._row_decay[row] * (state + row_sums[row])
        np.add(buffer, starts, out=buffer)
        np.multiply(buffer, self._decay, out=buffer)
        result = np.empty(self.steps + 1) if out is None else out
        result[0] = float(initial)
        result[1:] = flat[: self.steps]
        return result


def solve_decaying_recurrence(
    decay_exponent: ArrayLike, forcing: ArrayLike, initial: float
) -> FloatArray:
    """z_0 = ``initial``, z_{k+1} = e^{−x_k}·z_k + b_k: all n + 1 states (module docstring)."""
    return DecayingRecurrence(decay_exponent).solve(forcing, initial)
