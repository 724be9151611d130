"""``coop-pin play TRAJ.npz --html OUT.html`` or ``--live``: play a saved trajectory back.

The scenario comes from ``--scenario`` (a shipped name or a path), else from the trajectory
file itself, which embeds its scenario's text (:func:`coop_pin.sim.trajectory.scenario_meta`),
so a file plays back from any folder. A scenario whose arms are not the recorded ones is refused.
An arm from a URDF file is found again beside the recorded scenario, beside the trajectory or in a
``--package-dir`` (which also holds its ``package://`` meshes); a URDF whose SHA-256 is not the
recorded one is refused.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from coop_pin.cli.common import finite, output_file
from coop_pin.cli.inspect import SCENARIO_HELP
from coop_pin.dynamics.system import load_scenario, scenario_from_text
from coop_pin.model.errors import FileFormatError, InputError
from coop_pin.sim.trajectory import Trajectory


def register(sub) -> None:
    p = sub.add_parser("play", help="play a saved trajectory: self-contained HTML or a live meshcat viewer")
    p.add_argument("trajectory", help="a trajectory .npz (Trajectory.save, coop-pin demo, coop-pin simulate --out) "
                                      "or a plan .npz (coop-pin optimize --out)")
    out = p.add_mutually_exclusive_group(required=True)
    out.add_argument("--html", metavar="OUT.html",
                     help="write a self-contained HTML animation (opens offline) to this file, in an existing folder")
    out.add_argument("--live", action="store_true", help="serve on 127.0.0.1 and play when Enter is pressed")
    p.add_argument("--scenario", help=f"{SCENARIO_HELP} (default: the one the trajectory file embeds)")
    p.add_argument("--speed", type=finite, default=1.0, help="playback speed factor (default 1 = real time)")
    p.add_argument("--package-dir", action="append", default=[], metavar="DIR",
                   help="a folder holding the scenario's URDF files or their package:// meshes (repeatable; "
                        "default: none, the files are looked for beside the scenario and the trajectory)")
    p.set_defaults(handler=cmd_play)


def trajectory_system(path, traj: Trajectory, given: str | None, package_dirs=()):
    """The system to play ``traj`` (read from ``path``) on: ``given`` (a name or path), else the
    scenario text the file embeds, else (older files) the scenario its meta names.

    URDF arms are looked for beside the scenario, then beside ``path`` and in ``package_dirs``;
    the embedded scenario's are checked against the recorded SHA-256 before they are loaded.

    Raises
    ------
    InputError
        ``name == "--scenario"`` when none is given and the file embeds none; ``name`` = the
        scenario when its arms are not the recorded ones (:meth:`Trajectory.check_system`).
    ScenarioError
        ``key = "arms[i].urdf"`` for a URDF not found or changed since the recording;
        ``key = "object.mesh"`` for a part's mesh not found or changed.
    """
    system, source = embedded_system(path, traj.meta, given, package_dirs)
    traj.check_system(system, source)
    return system


def embedded_system(path, meta: dict, given: str | None, package_dirs=()):
    """``(system, source)``: ``given`` (a name or path), else the scenario text ``meta`` embeds
    (:func:`coop_pin.sim.trajectory.scenario_meta`), else the scenario it names; URDF arms and meshes
    found and checked as :func:`trajectory_system` says, which also lists the errors."""
    dirs = [*package_dirs, Path(path).parent]
    if given:
        system, source = load_scenario(given, urdf_dirs=dirs), given
    elif "scenario_text" in meta:
        source = f"{meta.get('scenario', 'the scenario')} (embedded in {path})"
        recorded = [u and u["sha256"] for u in meta["urdfs"]] if "urdfs" in meta else None
        beside = [Path(meta["scenario"]).parent] if "scenario" in meta else []
        folder = meta.get("scenario_folder", Path(meta.get("scenario", ".")).parent)   # older files: no folder
        system = scenario_from_text(meta["scenario_text"], source, folder, urdf_dirs=beside + dirs,
                                    urdf_sha256=recorded, mesh_sha256=meta.get("object_mesh_sha256"))
    elif "scenario" in meta:
        system, source = load_scenario(meta["scenario"], urdf_dirs=dirs), meta["scenario"]
    else:
        raise InputError("--scenario", given, f"a scenario name or path: {path} embeds no scenario")
    return system, source


def cmd_play(args) -> int:
    from coop_pin.viz import export_html, play_live  # meshcat loads only when needed

    html = output_file("--html", args.html)
    traj = _load(args.trajectory, args.scenario, args.package_dir)
    system = trajectory_system(args.trajectory, traj, args.scenario, args.package_dir)
    if html is not None:
        result = export_html(system, traj, html, speed=args.speed)
        print(f"wrote {result.path}: {result.frames} frames, {result.duration_s:.2f} s playback, "
              f"{result.size_bytes / 1e6:.1f} MB")
        return 0
    frames = play_live(system, traj, speed=args.speed, on_ready=_ask_to_play)
    print(f"played {frames} frames; meshcat server stopped")
    return 0


def _load(path, given: str | None, package_dirs=()) -> Trajectory:
    """A trajectory file, or a plan file (:mod:`coop_pin.optimal.plan_file`, recognized by its
    ``tau``) as the trajectory of its knots (:func:`~coop_pin.optimal.plan_file.plan_trajectory`)
    on its embedded scenario or ``given``."""
    try:
        return Trajectory.load(path)
    except FileFormatError:
        if not zipfile.is_zipfile(path):
            raise
        with np.load(path, allow_pickle=False) as z:
            if "tau" not in z.files:
                raise
    from coop_pin.optimal.plan_file import load_plan, plan_trajectory  # crocoddyl loads only for a plan

    plan = load_plan(path)
    system, source = embedded_system(path, plan.meta, given, package_dirs)
    return plan_trajectory(system, plan, source)


def _ask_to_play(scene) -> bool:
    """Wait for Enter (True: play) or end of input (False: quit)."""
    try:
        input("press Enter to play (Ctrl-D to quit): ")
    except EOFError:
        print()
        return False
    return True
