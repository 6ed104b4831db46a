"""Ground truth of the pen-on-board contact, read from the simulator's contact results.

Used for evaluation and tests only: nothing in a controller or observer reads it.  Two forms
with the same output layout (:data:`TRUTH_FIELDS`):

* :class:`PenContactTruth`, a LeafSystem reading the plant's ``ContactResults`` per step (a
  Python pass over the contact pairs, about 25 us per step);
* :func:`pen_contact_truth_from_log`, after the simulation, from the logged
  *generalized contact forces* of the arm (a C++ vector port, logged by Drake at no Python
  cost) and the logged joint positions.  The contact solver's forces on the arm and pen are
  ``tau_c = J^T [m; F]`` with ``J`` the 6 x 6 spatial Jacobian of the pen-tip frame and
  ``[m; F]`` the contact wrench about the tip: ``J`` is invertible away from singularities,
  so the contact force ``F`` is recovered exactly.  Valid while the pen is the robot's only
  contact (any other contact on the arm, e.g. with an obstacle, would be lumped in: the run's
  obstacle clearance tells).  The penetration depth is the tip sphere's overlap with the board
  plane.  The reproduction diagram uses this form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Sphere
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import BasicVector, Context, LeafSystem

#: Layout of the output vector.
TRUTH_FIELDS = ("fx", "fy", "fz", "normal_force", "penetration", "in_contact")


class PenContactTruth(LeafSystem):
    """The force the board exerts on the pen, and how deep the pen tip penetrates.

    Input ``contact_results`` (the plant's ``get_contact_results_output_port()``).
    Output ``truth`` = [F_W (3, on the pen, from the board), pressing force
    F_W . n (N, >= 0 when the pen presses: the board pushes the pen out along n), penetration depth
    (m), in-contact flag]. Contacts between other bodies are ignored.  Point pairs and hydroelastic
    patches alike.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        pen_body: BodyIndex,
        board_body: BodyIndex,
        board_normal: np.ndarray,
    ):
        super().__init__()
        self._pen = pen_body
        self._board = board_body
        self._normal = np.asarray(board_normal, float).copy()
        self._normal_floats = tuple(self._normal.tolist())
        self._out = np.zeros(len(TRUTH_FIELDS))
        self._pen_geometries = set(plant.GetCollisionGeometriesForBody(plant.get_body(pen_body)))
        self._board_geometries = set(
            plant.GetCollisionGeometriesForBody(plant.get_body(board_body))
        )
        self.contact_results_input = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults())
        )
        self.truth_output = self.DeclareVectorOutputPort(
            "truth", BasicVector(len(TRUTH_FIELDS)), self._calc
        )

    def _calc(self, context: Context, out: BasicVector) -> None:
        results = self.contact_results_input.Eval(context)
        count = results.num_point_pair_contacts()
        patches = results.num_hydroelastic_contacts()
        if count == 0 and patches == 0:
            out.SetZero()
            return
        force = None  # (summed as the pairs come: no array until one is the pen's)
        depth = 0.0
        # Hydroelastic patches (a compliant tool, simulation.contact_model
        # hydroelastic_with_fallback): F_Ac_W is the force on the body of the surface's
        # geometry M.  They report no depth (the penetration field stays the point pairs').
        for i in range(patches):
            info = results.hydroelastic_contact_info(i)
            s = info.contact_surface()
            m, n = s.id_M(), s.id_N()
            if m in self._pen_geometries and n in self._board_geometries:
                F = info.F_Ac_W().translational()
            elif m in self._board_geometries and n in self._pen_geometries:
                F = -info.F_Ac_W().translational()
            else:
                continue
            force = F if force is None else force + F
        board, pen = self._board, self._pen
        for i in range(count):
            info = results.point_pair_contact_info(i)
            a = info.bodyA_index()
            # contact_force() is the force on body B, applied at the contact point.
            if a == board:
                if info.bodyB_index() != pen:
                    continue
                F = info.contact_force()
            elif a == pen:
                if info.bodyB_index() != board:
                    continue
                F = -info.contact_force()
            else:
                continue
            force = F if force is None else force + F
            d = info.point_pair().depth
            if d > depth:
                depth = d
        if force is None:  # no contact between the pen and the board
            out.SetZero()
            return
        v = self._out
        v[:3] = force
        fx, fy, fz = v[:3].tolist()
        n0, n1, n2 = self._normal_floats
        v[3] = fx * n0 + fy * n1 + fz * n2
        v[4] = depth
        v[5] = 1.0
        out.SetFromVector(v)


@dataclass(frozen=True)
class PenTipSphere:
    """The pen's rounded tip: its sphere's centre in the pen-tip frame (m) and radius (m)."""

    centre_in_tip: np.ndarray
    radius: float

    @classmethod
    def from_scene(cls, plant: MultibodyPlant, scene_graph, tip_frame) -> PenTipSphere:
        """The sphere collision geometry of the tip frame's body nearest to the frame."""
        inspector = scene_graph.model_inspector()
        X_BT = tip_frame.GetFixedPoseInBodyFrame()
        best = None
        for gid in plant.GetCollisionGeometriesForBody(tip_frame.body()):
            shape = inspector.GetShape(gid)
            if not isinstance(shape, Sphere):
                continue
            p_T = X_BT.inverse().multiply(inspector.GetPoseInFrame(gid).translation())
            if best is None or np.linalg.norm(p_T) < np.linalg.norm(best[0]):
                best = (p_T, shape.radius())
        if best is None:
            raise ValueError(
                f"PenTipSphere: body {tip_frame.body().name()!r} has no sphere collision geometry"
            )
        return cls(np.asarray(best[0], float), float(best[1]))


def pen_contact_truth_from_log(
    kinematics,
    q: np.ndarray,
    tau_contact: np.ndarray,
    tip: PenTipSphere,
    board_center,
    board_normal,
) -> np.ndarray:
    """Pen-on-board ground truth (T, 6), fields :data:`TRUTH_FIELDS`, from logged samples.

    ``kinematics``: a :class:`fmil_drake.world.trajectory.ChainKinematics` of the arm to the
    pen-tip frame; ``q`` (T, n) joint positions and ``tau_contact`` (T, n) the plant's generalized
    contact forces of the arm, logged at the same times t_k, every plant step;
    ``board_center``/``board_normal``: the real board's surface (outward normal).  See the
    module docstring for the method and its validity.

    Timing: the plant's sampled contact outputs at t_k belong to its step t_{k-1} -> t_k,
    whose contact problem (contact point, Jacobian, penetration) was posed at q_{k-1}; each
    contact sample is therefore paired with the *previous* sample's configuration (the first
    with its own).  The result then equals :class:`PenContactTruth` on the same run (to 4e-15
    N in the tests), where pairing with q_k would be off by the tip's motion over one step.
    """
    q = np.atleast_2d(np.asarray(q, float))
    tau_c = np.atleast_2d(np.asarray(tau_contact, float))
    if len(q) != len(tau_c):
        raise ValueError(
            f"pen_contact_truth_from_log: {len(q)} configurations but "
            f"{len(tau_c)} contact-force samples"
        )
    n = np.asarray(board_normal, float)
    n = n / np.linalg.norm(n)
    q_posed = np.concatenate([q[:1], q[:-1]])
    R, p, J = kinematics.fk_and_jacobian(q_posed)
    if J.shape[1] != J.shape[2]:
        raise ValueError("pen_contact_truth_from_log: needs a 6-joint arm (square Jacobian)")
    wrench = np.linalg.solve(np.swapaxes(J, 1, 2), tau_c[..., None])[..., 0]  # [m; F]
    centre = p + R @ tip.centre_in_tip
    depth = tip.radius - (centre - np.asarray(board_center, float)) @ n
    touching = depth > 0.0
    out = np.zeros((len(q), len(TRUTH_FIELDS)))
    out[:, :3] = wrench[:, 3:]
    out[:, 3] = out[:, :3] @ n
    out[:, 4] = np.where(touching, depth, 0.0)
    out[:, 5] = touching
    return out
