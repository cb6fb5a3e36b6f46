"""A signal outside a command's graceful block stops it, even from inside a finalizer."""

import gc
import os
import signal
import time

import pytest

from drake_teleop.common import interrupt


class _SignalsInItsFinalizer:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)  # the handler runs here, inside __del__


def test_a_signal_inside_a_finalizer_still_stops_the_block():
    # Raised inside __del__, the interrupt would be printed as "Exception ignored" and
    # lost (numba's ObjectRef.__del__ on a clean clone); it comes out of the block instead.
    with pytest.raises(interrupt.Interrupted, match="SIGINT"):
        with interrupt.immediate_signals():
            obj = _SignalsInItsFinalizer()
            del obj
            gc.collect()
            for _ in range(500):
                time.sleep(0.001)
    assert interrupt.immediate_reason() == "SIGINT"
