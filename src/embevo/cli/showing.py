"""The commands that show what is there: `plot`, `animate`, `dashboard`, `experiments`,
`arenas`."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from embevo.cli import common
from embevo.cli.common import draw_figures, fail, log, open_dashboard, reading
from embevo.experiment.config import (
    ConfigError,
    load_config,
    preset_files,
)
from embevo.monitor.dashboard import HOST as DASHBOARD_HOST
from embevo.monitor.dashboard import PORT as DASHBOARD_PORT
from embevo.world.arena import ArenaError, arena_files, load_arena

ANIMATE_LOG_SECONDS = 5.0
"""Outside a terminal, `animate` says how far it is at least this often."""


def dashboard(
    folder: Annotated[Path, typer.Argument(help="The folder of a run or of a sweep.")]
    = Path("results/exp3"),
    port: Annotated[int, typer.Option(help="The port to serve on (0: any free one).",
                                      min=0, max=65535)] = DASHBOARD_PORT,
    host: Annotated[str, typer.Option(help="The address to serve on; loopback unless "
                                      "told otherwise.")] = DASHBOARD_HOST,
) -> None:
    """Show a run (arena, fitness, behaviour, mating seasons, robots) or a sweep in the
    browser, read-only; a run in progress grows on the page as it records. Ctrl-C stops."""
    server = open_dashboard(folder, host, port)
    log(f"dashboard: {server.url} (Ctrl-C stops it)")
    server.serve()


def plot(
    out: Annotated[Path, typer.Argument(help="The folder of a run.")],
    figures: Annotated[Path | None, typer.Option(
        help="Where to write the figures [default: OUT/figures].")] = None,
) -> None:
    """Draw the chapter's figures (PNG and SVG) from a run's records."""
    target = figures or out / "figures"
    with reading(out) as store:
        if store.generations_done() == 0:
            fail(f"{out} has no finished generation yet")
        try:
            paths = draw_figures(store, target)
        except OSError as error:
            fail(f"cannot write figures in {target} ({error.strerror or error}); "
                 "give --figures DIR")
    for path in paths:
        typer.echo(str(path))


def animate(
    out: Annotated[Path, typer.Argument(help="The folder of a run.")],
    generation: Annotated[int, typer.Option(help="Generation to animate (1-based).")],
    replicate: Annotated[int, typer.Option(help="Replicate (recorded ones only).")] = 0,
    speed: Annotated[float, typer.Option(help="Playback speed, times real time (> 0).")] = 5.0,
    figures: Annotated[Path | None, typer.Option(
        help="Where to write the GIF [default: OUT/figures].")] = None,
) -> None:
    """Animate one working season (GIF): the arena, the robots and their paths."""
    from embevo.monitor.plots import animate_season

    if not 0.01 <= speed <= 1000:
        fail(f"--speed must be within 0.01..1000 (times real time), got {speed}")
    target = figures or out / "figures"
    with reading(out) as store:
        done = store.generations_done()
        if done == 0:
            fail(f"{out} has no finished generation yet")
        if not 1 <= generation <= done:
            fail(f"--generation must be 1..{done} for {out}")
        columns = (TextColumn("drawing"), BarColumn(), MofNCompleteColumn(),
                   TimeElapsedColumn(), TimeRemainingColumn())
        terminal = common.console.is_terminal
        with Progress(*columns, console=common.console, disable=not terminal) as bar:
            task = bar.add_task("frames", total=None)
            said = {"at": time.monotonic()}

            def drawn(done: int, total: int) -> None:
                if done == 0:  # the season is found and whole: say what is being drawn
                    log(f"animate: replicate {replicate}, generation {generation} of {out}, "
                        f"{total} frames at {speed:g} x real time")
                bar.update(task, completed=done + 1, total=total)
                now = time.monotonic()
                if not terminal and (done == 0 or done + 1 == total
                                                or now - said["at"] >= ANIMATE_LOG_SECONDS):
                    said["at"] = now
                    log(f"drawing frame {done + 1} of {total}")

            try:
                path = animate_season(store, target, replicate, generation - 1, speed=speed,
                                      progress=drawn)
            except ValueError as error:
                fail(str(error))
            except OSError as error:
                fail(f"cannot write the GIF in {target} ({error.strerror or error}); "
                     "give --figures DIR")
    typer.echo(str(path))


def experiments(
    show: Annotated[str | None, typer.Option(
        help="Print this preset's TOML (with its comments), to copy and change.")] = None,
) -> None:
    """List the experiment presets, one line each."""
    presets = preset_files()
    if show is not None:
        if show not in presets:
            fail(f"unknown preset {show!r}; presets: {', '.join(presets)}")
        typer.echo(presets[show].read_text(encoding="utf-8"), nl=False)
        return
    width = max(map(len, presets), default=0)
    for name in presets:
        try:
            config = load_config(name)
        except ConfigError as error:
            typer.echo(f"{name:{width}s} (broken: {error})")
            continue
        typer.echo(f"{name:{width}s} {config.experiment.description}")


def arenas() -> None:
    """List the shipped arenas, one line each: size and obstacles."""
    for name in arena_files():
        try:
            arena = load_arena(name)
        except ArenaError as error:
            typer.echo(f"{name:12s} (broken: {error})")
            continue
        layout = arena.layout
        parts = [counted(len(layout.walls), "wall"), counted(len(layout.boxes), "box"),
                 counted(len(layout.cylinders), "cylinder")]
        typer.echo(f"{name:12s} {arena.width:g} x {arena.height:g} m, {', '.join(parts)}")


def counted(n: int, thing: str) -> str:
    """'1 box', '3 boxes', '0 walls'."""
    plural = thing + ("es" if thing.endswith(("s", "x")) else "s")
    return f"{n} {thing if n == 1 else plural}"
