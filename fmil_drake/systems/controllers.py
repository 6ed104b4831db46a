"""Joint controllers behind one interface, by name (``reproduction.controller``).

Every controller is a Drake system with the same ports: ``desired`` (3n: ``[Q_d, Qd_d, Qdd_d]``,
the force layer's reference), ``state`` (2n: the *measured* joint state), ``feedforward`` (n:
joint torque to add, the layer's and the friction's) in, ``torque`` (n, held over the control
period) out.  The paper's adaptive RBFNN (Sec. 4.3) and the conventional one it is compared
with are registered, and Drake's ``InverseDynamicsController`` on the nominal model as the
computed-torque baseline.  Another controller joins with :func:`register_controller`; the
builders then wire it like the others (:func:`make_controller`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder

from .rbfnn_controller import (
    AdaptiveRBFNNController,
    AdaptiveRBFNNWithoutBarrier,
    AdaptiveRBFNNWithoutSwitching,
    ConventionalRBFNNController,
)

__all__ = [
    "CONTROLLERS",
    "ComputedTorqueController",
    "ControllerInputs",
    "ControllerSpec",
    "controller_names",
    "make_controller",
    "register_controller",
]


@dataclass
class ControllerInputs:
    """What a controller is built from (a reproduction plan's part, or a tracking test's).

    ``desired_samples`` (T, 3n) the desired joint motion (it places the RBFNN's centres);
    ``gains`` the resolved RBFNN settings (:func:`~fmil_drake.systems.rbfnn_gains.resolve_gains`:
    ``p1``, ``p2`` set; the baseline uses them for the same feedback bandwidth per joint);
    ``period_s`` the control period; ``model`` the robot model the controller may use (the
    observer's, never the simulated plant); ``mass_matrix`` (n, n) or (K, n, n) at
    ``mass_matrix_times`` (K,), ``viscous_friction`` (n,), ``measurement_age_s`` (s): the
    latency compensation's model; ``initial_weights`` the network's start (None: zeros)."""

    desired_samples: np.ndarray
    gains: object
    period_s: float
    model: object = None
    initial_weights: np.ndarray | None = None
    measurement_age_s: float = 0.0
    mass_matrix: np.ndarray | None = None
    mass_matrix_times: np.ndarray | None = None
    viscous_friction: np.ndarray | None = None
    with_feedforward: bool = True


@dataclass(frozen=True)
class ControllerSpec:
    """A registered controller: its ``build(inputs) -> system`` and a line for the docs."""

    name: str
    build: Callable[[ControllerInputs], object]
    description: str
    #: Whether it has the RBFNN's ``weights`` and ``leak`` outputs (logged, in the metrics).
    adaptive_network: bool = False


def _rbfnn(cls):
    def build(i: ControllerInputs):
        return cls(
            i.desired_samples,
            i.gains,
            i.period_s,
            with_feedforward=i.with_feedforward,
            initial_weights=i.initial_weights,
            measurement_age_s=i.measurement_age_s,
            mass_matrix=i.mass_matrix,
            viscous_friction=i.viscous_friction,
            mass_matrix_times=i.mass_matrix_times,
        )

    return build


class ComputedTorqueController(Diagram):
    """Computed torque on the nominal model behind the common ports, from Drake's
    primitives: ``tau = ID(q, v, Qdd_d + kp E + kd Ed) + feedforward`` (``InverseDynamics``
    on the model: ``M vd + C v - tau_g``), with the RBFNN's feedback bandwidth per joint
    (``kd = P2 / M_kk`` at the start pose, ``kp = P1 kd``) and the command held over the control
    period, as the RBFNN's is.  Stateless but for the hold: ``InverseDynamicsController``'s
    integrator would give the loop a continuous state."""

    def __init__(self, inputs: ControllerInputs):
        super().__init__()
        from pydrake.systems.controllers import InverseDynamics
        from pydrake.systems.primitives import Adder, MatrixGain, Multiplexer, ZeroOrderHold

        if inputs.model is None or inputs.mass_matrix is None:
            raise ValueError(
                "ComputedTorqueController: needs the nominal model and its mass "
                "matrix at the start"
            )
        n = inputs.desired_samples.shape[1] // 3
        M = np.asarray(inputs.mass_matrix, float)
        M0 = M[0] if M.ndim == 3 else M
        kd = np.asarray(inputs.gains.p2, float) / np.diag(M0)
        kp = np.asarray(inputs.gains.p1, float) * kd
        #: The feedback gains per joint (1/s^2, 1/s).
        self.kp, self.kd = kp, kd
        Kp, Kd, eye = np.diag(kp), np.diag(kd), np.eye(n)
        # [Q_d, Qd_d, Qdd_d, q, v] -> Qdd_d + kp (Q_d - q) + kd (Qd_d - v)
        law = np.hstack([Kp, Kd, eye, -Kp, -Kd])
        b = DiagramBuilder()
        stack = b.AddNamedSystem("desired_and_state", Multiplexer([3 * n, 2 * n]))
        accel = b.AddNamedSystem("feedback_acceleration", MatrixGain(law))
        dyn = b.AddNamedSystem("inverse_dynamics", InverseDynamics(inputs.model))
        total = b.AddNamedSystem("with_feedforward", Adder(2, n))
        hold = b.AddNamedSystem("hold", ZeroOrderHold(inputs.period_s, n))
        b.Connect(stack.get_output_port(), accel.get_input_port())
        b.Connect(accel.get_output_port(), dyn.get_input_port_desired_acceleration())
        b.Connect(dyn.get_output_port_generalized_force(), total.get_input_port(0))
        b.Connect(total.get_output_port(), hold.get_input_port())
        b.ExportInput(stack.get_input_port(0), "desired")
        b.ExportInput(stack.get_input_port(1), "state")
        b.ConnectInput("state", dyn.get_input_port_estimated_state())
        b.ExportInput(total.get_input_port(1), "feedforward")
        b.ExportOutput(hold.get_output_port(), "torque")
        b.BuildInto(self)
        self.desired_input = self.GetInputPort("desired")
        self.state_input = self.GetInputPort("state")
        self.feedforward_input = self.GetInputPort("feedforward")
        self.torque_output = self.GetOutputPort("torque")
        self.weights_output = self.leak_output = None
        self.period_s = float(inputs.period_s)
        self.hold = hold


#: The registry: name -> :class:`ControllerSpec`.
CONTROLLERS: dict[str, ControllerSpec] = {}


def register_controller(spec: ControllerSpec) -> None:
    """Add ``spec`` to :data:`CONTROLLERS` (a name may be registered once)."""
    if spec.name in CONTROLLERS:
        raise ValueError(f"controller {spec.name!r} is registered already")
    CONTROLLERS[spec.name] = spec


def controller_names() -> tuple[str, ...]:
    return tuple(CONTROLLERS)


def make_controller(name: str, inputs: ControllerInputs):
    """The registered controller ``name`` built from ``inputs``."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}: expected one of {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name].build(inputs)


for _spec in (
    ControllerSpec(
        "adaptive",
        _rbfnn(AdaptiveRBFNNController),
        "the paper's adaptive RBFNN (barrier, switching delta-modification)",
        True,
    ),
    ControllerSpec(
        "conventional",
        _rbfnn(ConventionalRBFNNController),
        "an RBFNN with a fixed leak and no barrier (the paper's comparison)",
        True,
    ),
    ControllerSpec(
        "adaptive_without_barrier",
        _rbfnn(AdaptiveRBFNNWithoutBarrier),
        "ablation: the adaptive RBFNN with the barrier off",
        True,
    ),
    ControllerSpec(
        "adaptive_without_switching",
        _rbfnn(AdaptiveRBFNNWithoutSwitching),
        "ablation: the adaptive RBFNN with the switching leak off",
        True,
    ),
    ControllerSpec(
        "computed_torque",
        ComputedTorqueController,
        "baseline: Drake's InverseDynamicsController on the nominal model",
    ),
):
    register_controller(_spec)
