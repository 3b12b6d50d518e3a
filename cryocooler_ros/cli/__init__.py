"""The ``cryocooler`` umbrella command-line tool.

Each subcommand is a module in this package exposing ``NAME``, ``HELP``, ``configure(parser)`` and
``run(args) -> int``; :data:`SUBCOMMANDS` lists the modules in the order ``--help`` shows them. A module whose
import fails is not listed (so a half-built checkout still gives a useful ``--help``), and the failure is shown by
``cryocooler --debug``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ..errors import CryocoolerError

SUBCOMMANDS: tuple[str, ...] = (
    "run",
    "scenario",
    "tc",
    "tm",
    "validate",
    "steady_state",
    "bench",
)


def build_parser(debug: bool = False) -> argparse.ArgumentParser:
    """The argument parser with one sub-parser per available subcommand."""
    parser = argparse.ArgumentParser(
        prog="cryocooler",
        description="Stirling cryocooler control-electronics emulator (ROS 2): run the graph, send telecommands, "
        "read telemetry, validate the model against the paper.",
    )
    parser.add_argument("--debug", action="store_true", help="show import errors of unavailable subcommands")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for modname in SUBCOMMANDS:
        try:
            mod = importlib.import_module(f"{__name__}.{modname}")
        except ImportError as exc:
            if debug:
                print(f"cryocooler: subcommand {modname!r} unavailable: {exc}", file=sys.stderr)
            continue
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.configure(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cryocooler`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(debug="--debug" in argv)
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 0 if not argv or argv == ["--debug"] else 2
    try:
        return int(args._run(args) or 0)
    except CryocoolerError as exc:
        print(f"cryocooler {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
