"""Test-session setup shared by every test module."""

import signal

if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    # A suite started in the background of a non-interactive shell inherits an ignored
    # SIGINT, and so would every embevo process it starts: the Ctrl-C tests would see
    # runs that cannot be interrupted. A user's terminal gives the default; so does this
    # (exec resets a handled signal to the default, not an ignored one).
    signal.signal(signal.SIGINT, signal.default_int_handler)
