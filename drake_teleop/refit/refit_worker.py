"""Where the :class:`~drake_teleop.refit.mapping_updater.MappingUpdater`'s fits run.

Two kinds of worker, chosen by ``MappingUpdaterConfig.worker``:

- ``"thread"``: a thread of the simulating process. No start-up cost and no copying, but
  it shares the GIL with the 1 kHz simulation: a fit that is mostly Python (the NN's
  training loop) runs at a fraction of its speed (an NN fine-tune that takes 1-2 s alone
  took 1.4-4.6 s in the loop; BENCHMARKS.md). Right for the iterative fit (milliseconds).
- ``"process"``: one worker process per updater (:class:`RefitProcessPool`: a fresh
  Python, so nothing of the simulator's threads or Drake's state is forked), which runs
  on another core without the GIL. Each request pickles the data and the previous
  mapping there and the new mapping back (~1 ms); the process starts (Python, torch, a
  warm-up fit: a few seconds) when the simulation initialises, long before any object
  moves in the shipped scenes.

A request can be cancelled (:meth:`RefitJob.cancel`) when newer estimates supersede its
data: a fit that accepts a ``should_stop`` keyword gets a callable that turns true then
(the NN fit checks it at every training step and raises :class:`RefitCancelled`), so the
worker is free for the newest data at once; other fits run to the end and their result is
dropped.
"""

from __future__ import annotations

import concurrent.futures
import inspect
import itertools
import os
import pickle
import subprocess
import sys
import threading
import time


class RefitCancelled(Exception):
    """Raised inside a fit whose data newer estimates superseded (or whose worker ended)."""


def takes_should_stop(fit) -> bool:
    """Whether ``fit`` accepts a ``should_stop`` keyword (or any keyword)."""
    try:
        params = inspect.signature(fit).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(p.name == "should_stop" or p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


def run_fit(fit, local, remote, previous, should_stop, pass_stop):
    """``(mapping, fit wall time s)``; raises :class:`RefitCancelled` if stopped first."""
    if should_stop():
        raise RefitCancelled("superseded before it started")
    t0 = time.perf_counter()
    result = fit(local, remote, previous, **({"should_stop": should_stop} if pass_stop else {}))
    return result, time.perf_counter() - t0


def send_message(stream, message) -> None:
    """One length-prefixed pickle to ``stream`` (the worker protocol)."""
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(len(data).to_bytes(8, "little") + data)
    stream.flush()


def read_message(stream):
    """One length-prefixed pickle from ``stream``; ``EOFError`` at its end."""
    head = stream.read(8)
    if len(head) < 8:
        raise EOFError
    n = int.from_bytes(head, "little")
    data = stream.read(n)
    if len(data) < n:
        raise EOFError
    return pickle.loads(data)


class RefitProcessPool:
    """One worker process for the fits of one updater, started on demand.

    The worker is ``python -m drake_teleop.refit._refit_server`` in a session of its own,
    so a Ctrl-C at the terminal reaches only this process, which decides
    (:mod:`drake_teleop.common.interrupt`); requests (the pickled fit function, data and previous
    mapping) go to its standard input, results come back on its standard output, and it
    ends when its input closes (:meth:`shutdown`, or this process dying). Unlike
    ``multiprocessing``'s spawn and forkserver methods it never re-runs the parent's
    ``__main__`` script, so a user's script needs no ``if __name__ == "__main__"`` guard.

    It holds no simulation's data: requests and their results live in the futures that
    :meth:`submit` returns (kept in a context's state by the updater); the pool only owns
    the process and the table routing results to futures. Two contexts of the same
    updater can share it safely: their requests are independent and merely queue behind
    each other on the one worker.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._proc: subprocess.Popen | None = None
        self._futures: dict[int, concurrent.futures.Future] = {}
        self._ids = itertools.count()
        self._reader: threading.Thread | None = None

    @property
    def running(self) -> bool:
        return self._proc is not None

    @property
    def pid(self) -> int | None:
        """The worker process's id while it runs."""
        return None if self._proc is None else self._proc.pid

    def start(self, warm_up=None) -> None:
        """Start the worker (no-op if running); ``warm_up = (fit, local, remote, previous)``
        is fitted once and dropped, so imports and compiled kernels are loaded before the
        first real request."""
        with self._lock:
            if self._proc is not None:
                return
            env = dict(os.environ)
            # The worker imports what this process can (tests, editable installs).
            env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "drake_teleop.refit._refit_server"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                env=env,
                start_new_session=True,
            )
            self._reader = threading.Thread(
                target=self._read, args=(self._proc,), name="refit-results", daemon=True
            )
            self._reader.start()
        if warm_up is not None:
            fit, local, remote, previous = warm_up
            self.submit(fit, local, remote, previous, takes_should_stop(fit))

    def _read(self, proc) -> None:
        """Resolve the futures as results arrive; fail the rest when the worker ends."""
        while True:
            try:
                job_id, ok, value = read_message(proc.stdout)
            except (EOFError, OSError, pickle.UnpicklingError):
                break
            with self._lock:
                future = self._futures.pop(job_id, None)
            if future is not None and future.set_running_or_notify_cancel():
                if ok:
                    future.set_result(value)
                else:
                    future.set_exception(value)
        with self._lock:
            rest = [f for f in self._futures.values()]
            self._futures.clear()
        for future in rest:
            if future.set_running_or_notify_cancel():
                future.set_exception(RefitCancelled("the refit worker process ended"))

    def submit(self, fit, local, remote, previous, pass_stop: bool):
        """``(future, id)``; the future's result is ``(mapping, fit wall time s)``."""
        self.start()
        future = concurrent.futures.Future()
        with self._lock:
            job_id = next(self._ids)
            self._futures[job_id] = future
            try:
                send_message(
                    self._proc.stdin, ("fit", job_id, (fit, local, remote, previous, pass_stop))
                )
            except (OSError, ValueError, AttributeError) as e:  # the worker is gone
                self._futures.pop(job_id)
                future.set_running_or_notify_cancel()
                future.set_exception(RefitCancelled(f"the refit worker process ended: {e}"))
        return future, job_id

    def cancel(self, job_id: int) -> None:
        """Ask request ``job_id`` to stop (its fit raises RefitCancelled at its next
        check; one not started yet is skipped)."""
        with self._lock:
            if self._proc is None or job_id not in self._futures:
                return
            try:
                send_message(self._proc.stdin, ("cancel", job_id, None))
            except (OSError, ValueError):
                pass

    def shutdown(self, timeout_s: float = 10.0) -> None:
        """End the worker process: what runs is cancelled (a fit that takes
        ``should_stop`` stops at its next step) and the worker exits once its input
        closes; it is killed if not gone after ``timeout_s``. Idempotent."""
        with self._lock:
            proc, self._proc = self._proc, None
            if proc is None:
                return
            try:
                for job_id in self._futures:
                    send_message(proc.stdin, ("cancel", job_id, None))
                proc.stdin.close()
            except (OSError, ValueError):
                pass
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        self._reader.join()
        proc.stdout.close()


class RefitJob:
    """One re-fit request: the data, where it runs, and (once done) its result.

    Attributes:
        local, remote: the data (estimates plus fixed points) it fits.
        local_estimates, remote_estimates: the estimates alone (what supersession compares).
        t_request: simulated time of the request (s).
        worker: ``"thread"`` or ``"process"``.
        result, error: the new mapping, or what the fit raised (``None`` until done).
        fit_wall_s: the fit's own wall-clock time (in its worker).
        wait_wall_s: wall-clock time from the request to the result being back in this
            process (the fit plus, in a process, the transfers; what the measured-latency
            rule uses).
    """

    def __init__(
        self, fit, local, remote, previous, t_request, *, estimates, pool=None, pass_stop=False
    ):
        self.local, self.remote, self.t_request = local, remote, t_request
        self.local_estimates, self.remote_estimates = estimates
        self.result = self.error = None
        self.fit_wall_s = self.wait_wall_s = float("nan")
        self.cancelled = False
        self._pool = pool
        self._done = threading.Event()
        self._t0 = time.perf_counter()
        if pool is None:
            self.worker = "thread"
            self._stop = threading.Event()
            self._future = concurrent.futures.Future()
            self._future.add_done_callback(self._finished)
            thread = threading.Thread(
                target=self._run_thread,
                args=(fit, previous, pass_stop),
                name="mapping-refit",
                daemon=True,
            )
            thread.start()
        else:
            self.worker = "process"
            self._future, self._job_id = pool.submit(fit, local, remote, previous, pass_stop)
            self._future.add_done_callback(self._finished)

    def _run_thread(self, fit, previous, pass_stop) -> None:
        try:
            out = run_fit(fit, self.local, self.remote, previous, self._stop.is_set, pass_stop)
        except BaseException as e:  # reported in the refit log; the old mapping stays
            self._future.set_exception(e)
        else:
            self._future.set_result(out)

    def _finished(self, future) -> None:
        # Runs where the result arrives (the fitting thread, or the pool's thread that
        # receives it from the process): the wait ends here.
        self.wait_wall_s = time.perf_counter() - self._t0
        if future.cancelled():
            self.error = RefitCancelled("cancelled before it started")
        elif future.exception() is not None:
            self.error = future.exception()
        else:
            self.result, self.fit_wall_s = future.result()
        self._done.set()

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def wait(self) -> None:
        """Block until the fit has finished (the deterministic-latency mode)."""
        self._done.wait()

    def cancel(self) -> None:
        """Stop the fit if it can stop (see the module docstring); its result is dropped."""
        self.cancelled = True
        if self._pool is None:
            self._stop.set()
        else:
            # The worker answers with RefitCancelled, before or inside the fit.
            self._pool.cancel(self._job_id)

    def __deepcopy__(self, memo):
        # A cloned context shares the request: a thread or process cannot be copied, and
        # the result, once there, is immutable data.
        return self
