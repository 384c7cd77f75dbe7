"""What every `embevo` command shares: the typer app, the one-line failure, the log,
config overrides from the command line, and opening a run's records read-only.

Every error a user can cause (a bad config or arena, a damaged or busy run folder, a bad
command line, a full disk) ends with exit code 2 and one line naming what is wrong;
never a traceback, and nothing already recorded is lost. Ctrl-C keeps every finished
generation and exits with 130. Logs go to standard error, results to standard output.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from embevo import __version__
from embevo.experiment import runfolder
from embevo.experiment.checkpoint import CheckpointError
from embevo.experiment.config import (
    Config,
    ConfigError,
    load_config,
    parse_config,
)
from embevo.experiment.runner import Run, RunError
from embevo.monitor.store import STORE_NAME, Store, StoreError
from embevo.world.arena import ArenaError

app = typer.Typer(
    help="Embodied evolution of RAM-network robot controllers (do Valle Simoes, 2008).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
console = Console(stderr=True)
USER_ERRORS = (ConfigError, ArenaError, RunError, StoreError, CheckpointError,
               runfolder.FolderError)


def fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


def log(message: str) -> None:
    typer.echo(message, err=True)


def _show_version(value: bool) -> None:
    if value:
        typer.echo(f"embevo {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_show_version, is_eager=True,
                                          help="Print embevo's version and exit.")] = False,
) -> None:
    """Embodied evolution of RAM-network robot controllers (do Valle Simoes, 2008)."""


def override(config: Config, section: str, **values: object) -> Config:
    changes = {k: v for k, v in values.items() if v is not None}
    if not changes:
        return config
    data = config.model_dump(mode="json")
    data[section].update(changes)
    return parse_config(data, "command line")


def output_folder(out: str | None, config: Config) -> Path:
    if out is None:
        return Path("results") / config.experiment.name
    if not out.strip():
        raise runfolder.FolderError("--out must name a folder (got an empty string)")
    return Path(out)


def process_config(path: Path) -> Config:
    try:
        return load_config(str(path))
    except USER_ERRORS as error:
        fail(str(error))


@contextmanager
def reading(out: Path):
    """The run in `out`, opened read-only, its stored config checked; damage is a one-line
    error."""
    try:
        store = Store.open_readonly(out / STORE_NAME)
    except StoreError as error:
        fail(str(error))
    try:
        parse_config(store.meta()["config"], f"{store.path} (the stored config)")
        yield store
    except (StoreError, ArenaError, ConfigError) as error:
        fail(str(error))
    finally:
        store.close()


def draw_figures(store: Store, folder: Path) -> list[Path]:
    from embevo.monitor.plots import experiment_figures

    name = store.meta()["config"]["experiment"]["name"]
    return experiment_figures(store, folder, name)


def open_dashboard(folder: Path, host: str, port: int, active: Run | None = None):
    """The dashboard on `folder`, bound but not yet serving; a folder with no run or a
    port in use is a one-line error (and a run already started is closed first, keeping
    its folder as it is)."""
    from embevo.monitor.dashboard.app import DashboardError
    from embevo.monitor.dashboard.serving import Dashboard, ServeError

    try:
        return Dashboard(folder, host, port)
    except (DashboardError, ServeError) as error:
        if active is not None:
            active.close("interrupted")
        fail(str(error))
