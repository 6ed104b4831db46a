"""What compiled per-step numerics would buy the reproduction (a decision aid, not product code).

    .venv/bin/pip install -e '.[bench]'     # numba: not a dependency of fmil-drake
    .venv/bin/python benchmarks/bench_compiled_kernels.py [--pairs 4] [--seconds 6]

The momentum observer's and the RBFNN controller's per-step arithmetic (the observer's
integration and tip-force solve, the controller's error transform, network, torque and weight
update) are replaced, by monkeypatching, with numba-compiled loops that compute the same
numbers; Drake's multibody calls, the port evaluations and the state reads and writes stay as
they are.  The default scenario's reproduction (a drawing of ``--seconds``, from the demo's
``runs/demo/skill.npz``; run ``make demo`` first) is simulated in fresh processes, alternating
plain and compiled, ``--pairs`` times; each line shows the real-time factor and a check that
both give the same run.  See docs/DESIGN.md, "Performance".
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _kernels():
    from numba import njit

    @njit(cache=True)
    def obs_kernel(M, old, v, u, tau, rprev, gain, dt, internal, r):
        n = v.shape[0]
        for i in range(n):
            s = 0.0
            p = 0.0
            for j in range(n):
                s += (M[i, j] - old[3 * n + i * n + j]) * 0.5 * (v[j] + old[2 * n + j])
                p += M[i, j] * v[j]
            I_k = old[i] + dt * tau[i] + 0.5 * dt * (u[i] + old[n + i] + rprev[i]) + s
            ri = gain[i] * (p - I_k)
            internal[i] = I_k + 0.5 * dt * ri
            r[i] = ri
            internal[n + i] = u[i]
            internal[2 * n + i] = v[i]
            for j in range(n):
                internal[3 * n + i * n + j] = M[i, j]

    @njit(cache=True)
    def tip_force_kernel(J, r, out):
        a = np.zeros((3, 3))
        b = np.zeros(3)
        for i in range(3):
            for k in range(J.shape[1]):
                b[i] += J[i, k] * r[k]
                for j in range(3):
                    a[i, j] += J[i, k] * J[j, k]
        c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[1, 2]
        c01 = a[0, 2] * a[1, 2] - a[0, 1] * a[2, 2]
        c02 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
        det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
        c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[0, 2]
        c12 = a[0, 1] * a[0, 2] - a[0, 0] * a[1, 2]
        c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[0, 1]
        out[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) / det
        out[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) / det
        out[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det

    @njit(cache=True)
    def ctrl_torque_kernel(
        x, d, ff, W, mid, inv_half, C2, c0, inv_w2, p1, p2, bound, bk, limit, barrier, phi, r, tau
    ):
        n = x.shape[0] // 2
        m_g = C2.shape[0]
        dd = C2.shape[1]
        an = np.empty(dd)
        for i in range(n):
            e = d[i] - x[i]
            if barrier:
                e = min(max(e, -bound[i]), bound[i])
                c = np.cos(bk[i] * e * e)
                e = e / (c * c)
            r[i] = p1[i] * e + d[n + i] - x[n + i]
        nn = 0.0
        for k in range(dd):
            a = x[k] if k < n else d[k]
            an[k] = (a - mid[k]) * inv_half[k]
            nn += an[k] * an[k]
        for j in range(m_g):
            s = c0[j] - inv_w2 * nn
            for k in range(dd):
                s += C2[j, k] * an[k]
            phi[j] = np.exp(min(s, 0.0))
        for j in range(m_g, phi.shape[0]):
            phi[j] = 1.0
        for i in range(n):
            t = p2[i] * r[i] + ff[i]
            for j in range(phi.shape[0]):
                t += W[i, j] * phi[j]
            tau[i] = min(max(t, -limit[i]), limit[i])

    @njit(cache=True)
    def ctrl_update_kernel(W, phi, r, dtL, switching, w_bar_sq, leak_div, W_new):
        n, m = W.shape
        for i in range(n):
            sq = 0.0
            for j in range(m):
                sq += W[i, j] * W[i, j]
            on = (not switching) or sq >= w_bar_sq[i]
            for j in range(m):
                w = W[i, j] + dtL[i] * r[i] * phi[j]
                W_new[i, j] = w * leak_div if on else w

    return obs_kernel, tip_force_kernel, ctrl_torque_kernel, ctrl_update_kernel


def patch() -> None:
    obs_kernel, tip_force_kernel, ctrl_torque_kernel, ctrl_update_kernel = _kernels()
    from pydrake.multibody.tree import JacobianWrtVariable

    from fmil_drake.systems import momentum_observer as mo
    from fmil_drake.systems import rbfnn_controller as rc

    def _update(self, context, xd):
        n = self._n
        r_prev = context.get_discrete_state(self._r_group).value()
        old = context.get_discrete_state(self._internal_group).value()
        x = self.state_input.Eval(context)
        tau = self.applied_torque_input.Eval(context)
        M, u = self._dynamics(x)
        obs_kernel(M, old, x[n:], u, tau, r_prev, self._gain, self._dt, self._internal, self._r)
        J = self._model.CalcJacobianTranslationalVelocity(
            self._ctx, JacobianWrtVariable.kV, self._tip, self._zero3, self._world, self._world
        )
        F = self._F if hasattr(self, "_F") else np.zeros(3)
        self._F = F
        tip_force_kernel(J, self._r, F)
        xd.get_mutable_vector(self._r_group).SetFromVector(self._r)
        xd.get_mutable_vector(self._internal_group).SetFromVector(self._internal)
        xd.get_mutable_vector(self._force_group).SetFromVector(F)

    mo.MomentumObserver._update = _update
    B = rc._RBFNNControllerBase

    def _calc_torque(self, context, out):
        x = self.state_input.Eval(context)
        d = self.desired_input.Eval(context)
        ff = self.feedforward_input.Eval(context)
        W = self._weights(context)
        net = self.network
        tau = self._tau if hasattr(self, "_tau") else np.zeros(self._n)
        self._tau = tau
        ctrl_torque_kernel(
            x,
            d,
            ff,
            W,
            net.mid,
            net.inv_half,
            net._C2,
            net._c0,
            net._inv_w2,
            self._p1,
            self._p2,
            self._bound,
            self._barrier_k,
            self._limit,
            self._barrier,
            self._step_phi,
            self._step_r,
            tau,
        )
        self._step_t = context.get_time()
        out.SetFromVector(tau)

    def _update(self, context, xd):
        W = self._weights(context)
        ctrl_update_kernel(
            W,
            self._step_phi,
            self._step_r,
            self._dtL,
            self._switching,
            self._w_bar_sq,
            self._leak_div_on,
            self._w_new,
        )
        xd.set_value(self._w_index, self._w_new_flat)

    B._calc_torque = _calc_torque
    B._update = _update


def one_run(variant: str, seconds: float) -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")
    import conftest  # noqa: F401  (offline Drake cache, as in the tests)

    if variant == "compiled":
        patch()
    from fmil_drake.diagrams.reproduction import build_reproduction_diagram, simulate_reproduction
    from fmil_drake.io.scenario import default_scenario
    from fmil_drake.learning.skill import ForceMotionSkill

    s = default_scenario()
    skill = ForceMotionSkill.load(ROOT / "runs" / "demo" / "skill.npz")
    s.reproduction.duration_s = seconds
    if variant == "compiled":  # compile the kernels outside the timed run
        from pydrake.systems.analysis import Simulator

        warm = build_reproduction_diagram(s, skill)
        sim = Simulator(warm.diagram)
        sim.Initialize()
        sim.AdvanceTo(0.01)
    rd = build_reproduction_diagram(s, skill)
    logs = simulate_reproduction(rd)
    q_end = logs.data["state"][-1, :6]
    print(
        f"{variant:8s} real-time factor {logs.realtime_factor:.2f} "
        f"({logs.wall_time_s / logs.sim_time_s * 1e3:.0f} us per step); final q checksum "
        f"{float(np.sum(q_end * np.arange(1, 7))):.12f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--variant", choices=["plain", "compiled"])
    args = ap.parse_args()
    if args.variant:
        one_run(args.variant, args.seconds)
        return
    for _ in range(args.pairs):
        for variant in ("plain", "compiled"):
            subprocess.run(
                [sys.executable, __file__, "--variant", variant, "--seconds", str(args.seconds)],
                check=True,
            )


if __name__ == "__main__":
    main()
