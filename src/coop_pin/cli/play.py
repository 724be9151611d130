"""``coop-pin play TRAJ.npz --html OUT.html`` or ``--live``: play a saved trajectory back."""

from __future__ import annotations

from pathlib import Path

from coop_pin.dynamics.system import load_scenario
from coop_pin.model.errors import InputError
from coop_pin.sim.trajectory import Trajectory


def register(sub) -> None:
    p = sub.add_parser("play", help="play a saved trajectory: self-contained HTML or a live meshcat viewer")
    p.add_argument("trajectory", help="a trajectory .npz (Trajectory.save, coop-pin demo)")
    out = p.add_mutually_exclusive_group(required=True)
    out.add_argument("--html", metavar="OUT.html", help="write a self-contained HTML animation (opens offline)")
    out.add_argument("--live", action="store_true", help="serve on 127.0.0.1 and play when Enter is pressed")
    p.add_argument("--scenario", help="scenario TOML (default: the trajectory's meta, else robots/<system>.toml)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed factor (default 1 = real time)")
    p.set_defaults(handler=cmd_play)


def scenario_path(traj_path, meta: dict, given: str | None) -> Path:
    """``given``, else ``meta['scenario']``, else ``robots/<meta['system']>.toml`` (cwd-relative).

    Raises
    ------
    InputError
        ``name == "--scenario"`` when none is given, the meta names none and the guess does not exist.
    """
    if given:
        return Path(given)
    if "scenario" in meta:
        return Path(meta["scenario"])
    guess = Path("robots") / f"{meta.get('system', '<system>')}.toml"
    if not guess.is_file():
        raise InputError("--scenario", given, f"the scenario of {traj_path}: its meta has no 'scenario' and "
                         f"{guess} does not exist")
    return guess


def cmd_play(args) -> int:
    from coop_pin.viz import export_html, play_live  # meshcat loads only when needed

    traj = Trajectory.load(args.trajectory)
    system = load_scenario(scenario_path(args.trajectory, traj.meta, args.scenario))
    if args.html:
        result = export_html(system, traj, args.html, speed=args.speed)
        print(f"wrote {result.path}: {result.frames} frames, {result.duration_s:.2f} s playback, "
              f"{result.size_bytes / 1e6:.1f} MB")
        return 0
    try:
        frames = play_live(system, traj, speed=args.speed, on_ready=_ask_to_play)
    except KeyboardInterrupt:
        return 130
    print(f"played {frames} frames; meshcat server stopped")
    return 0


def _ask_to_play(scene) -> bool:
    """Wait for Enter (True: play) or end of input (False: quit)."""
    try:
        input("press Enter to play (Ctrl-D to quit): ")
    except EOFError:
        print()
        return False
    return True
