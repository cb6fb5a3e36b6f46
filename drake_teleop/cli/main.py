"""``drake-teleop`` command line: one subcommand per module in ``drake_teleop.cli``.

Each command module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``; heavy imports stay inside ``run`` so ``--help`` is instant. Bad
input (an :class:`~drake_teleop.common.errors.InputError` from a command, or an option argparse
rejects) is one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from drake_teleop.common.errors import (
    EXIT_USAGE,
    InputError,
)

COMMANDS = {
    "bench": "drake_teleop.cli.bench",
    "toy2d": "drake_teleop.cli.toy2d",
    "bilateral": "drake_teleop.cli.bilateral",
    "valve": "drake_teleop.cli.valve",
    "fake-panda-driver": "drake_teleop.cli.fake_panda_driver",
    "cache": "drake_teleop.cli.cache",
    "interactive": "drake_teleop.cli.interactive",
    "sweep": "drake_teleop.cli.sweep",
    "robots": "drake_teleop.cli.robots",
    "reliability": "drake_teleop.cli.reliability",
}


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line (argparse prints the usage first)."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="drake-teleop", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    modules = {}
    for name, modname in COMMANDS.items():
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as e:
            if e.name != modname:
                raise
            continue
        modules[name] = mod
        mod.add_arguments(
            sub.add_parser(
                name,
                help=mod.HELP,
                description=mod.HELP,
                epilog=getattr(mod, "EPILOG", None),
            )
        )
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help (0) or an option argparse rejected (2, one line printed)
        return int(e.code or 0)
    try:
        return int(modules[args.command].run(args) or 0)
    except InputError as e:
        print(f"drake-teleop {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
