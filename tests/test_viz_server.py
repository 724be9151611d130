"""Meshcat server lifecycle: loopback only, reused when given, never left running.

Every test checks through /proc that no ``coop_pin.viz.server`` child process survives.
Nothing here calls get_image() or wait() (they block forever without a browser).
"""

from __future__ import annotations

import base64
import os
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from coop_pin import load_scenario
from coop_pin.model.errors import ServerStartError
from coop_pin.viz import MeshcatServer, kinematic_trajectory, play_live, visualizer
from coop_pin.viz import server as server_module

pytestmark = pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc to inspect sockets")
ROBOTS = Path(__file__).resolve().parent.parent / "robots"


def server_children() -> list[int]:
    """PIDs of live meshcat server processes started by this test process."""
    pids = []
    for proc in Path("/proc").iterdir():
        try:
            stat = (proc / "stat").read_text()
            cmdline = (proc / "cmdline").read_bytes()
        except (OSError, ValueError):
            continue
        fields = stat.rsplit(")", 1)[1].split()
        state, ppid = fields[0], int(fields[1])
        if ppid == os.getpid() and state != "Z" and b"coop_pin.viz.server" in cmdline:
            pids.append(int(proc.name))
    return pids


def commands(html: str) -> list[dict]:
    """The scene commands inlined in a meshcat static HTML page."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def listening(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp*) with a LISTEN socket on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hexport = local.rsplit(":", 1)
            if int(hexport, 16) == port and state == "0A":
                found.add(address)
    return found


@pytest.fixture(autouse=True)
def no_server_left():
    before = server_children()
    yield
    assert server_children() == before, "a meshcat server process was left running"


@pytest.fixture(scope="module")
def panda():
    return load_scenario(ROBOTS / "dual_panda_beam.toml")


def test_server_listens_on_loopback_only_and_is_gone_after_the_block():
    with MeshcatServer() as server:
        pid = server.proc.pid
        assert server.running and pid in server_children()
        assert server.web_url.startswith("http://127.0.0.1:") and server.zmq_url.startswith("tcp://127.0.0.1:")
        for url in (server.web_url, server.zmq_url):
            port = int(url.split(":")[2].split("/")[0])
            assert listening(port) == {"0100007F"}, f"{url}: listens on {listening(port)}, expected 127.0.0.1 only"
    assert not server.running and pid not in server_children()
    server.close()  # idempotent


def test_server_is_killed_when_the_block_raises():
    with pytest.raises(RuntimeError, match="boom"):
        with MeshcatServer() as server:
            raise RuntimeError("boom")
    assert not server.running


def test_a_given_visualizer_is_reused_and_left_running(panda):
    poses = [panda.object_pose0 * pin.SE3(np.eye(3), np.array([0.0, 0.0, z])) for z in (0.0, 0.01, 0.02)]
    traj = kinematic_trajectory(panda, poses, dt=0.01)
    with MeshcatServer() as server:
        with visualizer(server.vis) as vis:
            assert vis is server.vis
        frames = play_live(panda, traj, vis=server.vis, speed=1.0, rate_hz=100.0)
        assert server.running, "play_live must not stop a server it was given"
        assert frames == 3
        placed = [c["matrix"] for c in commands(server.vis.static_html())
                  if c["type"] == "set_transform" and c["path"] == "/meshcat/coop_pin/object"]
        assert np.allclose(np.reshape(placed[-1], (4, 4)).T, poses[-1].homogeneous, atol=1e-12), \
            "the server's scene must end on the last sample"
    assert not server.running


def test_play_live_without_a_visualizer_starts_and_stops_its_own_server(panda):
    poses = [panda.object_pose0 * pin.SE3(np.eye(3), np.array([0.0, 0.0, z])) for z in np.linspace(0, 0.02, 11)]
    traj = kinematic_trajectory(panda, poses, dt=0.01)
    seen = []

    def play_once(scene) -> bool:
        seen.append(server_children())
        return len(seen) == 1

    frames = play_live(panda, traj, speed=2.0, rate_hz=1000.0, on_ready=play_once)
    assert len(seen) == 2 and len(seen[0]) == 1, "play_live must run exactly one server while playing"
    assert frames == 11


def test_a_server_that_dies_at_start_is_reported_with_its_exit_code(monkeypatch):
    monkeypatch.setattr(server_module.sys, "executable", "/bin/false")
    with pytest.raises(ServerStartError) as err:
        MeshcatServer()
    assert err.value.returncode == 1, "/bin/false exits with 1"


def test_a_silent_server_is_killed_after_the_start_timeout(monkeypatch, tmp_path):
    silent = tmp_path / "silent"
    silent.write_text("#!/bin/sh\nexec sleep 60\n")
    silent.chmod(0o755)
    monkeypatch.setattr(server_module.sys, "executable", str(silent))
    monkeypatch.setattr(server_module, "START_TIMEOUT_S", 0.5)
    with pytest.raises(ServerStartError) as err:
        MeshcatServer()
    assert err.value.returncode is None and err.value.timeout == 0.5, "silent, hence killed"
    sleepers = [p for p in Path("/proc").iterdir() if p.name.isdigit() and _cmdline(p) == b"sleep\x0060\x00"]
    assert not [p for p in sleepers if _parent(p) == os.getpid()], "the silent server was left running"


def _cmdline(proc: Path) -> bytes:
    try:
        return (proc / "cmdline").read_bytes()
    except OSError:
        return b""


def _parent(proc: Path) -> int:
    try:
        return int((proc / "stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError):
        return -1
