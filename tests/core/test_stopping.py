"""A stop signal raised while a finalizer runs is not lost (Python drops an exception
raised in `__del__`): the program stops all the same, with the stop's exit code."""

from __future__ import annotations

import subprocess
import sys
import textwrap

PROGRAM = textwrap.dedent("""
    import signal, sys, time
    from embevo.stopping import stop_on

    stop_on(signal.SIGTERM, lambda signum: SystemExit(128 + signum))

    class Finalized:
        def __del__(self):
            {finalizer}

    Finalized()
    time.sleep(float(sys.argv[1]))
    print("went on")
""")


def run(finalizer: str, sleep: float) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", PROGRAM.format(finalizer=finalizer),
                           str(sleep)], capture_output=True, text=True, timeout=300)


def test_a_stop_taken_by_a_finalizer_stops_the_program():
    """The SIGTERM arrives while a finalizer runs, so its handler raises there: without
    the second delivery the program would sleep its 120 s and go on."""
    done = run("signal.raise_signal(signal.SIGTERM)", 120)
    assert done.returncode == 128 + 15, done.stderr
    assert "went on" not in done.stdout and "Exception ignored" not in done.stderr


def test_any_other_error_of_a_finalizer_is_reported_as_before():
    done = run("raise ValueError('of its own')", 0)
    assert done.returncode == 0 and "went on" in done.stdout
    assert "Exception ignored" in done.stderr and "ValueError: of its own" in done.stderr
