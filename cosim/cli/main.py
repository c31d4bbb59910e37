"""The ``quadcosim`` command line (also ``python -m quadcosim``).

Each sub-command is a function ``cmd_NAME(args) -> int`` registered with ``@command``
(:mod:`cosim.cli.registry`) in :mod:`cosim.cli.commands`, :mod:`cosim.cli.fmu_commands` and
:mod:`cosim.cli.system_commands`; ``main`` parses the arguments, runs
the command and turns known errors into one clear line on stderr and a non-zero exit status.
"""

from __future__ import annotations

import argparse
import logging
import sys

# importing them registers the sub-commands, in this order
from quadcosim.cosim.cli import commands, fmu_commands, system_commands  # noqa: F401
from quadcosim.cosim.cli.registry import COMMANDS, UserError


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quadcosim",
        description="FMI 2.0 co-simulation of a trotting quadruped (Exudyn plant, Raibert "
                    "controller, FMPy master).",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output (-v info, -vv debug)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (help_text, setup, fn) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        setup(p)
        p.set_defaults(func=fn)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    level = (logging.WARNING, logging.INFO, logging.DEBUG)[min(args.verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("quadcosim: interrupted", file=sys.stderr)
        return 130
    except (UserError, ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"quadcosim {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
