"""Clean stops on Ctrl-C (SIGINT) and SIGTERM.

Inside :func:`graceful_signals` the first signal only sets a flag: simulations read it
between steps through :func:`simulator_monitor` (Drake's ``Simulator.set_monitor``) and
stop at once, NN training reads it through :func:`raise_if_requested` (its callback) and
returns the best mapping so far, and the commands then save what exists and exit with
status 130. A second signal exits at once (``os._exit(130)``), saving nothing more.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

from drake_teleop.common.errors import EXIT_INTERRUPTED

__all__ = [
    "Interrupted",
    "graceful_signals",
    "immediate_reason",
    "immediate_signals",
    "raise_if_requested",
    "requested",
    "reset",
    "simulator_monitor",
]

_state = {"signal": None, "immediate": None}


def requested() -> bool:
    """Whether a stop was requested (a signal arrived inside :func:`graceful_signals`)."""
    return _state["signal"] is not None


def reason() -> str | None:
    """The name of the signal that requested the stop (``"SIGINT"``), or ``None``."""
    return _state["signal"]


def reset() -> None:
    """Forget a requested stop (the next command starts afresh)."""
    _state["signal"] = None


def raise_if_requested(*_args) -> None:
    """Raise ``KeyboardInterrupt`` if a stop was requested (a training callback)."""
    if requested():
        raise KeyboardInterrupt(reason())


@contextlib.contextmanager
def graceful_signals(command: str) -> Iterator[None]:
    """Turn SIGINT/SIGTERM into a stop request for the duration of the block.

    Outside the main thread (where Python cannot install handlers) this does nothing and
    signals keep their default behaviour.

    Args:
        command: the command's name, for the one line printed when the signal arrives.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        name = signal.Signals(signum).name
        if requested():
            print(f"\ndrake-teleop {command}: second {name}: exiting now", file=sys.stderr)
            sys.stderr.flush()
            os._exit(EXIT_INTERRUPTED)
        _state["signal"] = name
        print(
            f"\ndrake-teleop {command}: {name}: stopping, saving what exists "
            "(send it again to exit at once)",
            file=sys.stderr,
            flush=True,
        )

    reset()
    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


class Interrupted(KeyboardInterrupt):
    """SIGTERM (or SIGINT) outside :func:`graceful_signals`: the command stops where it is."""


@contextlib.contextmanager
def immediate_signals() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` (naming the signal) for the block.

    What every command runs under (:func:`drake_teleop.cli.main.main` turns it into one
    line and exit status 130): a command with nothing to save stops at once, where Python's
    default would be a ``KeyboardInterrupt`` traceback (SIGINT) or a silent kill (SIGTERM).
    A :func:`graceful_signals` block inside takes the signals over while it runs.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        name = signal.Signals(signum).name
        # Noted first: raised inside compiled code (numba, a C callback), the exception
        # can reach the caller as another one (SystemError) with this one as its cause.
        _state["immediate"] = name
        raise Interrupted(name)

    def later(signum, frame):
        raise Interrupted(_state["immediate"])

    def unraisable(info):
        # Raised where Python cannot pass it on (a __del__, a weakref callback: numba's
        # ObjectRef.__del__ runs often), the interrupt would be printed as "Exception
        # ignored" and lost: it is raised again 10 ms later (SIGALRM) until it lands.
        if isinstance(info.exc_value, Interrupted):
            signal.setitimer(signal.ITIMER_REAL, 0.01)
        else:
            old_hook(info)

    _state["immediate"] = None
    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    old[signal.SIGALRM] = signal.signal(signal.SIGALRM, later)
    old_hook = sys.unraisablehook
    sys.unraisablehook = unraisable
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        sys.unraisablehook = old_hook
        for s, h in old.items():
            signal.signal(s, h)


def immediate_reason() -> str | None:
    """The signal that stopped the last :func:`immediate_signals` block, or ``None``."""
    return _state["immediate"]


def simulator_monitor(system):
    """A ``Simulator.set_monitor`` callback that ends ``AdvanceTo`` once a stop is requested.

    Args:
        system: the simulated (root) system, named in the termination event.
    """
    from pydrake.systems.framework import EventStatus

    ok = EventStatus.Succeeded()  # made once: the monitor runs at every step

    def monitor(context):
        if _state["signal"] is not None:
            return EventStatus.ReachedTermination(system, f"stop requested ({reason()})")
        return ok

    return monitor
