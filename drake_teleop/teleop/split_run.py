"""The two halves of the bilateral diagram simulated in lockstep, on two cores.

:class:`ParallelSides` builds the local half (:mod:`.split`) in this process
and the remote half in a forked worker process; each has its own ``Simulator``. They
step in parallel from one exchange to the next, ``SAMPLE_LAG / 2`` after each sample time
of the cut signals (every ``reference_period``): each half has captured what it sends at
the sample time, and the other fixes it on its cut inputs before its receivers sample, at
``SAMPLE_LAG``. This is the whole diagram's simulation in the same floats, 1.5-2.2x
faster on two free cores (BENCHMARKS.md, "Trial real-time factors").
"""

from __future__ import annotations

import multiprocessing
import select
import signal
import time

from pydrake.systems.analysis import Simulator

from drake_teleop.common import interrupt
from drake_teleop.teleop.handles import logs_to_dict
from drake_teleop.teleop.split import (
    cut_values,
    fix_cut_inputs,
    next_exchange_time,
)

__all__ = ["ParallelSides", "RemoteSideError"]


class RemoteSideError(RuntimeError):
    """The remote half's worker failed (its message is the worker's one-line error)."""


def _report(handles, ctx, waited_s: float) -> dict:
    """What the whole diagram's caller reads from the remote half at the end."""
    mapping = handles.backward_mapping
    return {
        "logs": logs_to_dict(handles, ctx),
        "link": handles.link.stats(ctx) if handles.link.channels else {},
        "mapping_eval": mapping.eval_stats(mapping.GetMyContextFromRoot(ctx)),
        "torque_limits": {s: c.torque_limits for s, c in handles.controllers.items()},
        "wait_s": waited_s,
    }


def _poller(conn):
    """A ``select.poll`` on ``conn``: polled in a loop it costs a tenth of
    ``conn.poll(0)``, which builds a selector at every call."""
    poller = select.poll()
    poller.register(conn.fileno(), select.POLLIN)
    return poller


def _wait(poller, spin_s: float = 0.05) -> float:
    """Waits for a message, polling for ``spin_s`` before it sleeps: on a virtual machine
    a sleeping process wakes milliseconds late, which at 100 exchanges per simulated
    second costs more than the two cores gain (BENCHMARKS.md). A longer wait (the other
    half building, the caller between calls) sleeps. Returns the time waited (s)."""
    t0 = time.perf_counter()
    t_end = t0 + spin_s
    while not poller.poll(0):  # (a closed pipe reports too: recv then raises)
        if time.perf_counter() > t_end:
            poller.poll()
            break
    return time.perf_counter() - t0


def _worker(build, conn) -> None:
    """The remote half: answers the local half's commands until told to close."""
    # Ctrl-C reaches the whole process group: the local half decides when to stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        handles = build("remote")
        diagram, cuts = handles.diagram, handles.cuts
        sim = Simulator(diagram)
        ctx = sim.get_mutable_context()
        conn.send(("ok", cut_values(diagram, cuts, ctx, initial=True)))
        waited = 0.0  # for the local half's commands while advancing
        poller = _poller(conn)
        while True:
            w = _wait(poller)
            cmd, *args = conn.recv()
            if cmd == "advance":
                waited += w
            if cmd == "init":
                fix_cut_inputs(diagram, cuts, ctx, args[0])
                handles.initialize_holds(ctx)
                sim.Initialize()
                conn.send(("ok", None))
            elif cmd == "advance":
                t, values = args
                if values is not None:
                    fix_cut_inputs(diagram, cuts, ctx, values)
                sim.AdvanceTo(t)
                faults = handles.link.longest_faults(ctx)
                conn.send(("ok", (cut_values(diagram, cuts, ctx), faults)))
            elif cmd == "report":
                conn.send(("ok", _report(handles, ctx, waited)))
            else:  # "close"
                break
    except BaseException as e:  # the message crosses the pipe; the parent raises it
        text = " ".join(str(e).split()) or type(e).__name__
        try:
            conn.send(("error", f"{type(e).__name__}: {text}"))
        except (BrokenPipeError, OSError):
            pass
    finally:
        conn.close()


class ParallelSides:
    """The bilateral diagram's two halves in lockstep: local here, remote in a worker.

    Args:
        build: ``build(half)`` returns a half's
            :class:`~drake_teleop.teleop.handles.BilateralTeleopDiagram`
            (``MakeBilateralTeleopDiagram(..., half=half)``). It runs here for
            ``"local"`` and in the forked worker for ``"remote"`` (a fork: ``build`` and
            what it holds need not be picklable).

    Attributes:
        handles: the local half's handles (its operator, loggers, controller, ...).
        simulator: the local half's initialized ``Simulator``.
        remote_guard_faults: the remote half's mapping guards' longest fault (s) by the
            side they feed, as of the last exchange.
        wait_s: how long this process has waited for the remote half while advancing
            (s); the remote half's own waits are in :meth:`remote_report`.

    Use as a context manager, or call :meth:`close`: the worker ends with it.
    """

    def __init__(self, build):
        if multiprocessing.current_process().daemon:
            raise ValueError(
                "parallel sides start a worker process, which a daemonic process (e.g. a "
                "Dask worker) may not"
            )
        mp = multiprocessing.get_context("fork")
        self._conn, child = mp.Pipe()
        self._poller = _poller(self._conn)
        self._proc = mp.Process(target=_worker, args=(build, child), name="remote_side")
        self._proc.daemon = True
        self._proc.start()
        child.close()
        try:
            self.handles = h = build("local")  # while the worker builds its half
            if not h.cuts.period > 0:  # the halves would never exchange
                raise ValueError("no sampled signal passes between the two sides")
            self._period = h.cuts.period
            self.simulator = sim = Simulator(h.diagram)
            ctx = sim.get_mutable_context()
            # The initialization events read the other side's initial values.
            remote = self._recv()
            self._send("init", cut_values(h.diagram, h.cuts, ctx, initial=True))
            fix_cut_inputs(h.diagram, h.cuts, ctx, remote)
            h.initialize_holds(ctx)
            sim.Initialize()
            self._recv()
            self._out = None  # nothing captured yet: the first exchange is at t = 0+
        except BaseException:
            self.close()
            raise
        self.remote_guard_faults: dict = {}
        self.wait_s = 0.0

    def _send(self, *msg) -> None:
        try:
            self._conn.send(msg)
        except (BrokenPipeError, OSError):
            self._recv()  # the worker's own error, if it sent one
            raise RemoteSideError("the remote side's worker stopped") from None

    def _recv(self, waits: bool = False):
        try:
            w = _wait(self._poller)
            if waits:
                self.wait_s += w
            status, value = self._conn.recv()
        except (EOFError, OSError):
            code = self._proc.exitcode
            raise RemoteSideError(f"the remote side's worker stopped (exit code {code})") from None
        if status == "error":
            raise RemoteSideError(f"remote side: {value}")
        return value

    def advance_to(self, t: float) -> None:
        """Advances both halves to ``t`` (a stop request ends it at the next sample)."""
        h, ctx = self.handles, self.simulator.get_mutable_context()
        while ctx.get_time() < t:
            t_exchange = next_exchange_time(ctx.get_time(), self._period)
            t_next = min(t_exchange, t)
            self._send("advance", t_next, self._out)
            self._out = None
            self.simulator.AdvanceTo(t_next)
            remote, self.remote_guard_faults = self._recv(waits=True)
            if t_next == t_exchange:
                # Each side's value captured at the sample time, for the other's
                # receivers, which sample just after it.
                self._out = cut_values(h.diagram, h.cuts, ctx)
                fix_cut_inputs(h.diagram, h.cuts, ctx, remote)
            if interrupt.requested():
                return

    def remote_report(self) -> dict:
        """The remote half's logs (``logs_to_dict``), link stats, backward mapping's
        evaluation stats, torque limits and ``wait_s`` (how long it waited for this
        half while advancing)."""
        self._send("report")
        return self._recv()

    def close(self) -> None:
        """Ends the worker (it has two seconds to leave, then it is terminated)."""
        if self._proc is None:
            return
        try:
            self._conn.send(("close",))
        except (BrokenPipeError, OSError):
            pass
        self._proc.join(2.0)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(2.0)
        self._conn.close()
        self._proc = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
