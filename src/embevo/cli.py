"""The `embevo` command: a thin layer over the library.

Every error a user can cause (a bad config or arena, a damaged or busy run folder, a bad
command line, a full disk) ends with exit code 2 and one line naming what is wrong;
never a traceback, and nothing already recorded is lost. Ctrl-C keeps every finished
generation and exits with 130. Logs go to standard error, results to standard output.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from embevo import __version__
from embevo.experiment import runfolder
from embevo.experiment.checkpoint import CheckpointError
from embevo.experiment.config import (
    Config,
    ConfigError,
    load_config,
    parse_config,
    preset_files,
)
from embevo.experiment.runner import GenerationSummary, Run, RunError
from embevo.monitor.store import STORE_NAME, Store, StoreError
from embevo.world.arena import ArenaError, arena_files, load_arena

try:
    from typer._click import exceptions as click_exceptions
except ImportError:  # a typer that does not vendor click
    from click import exceptions as click_exceptions

app = typer.Typer(
    help="Embodied evolution of RAM-network robot controllers (do Valle Simoes, 2008).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console(stderr=True)
USER_ERRORS = (ConfigError, ArenaError, RunError, StoreError, CheckpointError,
               runfolder.FolderError)
LOG_EVERY = 10
"""Generations between log lines when standard error is not a terminal."""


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


def drive(run: Run) -> None:
    """Run the remaining generations with a progress bar on a terminal, or a log line
    every `LOG_EVERY` generations elsewhere."""
    total = run.config.experiment.generations
    started = time.perf_counter()
    if not console.is_terminal:
        def line(summary: GenerationSummary) -> None:
            done = summary.generation + 1
            if done % LOG_EVERY == 0 or done == total:
                log(f"generation {done}/{total}  average {summary.average:7.1f}  "
                    f"best {summary.best:7.1f}  elapsed {time.perf_counter() - started:6.1f} s")

        run.run(line)
        return
    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("avg {task.fields[average]:7.1f}  best {task.fields[best]:7.1f}"),
               TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console) as progress:
        task = progress.add_task(run.config.experiment.name, total=total,
                                 completed=run.generation, average=0.0, best=0.0)

        def show(summary: GenerationSummary) -> None:
            progress.update(task, advance=1, average=summary.average, best=summary.best)

        run.run(show)


def carry_out(run: Run) -> None:
    """Drive `run` to its end and draw its figures. Ctrl-C, a full disk or an unwritable
    folder stop it with every finished generation kept and the way to resume said."""
    out = run.out
    try:
        drive(run)
    except KeyboardInterrupt:
        run.close("interrupted")
        log(f"interrupted: the records keep all {run.generation} finished generations; "
            f"continue with `embevo resume {out}`")
        raise typer.Exit(130) from None
    except StoreError as error:
        run.close("failed")
        fail(f"{error}; the {run.generation} finished generations are kept: free space or "
             f"permissions, then `embevo resume {out}`")
    except BaseException:
        run.close("crashed")
        raise
    try:
        figures = draw_figures(run.store, out / "figures")
    except (OSError, StoreError) as error:
        run.close("finished")
        fail(f"the run is recorded but its figures could not be written ({error}); "
             f"`embevo plot {out} --figures DIR` draws them elsewhere")
    run.close("finished")
    typer.echo(f"records: {run.store.path}")
    typer.echo(f"figures: {', '.join(str(p) for p in figures if p.suffix == '.png')}")


def draw_figures(store: Store, folder: Path) -> list[Path]:
    from embevo.monitor.plots import experiment_figures

    name = store.meta()["config"]["experiment"]["name"]
    return experiment_figures(store, folder, name)


@app.command()
def run(
    experiment: Annotated[str, typer.Argument(help="A preset name (see `embevo experiments`) "
                                              "or the path of a TOML config.")],
    generations: Annotated[int | None, typer.Option(help="Generations to run.")] = None,
    replicates: Annotated[int | None, typer.Option(help="Independent populations.")] = None,
    seed: Annotated[int | None, typer.Option(help="Experiment seed.")] = None,
    out: Annotated[str | None, typer.Option(help="Output folder [default: results/NAME].")]
    = None,
    force: Annotated[bool, typer.Option(help="Overwrite a run already in the folder.")] = False,
) -> None:
    """Run an experiment: records in OUT/records.sqlite, figures in OUT/figures, the
    resolved config in OUT/config.toml and provenance in OUT/run.json."""
    try:
        config = load_config(experiment)
        overrides = {k: v for k, v in (("generations", generations),
                                       ("replicates", replicates), ("seed", seed))
                     if v is not None}
        config = override(config, "experiment", **overrides)
        target = output_folder(out, config)
        provenance = runfolder.provenance(experiment, overrides, config.experiment.seed)
        active = Run.start(config, target, force=force, provenance=provenance)
    except USER_ERRORS as error:
        fail(str(error))
    kind = "preset" if experiment in preset_files() else "config"
    log(f"{kind}: {experiment}")
    log(f"seed: {config.experiment.seed}")
    log(f"replicates: {config.experiment.replicates}")
    log(f"output: {target}")
    carry_out(active)


@app.command()
def resume(out: Annotated[Path, typer.Argument(help="The folder of a run.")]) -> None:
    """Continue a killed or unfinished run exactly where its records end."""
    try:
        active = Run.resume(out)
    except USER_ERRORS as error:
        fail(str(error))
    total = active.config.experiment.generations
    if active.finished:
        log(f"{out}: all {total} generations are done")
    else:
        log(f"resuming {out} at generation {active.generation + 1} of {total}")
    carry_out(active)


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


@app.command()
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


@app.command()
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
        with Progress(*columns, console=console, disable=not console.is_terminal) as bar:
            task = bar.add_task("frames", total=None)

            def drawn(done: int, total: int) -> None:
                bar.update(task, completed=done + 1, total=total)
                if not console.is_terminal and done % 100 == 0:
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


def _fmt(stat: tuple[float, float, float] | None) -> str:
    if stat is None or stat[0] != stat[0]:
        return "-"
    median, q1, q3 = stat
    return f"{median:.0f} [{q1:.0f}, {q3:.0f}]"


@app.command()
def report(
    outs: Annotated[list[Path], typer.Argument(help="Run folders, one per experiment.")],
    threshold: Annotated[float, typer.Option(help="Population average to reach.")] = 4500.0,
    markdown: Annotated[bool, typer.Option(help="Print a Markdown table.")] = False,
) -> None:
    """Statistics over each experiment's replicates: median [IQR] of the population average
    and the best robot at generations 30, 60, 120; the first generation whose average
    reaches the threshold; drops of the best robot by more than 100. Dead robots do not
    count."""
    from embevo.monitor.stats import CHECKPOINTS, summarise

    rows = []
    for out in outs:
        with reading(out) as store:
            name = store.meta()["config"]["experiment"]["name"]
            try:
                s = summarise(name, store, threshold)
            except ValueError as error:
                fail(str(error))
        cells = [s.name, str(s.replicates), str(s.generations)]
        for g in CHECKPOINTS:
            cells += [_fmt(s.at[g][0] if s.at[g] else None), _fmt(s.at[g][1] if s.at[g] else None)]
        first, hits = s.first_reach
        cells += [f"{first:.0f} ({hits}/{s.replicates})" if first else f"never (0/{s.replicates})",
                  f"{_fmt(s.drops)}", f"{s.drops_per_100:.1f}"]
        rows.append(cells)
    headers = ["experiment", "reps", "gens"]
    for g in CHECKPOINTS:
        headers += [f"avg@{g}", f"best@{g}"]
    headers += [f"first avg>={threshold:.0f}", "best drops>100", "drops/100 gen"]
    if markdown:
        typer.echo("| " + " | ".join(headers) + " |")
        typer.echo("|" + "---|" * len(headers))
        for cells in rows:
            typer.echo("| " + " | ".join(cells) + " |")
        return
    table = Table(*headers, title="median [IQR] over replicates")
    for cells in rows:
        table.add_row(*cells)
    Console(width=None if sys.stdout.isatty() else 220).print(table)


@app.command()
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
    for name in presets:
        try:
            config = load_config(name)
        except ConfigError as error:
            typer.echo(f"{name:12s} (broken: {error})")
            continue
        typer.echo(f"{name:12s} {config.experiment.description}")


@app.command()
def arenas() -> None:
    """List the shipped arenas, one line each: size and obstacles."""
    for name in arena_files():
        try:
            arena = load_arena(name)
        except ArenaError as error:
            typer.echo(f"{name:12s} (broken: {error})")
            continue
        layout = arena.layout
        typer.echo(f"{name:12s} {arena.width:g} x {arena.height:g} m, {len(layout.walls)} walls, "
                   f"{len(layout.boxes)} boxes, {len(layout.cylinders)} cylinders")


@app.command()
def version() -> None:
    """Print embevo's version."""
    typer.echo(__version__)


def main(argv: Sequence[str] | None = None) -> None:
    """Console-script entry point; exits with the command's code (2 for a user error,
    130 for Ctrl-C)."""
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
    sys.exit(code if isinstance(code, int) else 0)
