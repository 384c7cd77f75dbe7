"""Test-session setup and fixtures shared by every test module."""

import signal

import pytest

from tests.kits.broker import RunningBroker, running_broker

if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    # A suite started in the background of a non-interactive shell inherits an ignored
    # SIGINT, and so would every embevo process it starts: the Ctrl-C tests would see
    # runs that cannot be interrupted. A user's terminal gives the default; so does this
    # (exec resets a handled signal to the default, not an ignored one).
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def broker(tmp_path) -> RunningBroker:
    """A mosquitto of the test's own on a free loopback port, which the test may kill and
    start again (`RunningBroker`); stopped by PID afterwards."""
    with running_broker(tmp_path) as running:
        yield running
