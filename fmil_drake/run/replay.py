"""Visual replay: a self-contained Meshcat recording of a reproduction, viewable offline.

:func:`write_replay` rebuilds the scene with Drake (:func:`fmil_drake.world.scene.add_scene` with
the *real* board, :func:`~fmil_drake.diagrams.reproduction.real_board_scenario`), attaches Drake's
``MeshcatVisualizer``, and *replays* the logged joint positions (it does not re-simulate): the
1 kHz log is resampled to ``fps`` frames, each frame is published into a Meshcat recording, and
``Meshcat.StaticHtml()`` writes one HTML file that carries the viewer's JavaScript, the scene
and the animation (no network access needed to view it; the animation plays once on load and
stays on its last frame, the full drawing; the viewer's Animations panel replays it).

The **ink trace** is the pen tip, where ``ink_mask`` is true, projected onto the real board
surface and drawn ``ink_offset_m`` in front of it as a flat ribbon (``ink_width_m`` wide,
a Meshcat triangle mesh: WebGL lines are one pixel wide).  It is split into segments of
``ink_segment_s`` of drawing time; each segment is hidden at the start of the recording and
made visible, through the animation's ``visible`` track, when the pen has drawn it.

Meshcat is a web server: it is bound to ``localhost`` only, and it is shut down before
:func:`write_replay` returns (also on error).  Drake refuses to start Meshcat when the
``DRAKE_ALLOW_NETWORK`` environment variable is set and does not list ``meshcat`` (e.g.
``none``); :func:`write_replay` then raises :class:`ReplayError` saying so.
"""

from __future__ import annotations

import gc
import logging
import os
from pathlib import Path

import numpy as np

from ..errors import FmilError
from ..io.scenario import Scenario

log = logging.getLogger(__name__)

#: Ink colour (a dark blue whiteboard marker), RGBA.
INK_RGBA = (0.05, 0.15, 0.65, 1.0)
#: Meshcat path of the ink trace segments.
INK_PATH = "/replay/ink"


class ReplayError(FmilError, RuntimeError):
    """The replay could not be written (Meshcat could not start, or bad replay data)."""


def meshcat_allowed() -> bool:
    """Whether ``DRAKE_ALLOW_NETWORK`` lets Drake start Meshcat (unset or empty: yes; else a
    ':'-separated list of allowed components, e.g. ``meshcat`` or ``lcm:meshcat``)."""
    value = os.environ.get("DRAKE_ALLOW_NETWORK", "")
    return not value or "meshcat" in value.split(":")


def start_local_meshcat(port: int | None = None):
    """A ``Meshcat`` server bound to ``localhost`` only (Drake's default binds every interface).

    ``port=None`` lets Drake pick the first free port in 7000-7099.  Raises
    :class:`ReplayError` when Meshcat cannot start.
    """
    from pydrake.geometry import Meshcat, MeshcatParams

    if not meshcat_allowed():
        raise ReplayError(
            "cannot write the replay: Meshcat is disabled by DRAKE_ALLOW_NETWORK="
            f"{os.environ['DRAKE_ALLOW_NETWORK']!r} (add 'meshcat' to its ':'-separated list; "
            "the server binds to localhost only)"
        )
    params = MeshcatParams(host="localhost")
    if port is not None:
        params.port = int(port)
    try:
        return Meshcat(params)
    except RuntimeError as e:
        where = f"port {port}" if port is not None else "any port in 7000-7099"
        raise ReplayError(
            f"cannot write the replay: Meshcat could not start on localhost ({where}): {e}"
        ) from e


def frame_times(t: np.ndarray, fps: float) -> np.ndarray:
    """Frame times ``0, 1/fps, ...`` covering ``[t[0], t[-1]]`` (the last sample included)."""
    n = int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    ft = t[0] + np.arange(n) / fps
    if t[-1] - ft[-1] > 1e-9:
        ft = np.append(ft, t[-1])
    return ft


def resample(t: np.ndarray, x: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Linear interpolation of the rows of ``x`` (T, n) at ``times``."""
    return np.column_stack([np.interp(times, t, x[:, j]) for j in range(x.shape[1])])


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` index ranges where ``mask`` is true."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(d[::2], d[1::2]))


def _decimate(points: np.ndarray, min_step: float) -> np.ndarray:
    """Indices of points at least ``min_step`` apart along the path (first and last kept)."""
    keep = [0]
    for i in range(1, len(points)):
        if np.linalg.norm(points[i] - points[keep[-1]]) >= min_step:
            keep.append(i)
    if keep[-1] != len(points) - 1:
        keep.append(len(points) - 1)
    return np.asarray(keep)


def ribbon_mesh(
    points: np.ndarray, normal: np.ndarray, width: float
) -> tuple[np.ndarray, np.ndarray]:
    """A flat strip ``width`` wide along the polyline ``points`` (K, 3), in the plane whose
    normal is ``normal``: vertices (3, 2K) and triangles (3, 2K - 2), Meshcat's layout.

    A single point (or a polyline shorter than the width) becomes a small square dot.
    """
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    p = np.asarray(points, float)
    if len(p) < 2 or np.ptp(p, axis=0).max() < 1e-9:
        a = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        a /= np.linalg.norm(a)
        c = p[0]
        p = np.array([c - 0.5 * width * a, c + 0.5 * width * a])
    tangent = np.gradient(p, axis=0)
    tangent -= np.outer(tangent @ n, n)
    lengths = np.linalg.norm(tangent, axis=1)
    # Repeated points: borrow the nearest valid tangent.
    valid = lengths > 1e-12
    if not valid.any():
        tangent[:] = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        lengths[:] = np.linalg.norm(tangent[0])
        valid[:] = True
    idx = np.flatnonzero(valid)
    nearest = idx[np.clip(np.searchsorted(idx, np.arange(len(p))), 0, len(idx) - 1)]
    tangent = tangent[nearest] / lengths[nearest, None]
    side = np.cross(n, tangent) * (0.5 * width)
    vertices = np.empty((2 * len(p), 3))
    vertices[0::2] = p - side
    vertices[1::2] = p + side
    k = np.arange(len(p) - 1)
    faces = np.concatenate(
        [np.stack([2 * k, 2 * k + 1, 2 * k + 2]), np.stack([2 * k + 1, 2 * k + 3, 2 * k + 2])],
        axis=1,
    )
    return np.asfortranarray(vertices.T), np.asfortranarray(faces.astype(np.int32))


def ink_segments(
    t: np.ndarray,
    tip: np.ndarray,
    ink_mask: np.ndarray,
    board_center,
    board_normal,
    offset: float,
    segment_s: float,
    min_step: float,
) -> list[tuple[float, np.ndarray]]:
    """The ink trace as ``[(time drawn, points (K, 3)), ...]``: the tip where ``ink_mask``
    is true, projected onto the board plane and lifted ``offset`` along its normal, cut into
    pieces of ``segment_s`` (consecutive pieces share their end point, no gaps)."""
    c = np.asarray(board_center, float)
    n = np.asarray(board_normal, float) / np.linalg.norm(board_normal)
    on_board = tip - np.outer((tip - c) @ n, n) + offset * n
    out = []
    for start, stop in _runs(ink_mask):
        rt, rp = t[start:stop], on_board[start:stop]
        keep = _decimate(rp, min_step)
        rt, rp = rt[keep], rp[keep]
        edges = np.arange(rt[0], rt[-1], segment_s)[1:]
        # (arange's last edge may round past rt[-1]: a cut past the end is the end)
        inner = np.minimum(np.searchsorted(rt, edges), len(rt) - 1)
        cuts = np.unique(np.concatenate([[0], inner, [len(rt) - 1]]))
        if len(cuts) == 1:  # a single point: a dot
            out.append((float(rt[0]), rp[:1]))
            continue
        for a, b in zip(cuts[:-1], cuts[1:]):
            out.append((float(rt[b]), rp[a : b + 1]))
    return out


def _default_camera(X_W_board) -> tuple[np.ndarray, np.ndarray]:
    """Camera position and target: in front of the board, beside the arm (whose base is the
    world origin), looking at the board and the arm."""
    c = X_W_board.translation()
    n = X_W_board.rotation().col(2)  # outward normal, towards the robot
    lateral = X_W_board.rotation().col(0)  # in-plane; -x is the robot's left for the default
    up = np.array([0.0, 0.0, 1.0])
    target = 0.7 * c + 0.05 * up
    camera = target + 0.7 * (c - target + 1.2 * n - 1.0 * lateral + 0.3 * up)
    return camera, target


def write_replay(
    scenario: Scenario,
    t,
    q,
    tip,
    ink_mask,
    path_html,
    fps: float = 30.0,
    *,
    ink_segment_s: float = 0.1,
    ink_width_m: float = 0.004,
    ink_offset_m: float = 0.001,
    ink_min_step_m: float = 0.0005,
    camera=None,
    port: int | None = None,
) -> Path:
    """Write ``path_html``: a self-contained Meshcat recording of a reproduction.

    Parameters
    ----------
    scenario : the scenario that was reproduced (the board is placed where it really was,
        ``reproduction.board_offset_m`` off the assumed one).
    t : (T,) log times (s), increasing.
    q : (T, 6) logged UR5 joint positions.
    tip : (T, 3) pen-tip positions in the world (e.g. forward kinematics of ``q``).
    ink_mask : (T,) bool, where the pen leaves ink (the drawing phase, or the true contact).
    path_html : the file to write (parent folders are created).
    fps : frames per second of the recording (the logs are linearly interpolated).
    ink_segment_s, ink_width_m, ink_offset_m, ink_min_step_m : the trace's time resolution,
        ribbon width, distance in front of the board surface, and point spacing.
    camera : ``(camera_in_world, target_in_world)``, or None for a view of the arm and board.
    port : Meshcat's port, or None for the first free one in 7000-7099.

    Returns the path written.  Raises :class:`ReplayError` when Meshcat cannot start, and
    ``ValueError`` on inconsistent inputs.  Meshcat binds to localhost only and is shut down
    before returning.
    """
    t = np.asarray(t, float).ravel()
    q = np.atleast_2d(np.asarray(q, float))
    tip = np.atleast_2d(np.asarray(tip, float))
    ink_mask = np.asarray(ink_mask, bool).ravel()
    if len(t) < 1 or q.shape[0] != len(t) or tip.shape != (len(t), 3) or ink_mask.shape != t.shape:
        raise ValueError(
            f"write_replay: t {t.shape}, q {q.shape}, tip {tip.shape} and "
            f"ink_mask {ink_mask.shape} must have the same number of rows "
            "(tip: 3 columns)"
        )
    if np.any(np.diff(t) <= 0):
        raise ValueError("write_replay: t must be strictly increasing")
    if fps <= 0:
        raise ValueError(f"write_replay: fps must be positive, got {fps}")
    path_html = Path(path_html)
    meshcat = start_local_meshcat(port)
    try:
        html = _record(
            meshcat,
            scenario,
            t,
            q,
            tip,
            ink_mask,
            fps,
            ink_segment_s,
            ink_width_m,
            ink_offset_m,
            ink_min_step_m,
            camera,
        )
    finally:
        # The server stops when the last reference to the C++ Meshcat goes (_record drops
        # the visualizer's).
        del meshcat
        gc.collect()
    path_html.parent.mkdir(parents=True, exist_ok=True)
    path_html.write_text(html, encoding="utf-8")
    log.debug("replay written to %s (%.1f MB)", path_html, len(html) / 1e6)
    return path_html


def _record(
    meshcat,
    scenario,
    t,
    q,
    tip,
    ink_mask,
    fps,
    ink_segment_s,
    ink_width_m,
    ink_offset_m,
    ink_min_step_m,
    camera,
) -> str:
    from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, Rgba
    from pydrake.systems.framework import DiagramBuilder

    from ..diagrams.reproduction import real_board_scenario
    from ..world.scene import add_scene

    # Everything that holds a reference to the Meshcat server (the visualizer, the diagram
    # and its contexts) is dropped in `finally`, even when an exception, whose traceback
    # keeps this frame alive, is on its way: the server must not outlive the call.
    builder = scene = visualizer = diagram = context = None
    try:
        builder = DiagramBuilder()
        scene = add_scene(builder, real_board_scenario(scenario).cell())
        n = scene.plant.num_positions(scene.ur5)
        if q.shape[1] != n:
            raise ValueError(f"write_replay: q has {q.shape[1]} columns, the UR5 has {n} joints")
        params = MeshcatVisualizerParams()
        params.publish_period = 1.0 / fps
        params.delete_on_initialization_event = False
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene.scene_graph, meshcat, params)
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        plant_context = scene.plant.GetMyMutableContextFromRoot(context)
        vis_context = visualizer.GetMyContextFromRoot(context)

        X_W_board = scene.X_W_board
        normal = X_W_board.rotation().col(2)
        cam, target = camera if camera is not None else _default_camera(X_W_board)
        meshcat.SetCameraPose(np.asarray(cam, float), np.asarray(target, float))
        meshcat.SetProperty("/Axes", "visible", False)

        times = frame_times(t, fps)
        qs = resample(t, q, times)
        t0 = times[0]
        meshcat.StartRecording(frames_per_second=fps, set_visualizations_while_recording=True)
        for tk, qk in zip(times, qs):
            context.SetTime(tk - t0)
            scene.plant.SetPositions(plant_context, scene.ur5, qk)
            visualizer.ForcedPublish(vis_context)

        segments = ink_segments(
            t,
            tip,
            ink_mask,
            X_W_board.translation(),
            normal,
            ink_offset_m,
            ink_segment_s,
            ink_min_step_m,
        )
        rgba = Rgba(*INK_RGBA)
        for i, (_, pts) in enumerate(segments):
            vertices, faces = ribbon_mesh(pts, normal, ink_width_m)
            meshcat.SetTriangleMesh(f"{INK_PATH}/{i:05d}", vertices, faces, rgba)
            meshcat.SetProperty(f"{INK_PATH}/{i:05d}", "visible", False, 0.0)
        for i, (tk, _) in enumerate(segments):
            # Shown on the first frame at or after the pen drew the segment's last point.
            shown = min(np.ceil((tk - t0) * fps - 1e-6) / fps, times[-1] - t0)
            meshcat.SetProperty(f"{INK_PATH}/{i:05d}", "visible", True, float(shown))
        meshcat.StopRecording()
        animation = meshcat.get_mutable_recording()
        animation.set_autoplay(True)
        animation.set_repetitions(1)
        animation.set_clamp_when_finished(True)
        meshcat.PublishRecording()
        return meshcat.StaticHtml()
    finally:
        builder = scene = visualizer = diagram = context = None
        plant_context = vis_context = meshcat = None  # noqa: F841
