"""The visual replay (issue 6, item 3): a self-contained Meshcat recording of a reproduction.

The trajectory is fabricated (joint sinusoids about the start pose, a pen-tip circle on the
board), so the tests run in a few seconds without simulating.

``tests/conftest.py`` sets ``DRAKE_ALLOW_NETWORK=none`` for the whole run, and Drake then
refuses to construct a Meshcat ("Meshcat has been disabled via the DRAKE_ALLOW_NETWORK
environment variable").  The variable is a ':'-separated list of the components allowed to use
the network (``lcm``, ``meshcat``, ``package_map``); these tests set it to ``meshcat`` alone
(``monkeypatch``, restored after each test), so Meshcat may serve on localhost while
``package_map`` downloads stay disabled.
"""

from __future__ import annotations

import base64
import re
import socket
from pathlib import Path

import numpy as np
import pytest

from fmil_drake.diagrams.reproduction import real_board_scenario
from fmil_drake.io.scenario import ObstacleConfig
from fmil_drake.run import replay
from fmil_drake.run.replay import (
    INK_PATH,
    ReplayError,
    frame_times,
    ink_segments,
    ribbon_mesh,
    write_replay,
)
from fmil_drake.world.scene import board_pose

FPS = 30.0


@pytest.fixture
def allow_meshcat(monkeypatch):
    monkeypatch.setenv("DRAKE_ALLOW_NETWORK", "meshcat")


def fake_run(scenario, duration=1.5, rate=1000.0):
    """1 kHz logs: q near q0, the tip on a 3 cm circle on the real board, ink in two strokes."""
    t = np.arange(int(duration * rate) + 1) / rate
    q0 = np.asarray(scenario.robot.q0, float)
    q = q0 + 0.05 * np.sin(2 * np.pi * 0.5 * t)[:, None] * np.arange(1, 7) / 6
    real = real_board_scenario(scenario)
    X = board_pose(real.board.center, real.board.normal)
    R, c = X.rotation().matrix(), X.translation()
    phi = 2 * np.pi * t / duration
    tip = c + 0.03 * (np.cos(phi)[:, None] * R[:, 0] + np.sin(phi)[:, None] * R[:, 1])
    tip -= 0.0002 * R[:, 2]  # pressed 0.2 mm into the surface
    ink = ((t > 0.2) & (t < 0.7)) | ((t > 0.9) & (t < 1.4))
    return t, q, tip, ink


def commands(html: str) -> list[bytes]:
    """The viewer commands StaticHtml embeds (msgpack, base64 data URLs)."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)', html)
    return [base64.b64decode(b) for b in blobs]


def command_type(cmd: bytes) -> bytes:
    m = re.match(rb".{1,3}type.(\w+)", cmd, re.S)
    return m.group(1) if m else b""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listening_addresses(port: int) -> set[str]:
    """Local addresses of the sockets listening on ``port`` (Linux /proc/net/tcp{,6})."""
    out = set()
    for name in ("tcp", "tcp6"):
        table = Path("/proc/net") / name
        if not table.exists():
            continue
        for line in table.read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, hexport = local.split(":")
            if state == "0A" and int(hexport, 16) == port:  # 0A = LISTEN
                out.add(addr)
    return out


def test_replay_html_is_self_contained_with_robot_obstacles_ink_and_animation(
    scenario, allow_meshcat, tmp_path, monkeypatch
):
    scenario.obstacles = [
        ObstacleConfig(center=[0.45, 0.17, 0.60], radius=0.05),
        ObstacleConfig(center=[0.45, 0.05, 0.35], radius=0.04),
    ]
    scenario.reproduction.board_offset_m = 0.01  # replay shows the real board
    seen = {}
    start = replay.start_local_meshcat

    def spy(port=None):
        meshcat = start(port)
        seen["url"] = meshcat.web_url()
        seen["listening"] = listening_addresses(meshcat.port())
        return meshcat

    monkeypatch.setattr(replay, "start_local_meshcat", spy)
    t, q, tip, ink = fake_run(scenario)
    out = write_replay(scenario, t, q, tip, ink, tmp_path / "sub" / "replay.html", fps=FPS)
    assert out == tmp_path / "sub" / "replay.html" and out.is_file()

    # Meshcat served on localhost only.
    assert re.fullmatch(r"http://localhost:\d+", seen["url"]), seen["url"]
    if Path("/proc/net/tcp").exists():
        loopback = {"0100007F", "00000000000000000000000001000000"}  # 127.0.0.1, ::1
        assert seen["listening"] and seen["listening"] <= loopback, seen["listening"]

    html = out.read_text()
    assert 0.5e6 < len(html) < 4e6
    # Self-contained: nothing loaded from elsewhere; every embedded fetch is a data: URL.
    assert not re.search(r"<(script|link|img|iframe)\b[^>]*\b(src|href)\s*=", html, re.I)
    assert not re.search(r"@import|url\(\s*['\"]?https?:", html, re.I)
    for literal in re.findall(r'fetch\(\s*["\']([^"\']{0,40})', html):
        assert literal.startswith("data:"), literal
    cmds = commands(html)
    assert cmds, "no embedded scene"
    objects = b"".join(c for c in cmds if command_type(c) == b"set_object")
    for name in (
        b"ur5/wrist_3_link",
        b"pen/tool/pen/tip",
        b"whiteboard/writing_surface",
        b"obstacle_0_visual",
        b"obstacle_1_visual",
    ):
        assert name in objects, name
    n_ink = objects.count(INK_PATH.encode() + b"/")
    assert n_ink >= 8  # 2 strokes x 0.5 s / 0.1 s segments

    (animation,) = [c for c in cmds if command_type(c) == b"set_animation"]
    assert b"/drake/visualizer/ur5/wrist_3_link" in animation
    assert b".quaternion" in animation and b".position" in animation
    assert animation.count(b".visible") == n_ink  # each ink segment appears in time
    # The camera was set (looking at the scene, not the default view).
    assert any(command_type(c) == b"set_target" for c in cmds)


def test_replay_twice_on_one_port_releases_the_server(scenario, allow_meshcat, tmp_path):
    t, q, tip, ink = fake_run(scenario, duration=0.5)
    port = free_port()
    for i in range(2):  # a leaked server would make the second start fail
        write_replay(scenario, t, q, tip, ink, tmp_path / f"r{i}.html", fps=10, port=port)
    assert not listening_addresses(port)
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))  # the port is free again


def test_replay_errors_are_clear(scenario, tmp_path, monkeypatch):
    t, q, tip, ink = fake_run(scenario, duration=0.2)
    monkeypatch.setenv("DRAKE_ALLOW_NETWORK", "none")
    with pytest.raises(ReplayError, match="DRAKE_ALLOW_NETWORK"):
        write_replay(scenario, t, q, tip, ink, tmp_path / "r.html")
    monkeypatch.setenv("DRAKE_ALLOW_NETWORK", "meshcat")
    with socket.socket() as s:  # the port is taken
        s.bind(("127.0.0.1", 0))
        s.listen()
        with pytest.raises(ReplayError, match="could not start"):
            write_replay(scenario, t, q, tip, ink, tmp_path / "r.html", port=s.getsockname()[1])
    with pytest.raises(ValueError, match="same number of rows"):
        write_replay(scenario, t, q[:-1], tip, ink, tmp_path / "r.html")
    port = free_port()
    with pytest.raises(ValueError, match="joints") as error:  # raised with Meshcat running
        write_replay(scenario, t, q[:, :5], tip, ink, tmp_path / "r.html", port=port)
    assert not listening_addresses(port), "the server outlived the failed call"
    del error
    assert not (tmp_path / "r.html").exists()


def test_ink_segments_lie_just_in_front_of_the_board_and_cover_the_strokes(scenario):
    t, _, tip, ink = fake_run(scenario)
    X = board_pose(scenario.board.center, scenario.board.normal)
    c, n = X.translation(), X.rotation().col(2)
    segs = ink_segments(t, tip, ink, c, n, offset=0.001, segment_s=0.1, min_step=0.0005)
    times = np.array([s[0] for s in segs])
    assert np.all(np.diff(times) > 0)
    assert times[0] == pytest.approx(0.3, abs=0.01) and times[-1] == pytest.approx(1.399)
    pts = np.concatenate([s[1] for s in segs])
    np.testing.assert_allclose((pts - c) @ n, 0.001, atol=1e-12)
    # Consecutive pieces of one stroke share their end point (no gaps); strokes do not join.
    joined = [np.allclose(a[1][-1], b[1][0]) for a, b in zip(segs[:-1], segs[1:])]
    assert joined.count(False) == 1
    # The ribbon is flat in the board plane, ink_width wide, two triangles per step.
    vertices, faces = ribbon_mesh(segs[0][1], n, 0.004)
    assert vertices.shape == (3, 2 * len(segs[0][1])) and faces.shape[1] == 2 * (
        len(segs[0][1]) - 1
    )
    np.testing.assert_allclose((vertices.T - c) @ n, 0.001, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(vertices[:, 0] - vertices[:, 1]), 0.004)
    # A single ink sample becomes a small dot.
    dot_v, dot_f = ribbon_mesh(segs[0][1][:1], n, 0.004)
    assert dot_v.shape == (3, 4) and dot_f.shape == (3, 2)


def test_frame_times_cover_the_log():
    t = np.arange(1001) / 1000.0
    ft = frame_times(t, 30.0)
    assert ft[0] == 0 and ft[-1] == 1.0 and np.allclose(np.diff(ft[:-1]), 1 / 30)
    assert len(frame_times(np.arange(0, 2.0001, 0.001), 10.0)) == 21


def test_ink_segments_survive_a_last_edge_rounded_past_the_run():
    """A stroke from t = 0.077 s to 0.227 s on the 1 ms grid: arange's last 50 ms edge is
    0.22700000000000004, past the run's last time, which once cut past the end (IndexError in
    the cleaning run at 4 N)."""
    t = np.arange(1001) * 1e-3
    tip = np.column_stack([np.zeros_like(t), t * 0.1, np.zeros_like(t)])
    ink = (t >= 0.077 - 1e-9) & (t <= 0.227 + 1e-9)
    segs = ink_segments(
        t, tip, ink, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], offset=0.0, segment_s=0.05, min_step=0.0
    )
    assert segs[-1][0] == pytest.approx(0.227)
    assert np.allclose(segs[-1][1][-1], tip[227])
    assert sum(len(p) - 1 for _, p in segs) == 150  # every step drawn, once
