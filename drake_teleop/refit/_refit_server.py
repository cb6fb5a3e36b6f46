"""The refit worker process of :class:`~drake_teleop.refit.refit_worker.RefitProcessPool`.

Reads length-prefixed pickles from standard input: ``("fit", id, (fit, local, remote,
previous, pass_stop))`` queues a fit, ``("cancel", id, None)`` stops it (or skips it if it
has not started). Writes ``(id, ok, (mapping, fit wall time s) or the exception)`` per fit
to standard output. Exits when its input closes (the parent shut the pool down or died).
Fits run one at a time in the main thread; a reader thread takes the messages meanwhile,
so a cancel reaches a running fit at its next ``should_stop`` check.
"""

import os
import queue
import signal
import sys
import threading

from drake_teleop.refit.refit_worker import read_message, run_fit, send_message


def main() -> None:
    # The parent handles Ctrl-C (it runs in another session anyway) and stops us.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    inp = sys.stdin.buffer
    out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    # Whatever a fit prints goes to standard error, not into the results.
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    jobs: queue.Queue = queue.Queue()
    cancelled: set[int] = set()

    def read() -> None:
        while True:
            try:
                kind, job_id, payload = read_message(inp)
            except (EOFError, OSError):
                cancelled.add(-1)  # stop whatever runs
                jobs.put(None)
                return
            if kind == "cancel":
                cancelled.add(job_id)
            else:
                jobs.put((job_id, payload))

    threading.Thread(target=read, name="refit-requests", daemon=True).start()
    while (item := jobs.get()) is not None:
        job_id, (fit, local, remote, previous, pass_stop) = item

        def should_stop(job_id=job_id) -> bool:
            return job_id in cancelled or -1 in cancelled

        try:
            value, ok = run_fit(fit, local, remote, previous, should_stop, pass_stop), True
        except BaseException as e:  # sent back: the parent logs it, the old mapping stays
            value, ok = e, False
        try:
            send_message(out, (job_id, ok, value))
        except (OSError, ValueError):  # the parent is gone
            return
        except Exception as e:  # an exception that does not pickle
            send_message(out, (job_id, False, RuntimeError(repr(value if not ok else e))))


if __name__ == "__main__":
    main()
    # Nothing to clean up: skip the interpreter's teardown (seconds with torch loaded).
    sys.stderr.flush()
    os._exit(0)
