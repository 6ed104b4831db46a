"""The physical world: a UR5 with its task's tool on its flange, a surface, optional obstacles.

:func:`add_scene` adds a discrete (SAP) ``MultibodyPlant`` and its ``SceneGraph`` to a
``DiagramBuilder`` from a :class:`~fmil_drake.io.scenario.Cell` and returns a
:class:`SceneHandles` with everything later stages need.  :func:`make_plant_model` builds the
same robot alone (no board, no obstacles) as a *model* for controllers and observers, optionally
with a mass error (robustness tests).
"""

from __future__ import annotations

import functools
import os
import re
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import GeometryId, ProximityProperties, SceneGraph, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import Frame, ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from ..errors import DrakeSetupError
from ..io.scenario import Cell, SimulationConfig
from ..paths import MODELS_PACKAGE, model_url, models_dir

UR5_URL = model_url("ur5/ur5.urdf")
BOARD_URL = model_url("whiteboard/whiteboard.sdf")
#: Obstacle colour in visualizations.
OBSTACLE_RGBA = np.array([0.9, 0.45, 0.1, 0.6])


@dataclass
class SceneHandles:
    """What :func:`add_scene` created. Frames are plant frames; ``obstacles`` are geometry ids."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    ur5: ModelInstanceIndex
    pen: ModelInstanceIndex
    board: ModelInstanceIndex
    base_frame: Frame
    tool0: Frame
    pen_tip: Frame
    board_surface: Frame
    #: Pose of the writing surface in the world (= robot base) frame; +z is its outward normal.
    X_W_board: RigidTransform
    obstacles: list[GeometryId] = field(default_factory=list)

    @property
    def board_normal(self) -> np.ndarray:
        return self.X_W_board.rotation().col(2)

    def robot_geometries(self) -> list[GeometryId]:
        """Collision geometries of the arm and the pen (for obstacle distances)."""
        ids = []
        for instance in (self.ur5, self.pen):
            for body_index in self.plant.GetBodyIndices(instance):
                ids += self.plant.GetCollisionGeometriesForBody(self.plant.get_body(body_index))
        return ids


def board_pose(center, normal) -> RigidTransform:
    """Pose of the board's ``surface`` frame: origin ``center``, +z along the outward ``normal``.

    The in-plane axes are chosen so that, for a vertical board, surface +y points up (world +z)
    and surface +x completes a right-handed frame; drawings are laid out in (x, y) of this frame.
    """
    z = np.asarray(normal, float)
    z = z / np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0])
    if abs(z @ up) > 0.99:  # a horizontal board: use world +x as "up" on it
        up = np.array([1.0, 0.0, 0.0])
    y = up - (up @ z) * z
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), np.asarray(center, float))


def make_parser(plant: MultibodyPlant) -> Parser:
    """A ``Parser`` whose package map knows ``package://fmil_drake_models``.

    Raises :class:`~fmil_drake.errors.DrakeSetupError` with what to do when Drake refuses to
    create a parser (Drake 1.51 registers its remote ``drake_models`` package in every parser,
    and fails at once when ``DRAKE_ALLOW_NETWORK`` forbids package downloads and its cache has
    no copy; this project never uses that package).
    """
    try:
        parser = Parser(plant)
    except RuntimeError as e:
        if "DRAKE_ALLOW_NETWORK" not in str(e):
            raise
        raise DrakeSetupError(
            "Drake cannot create a model parser: DRAKE_ALLOW_NETWORK="
            f"{os.environ.get('DRAKE_ALLOW_NETWORK', '')!r} forbids its package downloads and "
            "Drake 1.51 registers its remote 'drake_models' package in every parser.  "
            "fmil-drake downloads nothing: unset DRAKE_ALLOW_NETWORK, or allow 'package_map' "
            "in it (e.g. DRAKE_ALLOW_NETWORK=package_map:meshcat)"
        ) from e
    parser.package_map().Add(MODELS_PACKAGE, str(models_dir()))
    return parser


def _plant_config(sim: SimulationConfig) -> MultibodyPlantConfig:
    # Sampled output ports (Drake's default, made explicit): the plant's net actuation and
    # contact outputs report the step that just ended, which the momentum observer relies on.
    return MultibodyPlantConfig(
        time_step=sim.time_step,
        contact_model=sim.contact_model,
        discrete_contact_approximation=sim.discrete_contact_approximation,
        use_sampled_output_ports=True,
    )


def tool_url(cell: Cell) -> str:
    """The cell's tool model (its task's: the pen for drawing)."""
    return cell.tool_url


def _add_robot(
    plant: MultibodyPlant, parser: Parser, ur5_urdf: str | None = None, *, tool: str
) -> tuple[ModelInstanceIndex, ModelInstanceIndex]:
    """UR5 welded to the world at its base, the tool (model URL ``tool``: its link ``tool``)
    welded to its flange (tool0)."""
    if ur5_urdf is None:
        (ur5,) = parser.AddModels(url=UR5_URL)
    else:
        (ur5,) = parser.AddModelsFromString(ur5_urdf, "urdf")
    (pen,) = parser.AddModels(url=tool)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link", ur5))
    plant.WeldFrames(plant.GetFrameByName("tool0", ur5), plant.GetFrameByName("tool", pen))
    return ur5, pen


def add_scene(builder: DiagramBuilder, cell: Cell, joint_damping=None) -> SceneHandles:
    """Add plant + scene graph with UR5, pen, board and obstacles; finalize the plant.

    ``joint_damping`` (6 values, N m s/rad; default none): the joints' viscous friction, which
    the discrete solver treats implicitly (``fmil_drake.world.sensing``)."""
    plant, scene_graph = AddMultibodyPlant(_plant_config(cell.simulation), builder)
    parser = make_parser(plant)
    ur5, pen = _add_robot(plant, parser, tool=cell.tool_url)
    if joint_damping is not None:
        joints = [j for j in plant.GetJointIndices(ur5) if plant.get_joint(j).num_velocities()]
        for j, d in zip(joints, joint_damping, strict=True):
            plant.get_mutable_joint(j).set_default_damping(float(d))
    (board,) = parser.AddModels(url=BOARD_URL)
    X_W_board = board_pose(cell.board.center, cell.board.normal)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("surface", board), X_W_board)

    obstacles = []
    for i, ob in enumerate(cell.obstacles):
        X, sphere = obstacle_shape(ob)
        # Anchored like the board, so the board and the obstacles never collide with each
        # other (Drake filters anchored-anchored pairs); the arm does collide with them.
        gid = plant.RegisterCollisionGeometry(
            plant.world_body(), X, sphere, f"obstacle_{i}", ProximityProperties()
        )
        plant.RegisterVisualGeometry(
            plant.world_body(), X, sphere, f"obstacle_{i}_visual", OBSTACLE_RGBA
        )
        obstacles.append(gid)
    if cell.fixture is not None:
        cell.fixture(plant, parser, cell.board)
    plant.Finalize()
    handles = SceneHandles(
        plant=plant,
        scene_graph=scene_graph,
        ur5=ur5,
        pen=pen,
        board=board,
        base_frame=plant.GetFrameByName("base_link", ur5),
        tool0=plant.GetFrameByName("tool0", ur5),
        pen_tip=plant.GetFrameByName("tool_tip", pen),
        board_surface=plant.GetFrameByName("surface", board),
        X_W_board=X_W_board,
        obstacles=obstacles,
    )
    exclude_robot_self_collisions(handles)
    return handles


def exclude_robot_self_collisions(scene: SceneHandles) -> None:
    """Filter the contact (and distance) queries between the arm's and the tool's own
    geometries, so that each step's point-contact query considers only what can touch: the
    robot and tool against the board and the obstacles.  (Drake already filters adjacent
    links; the rest of the chain never reaches itself in these scenes, and the scene checks
    treat it as one rigid chain, :mod:`fmil_drake.world.scene_checks`.)"""
    from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

    robot = GeometrySet(scene.robot_geometries())
    scene.scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(robot)
    )


def obstacle_shape(ob) -> tuple[RigidTransform, object]:
    """The pose in the world and the Drake shape of an ``ObstacleConfig`` (sphere, box or
    cylinder)."""
    from pydrake.geometry import Box, Cylinder
    from pydrake.math import RollPitchYaw, RotationMatrix

    if ob.box is not None:
        rpy = RollPitchYaw(np.radians(np.asarray(ob.box.rpy_deg, float)))
        return RigidTransform(rpy, np.asarray(ob.box.center, float)), Box(*ob.box.size)
    if ob.cylinder is not None:
        c = ob.cylinder
        R = RotationMatrix.MakeFromOneVector(np.asarray(c.axis, float), 2)
        return RigidTransform(R, np.asarray(c.center, float)), Cylinder(c.radius, c.length)
    return RigidTransform(np.asarray(ob.center, float)), Sphere(ob.radius)


def make_plant_model(cell: Cell, mass_scale: float = 1.0) -> MultibodyPlant:
    """The robot (UR5 + pen) alone, as a finalized model for controllers and observers.

    Its generalized coordinates are the UR5's six joints, in the same order as in the scene's
    plant.  ``mass_scale`` multiplies every arm link's mass and rotational inertia (centres of
    mass kept), giving a model that differs from the simulated plant, for robustness tests.

    A finalized plant cannot change and each user makes its own Context, so the same tool,
    time step and scale give the same object: parsing the model costs tens of milliseconds,
    and a run asks for it about ten times.
    """
    return _plant_model(cell.tool_url, float(cell.simulation.time_step), float(mass_scale))


@functools.lru_cache(maxsize=16)
def _plant_model(tool: str, time_step: float, mass_scale: float) -> MultibodyPlant:
    plant = MultibodyPlant(time_step=time_step)
    urdf = None
    if mass_scale != 1.0:
        urdf = _scale_urdf_masses((models_dir() / "ur5" / "ur5.urdf").read_text(), mass_scale)
    _add_robot(plant, make_parser(plant), urdf, tool=tool)
    plant.Finalize()
    return plant


def _scale_urdf_masses(urdf: str, scale: float) -> str:
    """Multiply every ``<mass>`` and ``<inertia>`` value of a URDF text by ``scale``."""

    def mass(m: re.Match) -> str:
        return f'<mass value="{float(m.group(1)) * scale!r}"/>'

    def inertia(m: re.Match) -> str:
        return re.sub(r'="([^"]+)"', lambda v: f'="{float(v.group(1)) * scale!r}"', m.group(0))

    urdf = re.sub(r'<mass value="([^"]+)"/>', mass, urdf)
    return re.sub(r"<inertia [^>]*/>", inertia, urdf)


def _material(scene: SceneHandles, body, name: str):
    """``body``'s contact geometry's ``material`` property ``name``, or None: the contact
    geometry is the first collision geometry with a ``point_contact_stiffness`` (the pen's
    tip, not its holder, which has Drake's default friction), else the first one."""
    inspector = scene.scene_graph.model_inspector()
    props = [
        inspector.GetProximityProperties(gid)
        for gid in scene.plant.GetCollisionGeometriesForBody(body)
    ]
    props = [p for p in props if p is not None]
    contact = [p for p in props if p.HasProperty("material", "point_contact_stiffness")]
    for p in contact or props[:1]:
        if p.HasProperty("material", name):
            return p.GetProperty("material", name)
    return None


def true_contact_stiffness(scene: SceneHandles) -> float:
    """The simulator's true normal stiffness (N/m) of the tool-tip-on-surface point contact,
    read from the two geometries' material (Drake combines their ``point_contact_stiffness``
    in series).  Ground truth: for the simulated teacher and for evaluation, never for the
    control loop, whose force layer assumes or identifies its own value."""
    k_pen = _material(scene, scene.pen_tip.body(), "point_contact_stiffness")
    k_board = _material(scene, scene.board_surface.body(), "point_contact_stiffness")
    return k_pen * k_board / (k_pen + k_board)


def contact_friction(scene: SceneHandles) -> float | None:
    """The tool tip's dynamic friction coefficient on the surface, as Drake combines the two
    geometries' (Drake's ``CalcContactFrictionFromSurfaceProperties``); None where either
    has none.  For evaluation: the loop estimates it (the force layer's drag)."""
    from pydrake.multibody.plant import CalcContactFrictionFromSurfaceProperties

    a = _material(scene, scene.pen_tip.body(), "coulomb_friction")
    b = _material(scene, scene.board_surface.body(), "coulomb_friction")
    if a is None or b is None:
        return None
    return float(CalcContactFrictionFromSurfaceProperties(a, b).dynamic_friction())


def obstacle_distances(scene: SceneHandles, root_context) -> np.ndarray:
    """Signed distance (m) from each obstacle to the nearest robot or pen geometry.

    ``root_context`` is the diagram's context (or the scene graph's own).  Negative values mean
    penetration.  Returns an empty array when the cell has no obstacles.
    """
    if not scene.obstacles:
        return np.zeros(0)
    sg_context = scene.scene_graph.GetMyContextFromRoot(root_context)
    query = scene.scene_graph.get_query_output_port().Eval(sg_context)
    robot = scene.robot_geometries()
    return np.array(
        [
            min(query.ComputeSignedDistancePairClosestPoints(ob, g).distance for g in robot)
            for ob in scene.obstacles
        ]
    )
