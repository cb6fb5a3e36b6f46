"""A signal outside a command's graceful block stops it, even from inside a finalizer."""

import gc
import os
import signal
import time
import weakref

import pytest

from drake_teleop.common import interrupt


class _SignalsInItsFinalizer:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)  # the handler runs here, inside __del__


class _SignalsAndReturns:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)


class _Referent:
    pass


def _signal_in_a_weakref_callback(_ref):
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(0.01)  # the handler runs here, inside the callback


def _busy(seconds):
    for _ in range(int(seconds / 0.001)):
        time.sleep(0.001)


def test_a_signal_inside_a_finalizer_still_stops_the_block():
    # Raised inside __del__, the interrupt would be printed as "Exception ignored" and
    # lost (numba's ObjectRef.__del__ on a clean clone); it comes out of the block instead.
    with pytest.raises(interrupt.Interrupted, match="SIGINT"):
        with interrupt.immediate_signals():
            obj = _SignalsInItsFinalizer()
            del obj
            gc.collect()
            _busy(0.5)
    assert interrupt.immediate_reason() == "SIGINT"


def test_a_signal_inside_a_weakref_callback_still_stops_the_block():
    with pytest.raises(interrupt.Interrupted, match="SIGTERM"):
        with interrupt.immediate_signals():
            obj = _Referent()
            ref = weakref.ref(obj, _signal_in_a_weakref_callback)
            del obj
            _busy(0.5)
    assert ref() is None
    assert interrupt.immediate_reason() == "SIGTERM"


def test_a_retry_that_lands_in_another_finalizer_is_retried_again():
    # Finalizers keep running while the retry is due: each swallows one raise, and the
    # interrupt still comes out once the code is back in an ordinary frame.
    refs = []
    with pytest.raises(interrupt.Interrupted, match="SIGINT"):
        with interrupt.immediate_signals():
            obj = _SignalsAndReturns()
            del obj
            for _ in range(20):
                r = _Referent()
                refs.append(weakref.ref(r, lambda _r: time.sleep(0.02)))
                del r
            _busy(0.5)
    assert interrupt.immediate_reason() == "SIGINT"


def test_other_unraisable_errors_still_reach_the_previous_hook():
    seen = []
    old = os.sys.unraisablehook
    os.sys.unraisablehook = seen.append
    try:
        with interrupt.immediate_signals():

            class _Fails:
                def __del__(self):
                    raise ValueError("from a finalizer")

            obj = _Fails()
            del obj
            gc.collect()
    finally:
        os.sys.unraisablehook = old
    assert [type(s.exc_value) for s in seen] == [ValueError]
