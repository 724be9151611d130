"""``coop-pin export-mjcf SCENARIO OUT.xml``: the scenario as a checked MuJoCo model."""

from __future__ import annotations

import sys

from coop_pin.cli.common import finite, output_file
from coop_pin.cli.inspect import SCENARIO_HELP
from coop_pin.dynamics.system import load_scenario


def register(sub) -> None:
    p = sub.add_parser("export-mjcf", help="export a scenario to a MuJoCo MJCF file (needs the [mujoco] extra)")
    p.add_argument("scenario", help=SCENARIO_HELP)
    p.add_argument("out", help="MJCF file to write (its folder must exist)")
    p.add_argument("--solref", type=finite, nargs=2, metavar=("TIMECONST", "DAMPRATIO"),
                   help="weld solref (default MuJoCo's 0.02 1)")
    p.add_argument("--solimp", type=finite, nargs=5, metavar=("DMIN", "DMAX", "WIDTH", "MID", "POWER"),
                   help="weld solimp (default MuJoCo's 0.9 0.95 0.001 0.5 2)")
    p.add_argument("--timestep", type=finite, default=1e-3, help="option/timestep, s (default 0.001)")
    p.add_argument("--integrator", choices=("euler", "rk4"), default="euler",
                   help="MuJoCo's option/integrator (default euler)")
    p.add_argument("--exact-diagonal", action="store_true", help="enable MuJoCo's diagexact flag")
    p.add_argument("--no-visuals", action="store_true", help="leave out the visual meshes (smaller, faster)")
    p.set_defaults(handler=cmd_export_mjcf)


def cmd_export_mjcf(args) -> int:
    try:
        from coop_pin.interop.mujoco import PRESETS, write_mjcf
    except ImportError as e:
        print(f"coop-pin export-mjcf: error: {e}", file=sys.stderr)
        return 2
    out = output_file("out", args.out)
    base = PRESETS["default"]
    settings = type(base)(timestep=args.timestep, integrator=args.integrator,
                          solref=tuple(args.solref or base.solref), solimp=tuple(args.solimp or base.solimp),
                          exact_diagonal=args.exact_diagonal)
    system = load_scenario(args.scenario)
    export = write_mjcf(system, out, settings, visuals=not args.no_visuals)
    m = export.model
    print(f"wrote {out}: {system.N} arms, nq {m.nq}, nv {m.nv}, {m.neq} welds, {m.ngeom} geoms; "
          "M(q), bias forces and EE poses match Pinocchio to <= 1e-10")
    return 0
