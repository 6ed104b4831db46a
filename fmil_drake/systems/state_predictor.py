"""Latency compensation of the RBFNN controllers: the measured state predicted forward to the
instant the new command acts, from the commands sent since."""

from __future__ import annotations

from bisect import bisect_right

import numpy as np
from scipy.linalg import expm

__all__ = ["StatePredictor"]


class StatePredictor:
    """Latency compensation: the measured state predicted forward to now (a Smith predictor
    on the arm's linear model about the desired motion).

    A measurement ``age`` seconds old was taken before the last ``ceil(age / T)`` commands
    (control period T) acted; the oldest of them only for what remains of ``age`` past the
    others' whole periods.  Each command was meant to follow the desired acceleration; what it
    added to that (its feedback part ``f``) moves the velocity deviation ``u = v - Qd_d`` as

        M udot = f - Fv u          (M: the model's mass matrix, Fv: the joints' known
                                     viscous friction, which the arm's damping adds)

    which over a segment of length s with ``f`` held is exact: ``u+ = Phi u + Gamma f``,
    ``integral u = Psi u + Lambda f`` (one matrix exponential per segment length, at build
    time); the desired part moves as ``Qd_d s + Qdd_d s^2 / 2`` from the command's own desired
    velocity and acceleration.  The history of (f, Qd_d, Qdd_d) per command, oldest first, is
    the controller's discrete state.

    ``mass_matrix`` is one (n, n) matrix (e.g. the start pose's), or, with ``knot_times``
    (K,), one per knot (K, n, n): the mass matrix *scheduled* along a planned motion (the
    model's at the desired configuration of each knot time).  The maps of every knot are
    computed here; a prediction at time t uses those of the knot nearest to the middle of the
    predicted interval, ``t - age / 2`` (:meth:`knot`: a search on the knot times, nothing
    kept between calls).  What the model still misses (the mass matrix between knots and off
    the plan, friction beyond the viscous part, the network's error) is the residual the gains
    still see (``RBFNNConfig.compensated_delay_cycles``)."""

    def __init__(
        self, age_s: float, period_s: float, mass_matrix, viscous_friction=None, knot_times=None
    ):
        if not age_s > 0:
            raise ValueError("StatePredictor: the measurement age must be positive")
        M = np.asarray(mass_matrix, float)
        if knot_times is None:
            M = np.atleast_2d(M)[None]
            times = np.zeros(1)
        else:
            times = np.asarray(knot_times, float).reshape(-1)
            if M.ndim != 3 or len(M) != len(times) or len(times) == 0:
                raise ValueError("StatePredictor: knot_times (K,) needs mass matrices (K, n, n)")
            if np.any(np.diff(times) <= 0):
                raise ValueError("StatePredictor: knot_times must increase")
        K, n = M.shape[0], M.shape[1]
        Fv = (
            np.zeros(n)
            if viscous_friction is None
            else np.maximum(np.asarray(viscous_friction, float), 0.0)
        )
        count = int(np.ceil(age_s / period_s - 1e-9))
        oldest = age_s - (count - 1) * period_s
        #: Segment lengths (s), oldest first; their sum is ``age_s``.
        self.segments = [oldest] + [period_s] * (count - 1)
        self.age_s = float(age_s)
        self.n = n
        #: The knots' times (s) and mass matrices (K = 1 without a schedule).
        self.knot_times = times
        self.mass_matrices = M.copy()
        # A prediction at t uses the knot nearest to t - age / 2: the boundaries between
        # neighbouring knots, shifted by the half age (searchsorted on them).
        self._bounds = 0.5 * (times[1:] + times[:-1]) + 0.5 * self.age_s
        Minv = np.linalg.inv(M)  # (K, n, n)
        Z = np.zeros((K, 3 * n, 3 * n))
        Z[:, :n, :n] = -Minv * Fv[None, None, :]
        Z[:, :n, n : 2 * n] = np.eye(n)
        Z[:, n : 2 * n, 2 * n :] = np.eye(n)
        per_length = {}
        for seg in sorted(set(self.segments)):
            E = expm(Z * seg)  # all knots at once
            Phi, Psi, Psi2 = E[:, :n, :n], E[:, :n, n : 2 * n], E[:, :n, 2 * n :]
            per_length[seg] = tuple(
                np.ascontiguousarray(a) for a in (Phi, Psi @ Minv, Psi, Psi2 @ Minv)
            )
        #: Per segment (oldest first): (Phi, Gamma, Psi, Lambda), each (K, n, n).
        self.maps = [per_length[seg] for seg in self.segments]
        # The segments composed (all linear in [q; v] and the history): per knot
        # [q; v]_pred = A_k [q; v] + B_k history (flat), one product per prediction.
        eye = np.broadcast_to(np.eye(n), (K, n, n))
        A = np.broadcast_to(np.eye(2 * n), (K, 2 * n, 2 * n)).copy()
        B = np.zeros((K, 2 * n, len(self.segments) * 3 * n))
        for i, (seg, (Phi, Gamma, Psi, Lam)) in enumerate(zip(self.segments, self.maps)):
            step = np.zeros((K, 2 * n, 2 * n))  # [q; v] -> [q; v] over the segment
            step[:, :n, :n] = eye
            step[:, :n, n:] = Psi
            step[:, n:, n:] = Phi
            row = np.zeros((K, 2 * n, 3 * n))  # its command [f, Qd_d, Qdd_d]
            row[:, :n, :n] = Lam
            row[:, :n, n : 2 * n] = seg * eye - Psi
            row[:, :n, 2 * n :] = 0.5 * seg * seg * eye
            row[:, n:, :n] = Gamma
            row[:, n:, n : 2 * n] = eye - Phi
            row[:, n:, 2 * n :] = seg * eye
            A = step @ A
            B = step @ B
            B[:, :, 3 * n * i : 3 * n * (i + 1)] += row
        self._A = np.ascontiguousarray(A)
        self._B = np.ascontiguousarray(B)
        self._bounds_list = self._bounds.tolist()
        self._out = np.empty(2 * n)

    @property
    def count(self) -> int:
        return len(self.segments)

    @property
    def scheduled(self) -> bool:
        return len(self.knot_times) > 1

    def knot(self, t: float) -> int:
        """The knot whose maps a prediction at time ``t`` uses (0 without a schedule)."""
        return bisect_right(self._bounds_list, t)

    def composed_maps(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the prediction at time ``t``: [q; v]_pred = A [q; v] + B history, the
        segments composed for the knot :meth:`knot` picks (views, not copies)."""
        k = self.knot(t)
        return self._A[k], self._B[k]

    def predict_state(self, x: np.ndarray, history: np.ndarray, t: float = 0.0) -> np.ndarray:
        """:meth:`predict` on the stacked state ``x`` = [q; v] (2n) and the flat history
        (count * 3n), as [q; v]; an internal buffer (copy to keep).  The segments' maps are
        composed at build time: the same prediction up to round-off."""
        k = bisect_right(self._bounds_list, t)
        out = self._out
        np.dot(self._A[k], x, out=out)
        out += self._B[k] @ history
        return out

    def predict(
        self, q: np.ndarray, v: np.ndarray, history: np.ndarray, t: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) at time ``t``, from the measured ``q``, ``v`` (taken ``age_s`` before) and
        the (count, 3n) history rows [f, Qd_d, Qdd_d] of the commands since, oldest first."""
        n = self.n
        k = self.knot(t)
        q = np.array(q, float)
        v = np.asarray(v, float)
        for seg, (Phi, Gamma, Psi, Lam), row in zip(self.segments, self.maps, history):
            f, vd, ad = row[:n], row[n : 2 * n], row[2 * n :]
            u = v - vd
            q += vd * seg + ad * (0.5 * seg * seg) + Psi[k] @ u + Lam[k] @ f
            v = vd + ad * seg + Phi[k] @ u + Gamma[k] @ f
        return q, v
