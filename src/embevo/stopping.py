"""A stop signal (SIGTERM) as an exception in the main thread that cannot be lost.

Python runs a signal's handler in the main thread between two bytecodes, wherever that
thread is, a finalizer (`__del__`) included; an exception raised in a finalizer is
printed as "Exception ignored" and dropped, and the program goes on as if no signal had
come. A robot process compiling its numba accounting missed its SIGTERM that way in 4 of
28 runs of its test on a busy machine: llvmlite's finalizers run often while numba
compiles. Here the exception of a stop signal carries its signal, and a stop swallowed
by a finalizer is signalled again from another thread a moment later, when the
finalizer has returned (again, if the main thread is then in another one).
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable

_SIGNAL = "_embevo_stop_signal"
"""The attribute that marks an exception as a stop signal's, holding its number."""

AGAIN_AFTER = 0.01
"""Seconds after which a swallowed stop is signalled again, to the main thread (so that a
sleep or a wait there is interrupted): raised at once, inside the unraisable hook that
reports it, it would be swallowed too."""


def stop_on(signum: int, make: Callable[[int], BaseException]) -> None:
    """Have signal `signum` raise `make(signum)` in the main thread, never lost to a
    finalizer. Call it from the main thread (Python installs handlers only there)."""
    def stop(received: int, frame: object) -> None:
        error = make(received)
        setattr(error, _SIGNAL, received)
        raise error

    if not isinstance(sys.unraisablehook, _Redeliver):
        sys.unraisablehook = _Redeliver(sys.unraisablehook)
    signal.signal(signum, stop)


def stop_signal(error: BaseException | None) -> int | None:
    """The signal whose stop `error` is, if it is one."""
    return getattr(error, _SIGNAL, None)


class _Redeliver:
    """sys.unraisablehook: a stop swallowed by a finalizer is signalled again; anything
    else goes to the hook that was there before."""

    def __init__(self, before: Callable) -> None:
        self.before = before

    def __call__(self, unraisable) -> None:
        signum = stop_signal(unraisable.exc_value)
        if signum is None:
            self.before(unraisable)
            return
        again = threading.Timer(AGAIN_AFTER, signal.pthread_kill,
                                (threading.main_thread().ident, signum))
        again.daemon = True
        again.start()
