"""``drake-teleop`` command line: one subcommand per module in ``drake_teleop.cli``.

:data:`COMMANDS` names each command's module and its one-line help, so ``drake-teleop --help``
lists them all without importing any; only the chosen command's module is imported. That
module defines ``add_arguments(parser)``, ``run(args) -> int`` and optionally ``EPILOG``.
Bad input (an :class:`~drake_teleop.common.errors.InputError` from a command, or an option
argparse rejects) is one line on stderr and exit status 2, never a traceback. SIGINT or
SIGTERM stops any command with exit status 130 and a line naming the signal: the commands
that have work to save take the signals over while they run
(:func:`~drake_teleop.common.interrupt.graceful_signals`), the others stop where they are.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import NamedTuple

from drake_teleop.common import interrupt
from drake_teleop.common.errors import (
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    InputError,
)


class Command(NamedTuple):
    """A subcommand: the module that implements it and its one-line help."""

    module: str
    help: str


COMMANDS = {
    "bench": Command(
        "drake_teleop.cli.bench",
        "time the iterative mapping on the 2D toy scene against the paper's Table I",
    ),
    "toy2d": Command(
        "drake_teleop.cli.toy2d",
        "2D toy scene: fit iterative and NN mappings, Table I timings and Fig. 4 figures",
    ),
    "bilateral": Command(
        "drake_teleop.cli.bilateral",
        "simulate the bilateral teleoperation loop (two robots, scripted operator) and time it",
    ),
    "valve": Command(
        "drake_teleop.cli.valve",
        "valve-turning experiment: iterative vs NN vs direct mapping (paper Table II, Fig. 6)",
    ),
    "run": Command(
        "drake_teleop.cli.run",
        "run a task (valve, pick_place, peg_in_hole or a task file) with each mapping method",
    ),
    "fake-panda-driver": Command(
        "drake_teleop.cli.fake_panda_driver",
        "simulate a Panda (with hand, on its table) behind Drake's Franka driver LCM messages",
    ),
    "cache": Command(
        "drake_teleop.cli.cache",
        "list or clear the cache of trained NN mappings (valve scenes)",
    ),
    "interactive": Command(
        "drake_teleop.cli.interactive",
        "drive the local robot from the browser (Meshcat sliders, keys, gamepad) in the valve "
        "scene",
    ),
    "sweep": Command(
        "drake_teleop.cli.sweep",
        "run a study (scenes x methods x grid x trials) of valve trials on a Dask cluster",
    ),
    "robots": Command(
        "drake_teleop.cli.robots",
        "list the shipped robots: name, joint count, reach, gripper",
    ),
    "dataset": Command(
        "drake_teleop.cli.dataset",
        "a recorded LeRobot dataset (valve --record): episodes, lengths, success, features",
    ),
    "replay": Command(
        "drake_teleop.cli.replay",
        "re-simulate a recorded episode from its actions and compare it with the recording",
    ),
    "transport": Command(
        "drake_teleop.cli.transport",
        "move a recorded valve episode to new layouts (a fitted mapping or rigid segments) "
        "and verify each in physics",
    ),
    "reliability": Command(
        "drake_teleop.cli.reliability",
        "the loop under delay, loss and outages, and start-up far from the reference",
    ),
}


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line (argparse prints the usage first)."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    chosen = next((a for a in argv if not a.startswith("-")), None)
    try:
        # From the first import on: a signal while the command's module loads stops too.
        with interrupt.immediate_signals():
            return _main(argv, chosen)
    except BaseException as e:
        # A signal outside a command's graceful block: KeyboardInterrupt, or whatever
        # compiled code it interrupted turned it into.
        if not (isinstance(e, KeyboardInterrupt) or interrupt.immediate_reason()):
            raise
        name = interrupt.immediate_reason() or str(e) or "SIGINT"
        prog = f"drake-teleop {chosen}" if chosen else "drake-teleop"
        print(f"\n{prog}: {name}: stopped", file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv: list[str], chosen: str | None) -> int:
    parser = _Parser(prog="drake-teleop", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    # The top-level parser has no options but --help: the first other word is the command.
    module = None
    for name, command in COMMANDS.items():
        command_parser = sub.add_parser(name, help=command.help, description=command.help)
        if name == chosen:
            module = importlib.import_module(command.module)
            command_parser.epilog = getattr(module, "EPILOG", None)
            module.add_arguments(command_parser)
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help (0) or an option argparse rejected (2, one line printed)
        return int(e.code or 0)
    try:
        return int(module.run(args) or 0)
    except InputError as e:
        print(f"drake-teleop {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
