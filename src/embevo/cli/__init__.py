"""The `embevo` command: a thin layer over the library, one module per family of
commands (`running`, `sweeping`, `process_commands`, `reporting`, `showing`,
`firmware_command`), sharing `common`'s app, failure and log and `progress`'s bars.

Every error a user can cause ends with exit code 2 and one line naming what is wrong;
Ctrl-C exits with 130 (SIGTERM, taken as Ctrl-C, with 143), keeping every finished
generation.
"""

from __future__ import annotations

import importlib
import signal
import sys
import threading
from collections.abc import Sequence

import typer

from embevo.cli import firmware_command, process_commands, reporting, running, showing, sweeping
from embevo.cli.common import app
from embevo.stopping import stop_on

COMMANDS = (
    ("run", running.run), ("resume", running.resume), ("sweep", sweeping.sweep),
    ("report", reporting.report), ("export", reporting.export), ("plot", showing.plot),
    ("animate", showing.animate), ("dashboard", showing.dashboard),
    ("experiments", showing.experiments), ("arenas", showing.arenas),
    ("robot", process_commands.robot), ("world", process_commands.world),
    ("monitor", process_commands.monitor), ("firmware", firmware_command.firmware),
)
"""Every command, in the order `embevo --help` lists them."""
for name, command in COMMANDS:
    app.command(name)(command)

click_exceptions = importlib.import_module(typer.BadParameter.__module__)
"""The exceptions of the click that typer runs on (its own copy in typer 0.2x, click itself
before), found through typer's public BadParameter: a usage error is caught as such."""


_TERMINATED: list[int] = []
"""The SIGTERM received, if one was."""


def _terminated(signum: int) -> KeyboardInterrupt:
    """SIGTERM (`kill`, a job scheduler's stop) taken as Ctrl-C: the run or sweep notes
    how its session ended and keeps what it finished; the exit code is then 143."""
    _TERMINATED.append(signum)
    return KeyboardInterrupt()


def main(argv: Sequence[str] | None = None) -> None:
    """Console-script entry point; exits with the command's code (2 for a user error,
    130 for Ctrl-C, 143 for SIGTERM)."""
    if threading.current_thread() is threading.main_thread() and \
            signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        stop_on(signal.SIGTERM, _terminated)
    try:
        code = app(args=list(sys.argv[1:] if argv is None else argv), prog_name="embevo",
                   standalone_mode=False)
    except click_exceptions.NoArgsIsHelpError as error:
        typer.echo(error.ctx.get_help())
        code = 0
    except click_exceptions.UsageError as error:
        where = f" (see `{error.ctx.command_path} --help`)" if error.ctx else ""
        message = " ".join(error.format_message().split())
        typer.echo(f"error: {message}{where}", err=True)
        code = 2
    except (typer.Abort, KeyboardInterrupt):
        typer.echo("interrupted", err=True)
        code = 130
    code = code if isinstance(code, int) else 0
    sys.exit(128 + _TERMINATED[0] if code == 130 and _TERMINATED else code)
