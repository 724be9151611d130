"""The ``coop-pin`` command line. Each submodule in :data:`COMMAND_MODULES` registers its
subcommands through ``register(subparsers)``; a subcommand's handler returns an exit code.

Whatever the toolkit refuses (a :class:`~coop_pin.model.errors.CoopPinError`: bad input, a
malformed file, an unreachable task...) and a missing file end the command with one line
``coop-pin COMMAND: error: ...`` on stderr and exit code 2; anything else is a bug and shows
its traceback."""

from __future__ import annotations

import argparse
import importlib
import sys

from coop_pin.model.errors import CoopPinError

COMMAND_MODULES = ("inspect", "simulate", "bounds", "play", "demo", "impedance", "grasp_estimation", "export_mjcf")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="coop-pin", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except (CoopPinError, FileNotFoundError, ValueError, KeyError) as e:
        print(f"coop-pin {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
