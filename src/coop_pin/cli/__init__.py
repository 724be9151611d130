"""The ``coop-pin`` command line. Each submodule in :data:`COMMAND_MODULES` registers its
subcommands through ``register(subparsers)``; a subcommand's handler returns an exit code.

One error path: whatever the toolkit refuses (a :class:`~coop_pin.model.errors.CoopPinError`:
bad input, a malformed file, an unreachable task, a diverged run), a file that cannot be read
or written, and a bad option end the command with one line ``coop-pin COMMAND: error: ...``
on stderr and exit status 2. Ctrl-C ends it with one line saying what was saved, status 130.
Warnings (:class:`~coop_pin.model.errors.CoopPinWarning`) are one line
``coop-pin COMMAND: warning: ...``. Anything else is a bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from coop_pin.model.errors import CoopPinError
from coop_pin.model.version import VERSION

COMMAND_MODULES = ("inspect", "check_arm", "simulate", "bounds", "play", "demo", "apparent_impedance",
                   "grasp_estimation", "export_mjcf", "campaign", "optimize")
DESCRIPTION = ("Dynamics, control and analysis of several robot arms rigidly holding one object (thesis: "
               "Cooperative multi-robot manipulation under uncertain kinematic grasp parameters).")
NOTHING_SAVED = "nothing was saved (files are written only when a command completes)"


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are the one line ``PROG: error: ...`` (status 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> Parser:
    parser = Parser(prog="coop-pin", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"coop-pin {_version()}")
    parser.commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(parser.commands)
    return parser


def _version() -> str:
    """The package version (:data:`coop_pin.model.version.VERSION`)."""
    return VERSION


def main(argv=None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:                                  # said by the command's parser: "coop-pin CMD: error: ..."
        parser.commands.choices[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
    prefix = f"coop-pin {args.command}"
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = _one_line_warnings(prefix)
        try:
            return int(args.handler(args) or 0)
        except KeyboardInterrupt:
            saved = getattr(args, "saved", None)
            print(f"{prefix}: interrupted; {saved(args) if saved else NOTHING_SAVED}", file=sys.stderr)
            return 130
        except (CoopPinError, OSError, ValueError, KeyError) as e:
            print(f"{prefix}: error: {one_line(e)}", file=sys.stderr)
            return 2


def _one_line_warnings(prefix: str):
    """A ``warnings.showwarning`` that prints each distinct warning once, as one line."""
    seen = set()

    def show(message, *_, **__):
        text = " ".join(str(message).split())
        if text not in seen:
            seen.add(text)
            print(f"{prefix}: warning: {text}", file=sys.stderr)
    return show


def one_line(e: BaseException) -> str:
    """The message of ``e`` on one line; an ``OSError`` names its file."""
    if isinstance(e, OSError) and e.filename is not None:
        text = f"{e.filename}: {e.strerror or e}"
    else:
        text = str(e)
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
