"""The skill as a dynamical system stepped while it runs (paper Sec. 4; Ijspeert et al. 2013).

Offline, :meth:`~fmil_drake.learning.skill.ForceMotionSkill.generate` rolls the motion and force
DMPs out over the whole drawing at once.  :class:`OnlineSkill` steps the same transformation
systems, ``tau z' = alpha (beta (g - y) - z) + f(s)``, ``tau y' = z``, one control period at a
time from a state the caller keeps (in a Drake Context:
:mod:`fmil_drake.systems.online_generator`), so that the skill can be steered while it runs:

* **goal dynamics**: a new goal ``g*`` is approached through ``tau g' = alpha_g (g* - g)``, so the
  motion bends smoothly towards it instead of jumping;
* **phase coupling** (phase stopping): the phase and the transformation systems advance at the
  rate ``1 / (1 + coupling_gain e^2)`` of a coupling error ``e`` (the tool held back: a tracking
  or force error), so the skill waits while the tool is held and resumes after.

* **re-planning the remainder** (:func:`refine_remainder`): an obstacle reported while it
  runs gets the offline refinement's detour by enhancement nodes on the rest of the motion,
  rolled out from the state of the moment; the refined forcing replaces the table from there.

The forcing term ``f(s)`` is tabulated on the phase grid of a generated drawing (with its BLS
refinement, recovered exactly from the generated motion), linear between samples as the offline
rollout takes it: stepped at the drawing's own step with no goal change and no coupling, the
online skill reproduces the offline drawing to round-off.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from .dmp import _foh_matrices, linear_rollout

__all__ = ["OnlineSkill", "OnlineState", "RemainderRefinement", "refine_remainder"]


@dataclass
class OnlineState:
    """What the online skill carries from one step to the next (all in the Context): the phase
    ``s`` (0 at the start, 1 at the nominal end), the goal ``g`` (D), the told goal it moves to
    (D), position ``y`` (D) and scaled velocity ``z`` (D, ``tau y'``), and the phase rate of the
    last step."""

    s: float
    g: np.ndarray
    target: np.ndarray
    y: np.ndarray
    z: np.ndarray
    rate: float = 1.0

    def as_vector(self) -> np.ndarray:
        return np.concatenate([[self.s, self.rate], self.g, self.target, self.y, self.z])

    @classmethod
    def from_vector(cls, v: np.ndarray, dims: int) -> OnlineState:
        v = np.asarray(v, float)
        d = dims
        return cls(
            s=float(v[0]),
            rate=float(v[1]),
            g=v[2 : 2 + d].copy(),
            target=v[2 + d : 2 + 2 * d].copy(),
            y=v[2 + 2 * d : 2 + 3 * d].copy(),
            z=v[2 + 3 * d : 2 + 4 * d].copy(),
        )


class OnlineSkill:
    """Motion (``D - 1`` dims) and force (the last dim) DMPs on one phase, stepped online.

    ``forcing`` (N, D): the forcing term on the uniform phase grid ``s_k = k / (N - 1)``;
    ``tau`` (s): the nominal duration; ``alpha``/``beta`` (D,): the transformation systems'
    gains per dim; ``goal_gain``: ``alpha_g`` of the goal dynamics (1/s scaled by ``tau``);
    ``coupling_gain``: of the phase coupling (per squared unit of the coupling error)."""

    def __init__(
        self,
        forcing: np.ndarray,
        tau: float,
        alpha,
        beta,
        goal_gain: float,
        coupling_gain: float = 0.0,
    ):
        f = np.asarray(forcing, float)
        if f.ndim != 2 or f.shape[0] < 2:
            raise ValueError("forcing: expected (N >= 2, D) samples on the phase grid")
        if not tau > 0:
            raise ValueError(f"tau must be positive, got {tau}")
        self.forcing = f
        self.dims = f.shape[1]
        self.tau = float(tau)
        self.alpha = np.broadcast_to(np.asarray(alpha, float), (self.dims,)).copy()
        self.beta = np.broadcast_to(np.asarray(beta, float), (self.dims,)).copy()
        self.goal_gain = float(goal_gain)
        self.coupling_gain = float(coupling_gain)
        self._n = f.shape[0] - 1
        self._cache: dict = {}

    # --- construction from a generated drawing ----------------------------------------------
    @classmethod
    def from_generated(
        cls,
        generated,
        goal: np.ndarray,
        force_forcing: np.ndarray,
        force_goal: float,
        alpha: tuple[float, float],
        beta: tuple[float, float],
        goal_gain: float,
        coupling_gain: float = 0.0,
    ) -> tuple[OnlineSkill, OnlineState]:
        """The online skill of a generated drawing (``GeneratedTrajectory`` on a uniform grid
        from t = 0) and its start state.  The motion's forcing (with any BLS refinement) is
        recovered from the generated motion, ``f = tau^2 y'' - alpha (beta (g - y) - tau y')``
        (exact for the offline rollout, whose acceleration is computed so); ``force_forcing``
        (N,) is the force DMP's forcing at the same samples, ``force_goal`` its goal;
        ``alpha``/``beta``: (motion, force)."""
        t = np.asarray(generated.t, float)
        tau = float(t[-1] - t[0])
        g = np.asarray(goal, float)
        am, af = alpha
        bm, bf = beta
        y, yd, ydd = generated.position, generated.velocity, generated.acceleration
        f_motion = tau**2 * ydd - am * (bm * (g[None, :] - y) - tau * yd)
        forcing = np.column_stack([f_motion, np.asarray(force_forcing, float)])
        D = forcing.shape[1]
        skill = cls(
            forcing, tau, [am] * (D - 1) + [af], [bm] * (D - 1) + [bf], goal_gain, coupling_gain
        )
        g_all = np.concatenate([g, np.ravel(force_goal)[:1]])
        y0 = np.concatenate([y[0], [generated.force[0]]])
        z0 = tau * np.concatenate([yd[0], [generated.force_rate[0]]])
        return skill, OnlineState(0.0, g_all.copy(), g_all.copy(), y0, z0)

    def with_forcing(self, forcing: np.ndarray) -> OnlineSkill:
        """The same skill with another forcing table (a re-planned remainder's; same grid)."""
        f = np.asarray(forcing, float)
        if f.shape != self.forcing.shape:
            raise ValueError(f"forcing: expected {self.forcing.shape}, got {f.shape}")
        out = copy.copy(self)
        out.forcing = f
        return out

    # --- stepping ---------------------------------------------------------------------------
    def phase_rate(self, coupling_error: float) -> float:
        """``1 / (1 + coupling_gain e^2)``: 1 without error, towards 0 while the tool is held."""
        return 1.0 / (1.0 + self.coupling_gain * float(coupling_error) ** 2)

    def forcing_at(self, s: float) -> np.ndarray:
        """The forcing term at phase ``s`` (linear between the grid's samples; its last value
        past the end)."""
        u = min(max(s, 0.0), 1.0) * self._n
        k = min(int(u), self._n - 1)
        w = u - k
        return (1.0 - w) * self.forcing[k] + w * self.forcing[k + 1]

    def _matrices(self, tau_e: float, h: float) -> np.ndarray:
        """(8, D): the step's ``Phi`` (rows 0-3: p00, p01, p10, p11) and the FOH input gains
        (rows 4-7: G0 y, G1 y, G0 z, G1 z), per dim, cached per (tau_e, h)."""
        key = (round(tau_e, 12), h)
        m = self._cache.get(key)
        if m is None:
            rows = []
            for a, b in zip(self.alpha, self.beta):
                p, g0, g1 = _foh_matrices(tau_e, a, b, h)
                rows.append([p[0, 0], p[0, 1], p[1, 0], p[1, 1], g0[0], g1[0], g0[1], g1[1]])
            m = np.array(rows).T.copy()
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = m
        return m

    def step(self, state: OnlineState, h: float, coupling_error: float = 0.0) -> OnlineState:
        """The state ``h`` seconds later.  The phase and the transformation systems slow by
        :meth:`phase_rate` (their time constant ``tau / rate``); the goal follows the told
        target."""
        rate = self.phase_rate(coupling_error)
        tau_e = self.tau / rate
        s1 = state.s + rate * h / self.tau
        # goal dynamics, exact over the step: tau_e g' = alpha_g (target - g)
        if np.array_equal(state.g, state.target):
            g1 = state.g
        else:
            g1 = state.target + (state.g - state.target) * np.exp(-self.goal_gain * h / tau_e)
        ab = self.alpha * self.beta
        u0 = ab * state.g + self.forcing_at(state.s)
        u1 = ab * g1 + self.forcing_at(s1)
        m = self._matrices(tau_e, h)
        y, z = state.y, state.z
        y1 = m[0] * y + m[1] * z + m[4] * u0 + m[5] * u1
        z1 = m[2] * y + m[3] * z + m[6] * u0 + m[7] * u1
        return OnlineState(s1, g1.copy(), state.target.copy(), y1, z1, rate)

    def outputs(self, state: OnlineState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration (D each; the force's in the last entry) of
        ``state`` at its phase rate."""
        tau_e = self.tau / state.rate
        f = self.forcing_at(state.s)
        vel = state.z / tau_e
        acc = (self.alpha * (self.beta * (state.g - state.y) - state.z) + f) / tau_e**2
        return state.y.copy(), vel, acc


@dataclass
class RemainderRefinement:
    """Result of :func:`refine_remainder`: the forcing table (N, D) with the remainder's
    detour in it (None: the remainder already clears, the table stands), the first grid
    sample it changes from, the remainder's path before and after (M, 3, from that sample)
    and the refined one's velocity (M, 3), its clearance after 0, 1, 2, ... nodes and the
    nodes kept."""

    forcing: np.ndarray | None
    first: int
    unrefined: np.ndarray
    refined: np.ndarray
    history: list
    nodes: int
    met: bool
    velocity: np.ndarray | None = None


def refine_remainder(
    skill: OnlineSkill,
    state: OnlineState,
    model,
    required: float,
    spheres,
    plane_normal,
    canonical,
    detour,
    nodes,
    steering,
) -> RemainderRefinement:
    """The rest of ``skill``'s motion from ``state`` refined clear of obstacles (paper Sec.
    3.1), as the offline generation refines the whole drawing: the remainder is rolled out
    from the state (on the forcing table's grid, from its next sample), and
    :func:`~fmil_drake.learning.detour.avoid_obstacles` learns a detour with enhancement
    nodes, measured by ``model`` (a clearance model: the whole arm's) against ``required``
    (m).  The refined remainder's forcing is recovered from its motion (exactly, as
    :meth:`OnlineSkill.from_generated` does) and written into a copy of the table from that
    sample on: stepped from there, the skill follows the refined remainder.  Motion only
    (the first ``D - 1`` dims; the force's column stands); the goal is the state's."""
    from .detour import Rollout, avoid_obstacles

    n = skill._n
    d = skill.dims - 1
    k0 = min(int(np.ceil(state.s * n - 1e-9)), n - 2)
    # the state at the grid's sample k0 (the nominal rate: the remainder as planned)
    h = (k0 / n - state.s) * skill.tau
    st = skill.step(state, h) if h > 1e-12 else state
    s = np.arange(k0, n + 1) / n
    t = s * skill.tau
    f = skill.forcing[k0:, :d]
    a, b = float(skill.alpha[0]), float(skill.beta[0])
    y0, yd0, g = st.y[:d], st.z[:d] / skill.tau, st.g[:d]
    rollout = Rollout(
        t,
        s,
        f,
        y0,
        yd0,
        g,
        skill.tau,
        a,
        b,
        canonical,
        lambda x: np.column_stack(
            [np.interp(x, np.arange(n + 1) / n, skill.forcing[:, j]) for j in range(d)]
        ),
    )
    base = linear_rollout(t, f, y0, yd0, g, skill.tau, a, b)[0]
    det = avoid_obstacles(
        rollout,
        base,
        model,
        required,
        spheres,
        plane_normal,
        detour,
        nodes,
        steering,
        require_clearance=False,
    )
    if det.motion is None:
        return RemainderRefinement(None, k0, base, base, det.history, 0, det.met)
    y, yd, ydd = det.motion
    tau = skill.tau
    table = skill.forcing.copy()
    table[k0:, :d] = tau**2 * ydd - a * (b * (g[None, :] - y) - tau * yd)
    return RemainderRefinement(table, k0, base, y, det.history, det.nodes, det.met, yd)
