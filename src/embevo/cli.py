"""The `embevo` command: a thin layer over the library.

Every error a user can cause (a bad config, a missing arena, an existing output folder)
ends with exit code 2 and one line naming what is wrong; never a traceback.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from embevo import __version__
from embevo.experiment.config import Config, ConfigError, load_config, parse_config, preset_files
from embevo.experiment.runner import GenerationSummary, Run, RunError
from embevo.monitor.store import STORE_NAME, Store
from embevo.world.arena import ArenaError

app = typer.Typer(
    help="Embodied evolution of RAM-network robot controllers (do Valle Simoes, 2008).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console(stderr=True)
USER_ERRORS = (ConfigError, ArenaError, RunError)


def fail(message: str) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(2)


def override(config: Config, section: str, **values: object) -> Config:
    changes = {k: v for k, v in values.items() if v is not None}
    if not changes:
        return config
    data = config.model_dump(mode="json")
    data[section].update(changes)
    return parse_config(data, "command line")


def drive(run: Run) -> None:
    total = run.config.experiment.generations
    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("avg {task.fields[average]:7.1f}  best {task.fields[best]:7.1f}"),
               TimeElapsedColumn())
    with Progress(*columns, console=console, transient=not console.is_terminal) as progress:
        task = progress.add_task(run.config.experiment.name, total=total,
                                 completed=run.generation, average=0.0, best=0.0)

        def show(summary: GenerationSummary) -> None:
            progress.update(task, advance=1, average=summary.average, best=summary.best)

        run.run(show)


def finish(run: Run) -> None:
    from embevo.monitor.plots import experiment_figures

    figures = experiment_figures(run.store, run.out / "figures", run.config.experiment.name)
    typer.echo(f"records: {run.store.path}")
    typer.echo(f"figures: {', '.join(str(p) for p in figures if p.suffix == '.png')}")


@app.command()
def run(
    experiment: Annotated[str, typer.Argument(help="A preset name (see `embevo experiments`) "
                                              "or the path of a TOML config.")],
    generations: Annotated[int | None, typer.Option(help="Generations to run.")] = None,
    replicates: Annotated[int | None, typer.Option(help="Independent populations.")] = None,
    seed: Annotated[int | None, typer.Option(help="Experiment seed.")] = None,
    out: Annotated[Path | None, typer.Option(help="Output folder [default: results/NAME].")]
    = None,
    force: Annotated[bool, typer.Option(help="Overwrite a run already in the folder.")] = False,
) -> None:
    """Run an experiment: records in OUT/records.sqlite, figures in OUT/figures."""
    try:
        config = load_config(experiment)
        config = override(config, "experiment", generations=generations,
                          replicates=replicates, seed=seed)
        target = out or Path("results") / config.experiment.name
        active = Run.start(config, target, force=force)
    except USER_ERRORS as error:
        fail(str(error))
    drive(active)
    finish(active)
    active.close()


@app.command()
def resume(out: Annotated[Path, typer.Argument(help="The folder of a run.")]) -> None:
    """Continue a killed or unfinished run exactly where its records end."""
    try:
        active = Run.resume(out)
    except USER_ERRORS as error:
        fail(str(error))
    if active.finished:
        typer.echo(f"{out}: all {active.generation} generations are done")
    drive(active)
    finish(active)
    active.close()


def open_store(out: Path) -> Store:
    if not (out / STORE_NAME).exists():
        fail(f"{out} holds no run ({STORE_NAME} is missing)")
    return Store(out / STORE_NAME)


@app.command()
def plot(out: Annotated[Path, typer.Argument(help="The folder of a run.")]) -> None:
    """Draw the chapter's figures (PNG and SVG) from a run's records."""
    from embevo.monitor.plots import experiment_figures

    store = open_store(out)
    if store.generations_done() == 0:
        fail(f"{out} has no finished generation yet")
    name = store.meta()["config"]["experiment"]["name"]
    for path in experiment_figures(store, out / "figures", name):
        typer.echo(str(path))


@app.command()
def animate(
    out: Annotated[Path, typer.Argument(help="The folder of a run.")],
    generation: Annotated[int, typer.Option(help="Generation to animate (1-based).")],
    replicate: Annotated[int, typer.Option(help="Replicate (recorded ones only).")] = 0,
    speed: Annotated[float, typer.Option(help="Playback speed, times real time.")] = 5.0,
) -> None:
    """Animate one working season (GIF): the arena, the robots and their paths."""
    from embevo.monitor.plots import animate_season

    store = open_store(out)
    done = store.generations_done()
    if not 1 <= generation <= done:
        fail(f"--generation must be 1..{done} for {out}")
    try:
        typer.echo(str(animate_season(store, out / "figures", replicate, generation - 1,
                                      speed=speed)))
    except ValueError as error:
        fail(str(error))


def _fmt(stat: tuple[float, float, float] | None) -> str:
    if stat is None:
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
    reaches the threshold; drops of the best robot by more than 100."""
    from embevo.monitor.stats import CHECKPOINTS, summarise

    rows = []
    for out in outs:
        store = open_store(out)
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
def experiments() -> None:
    """List the experiment presets, one line each."""
    for name, path in preset_files().items():
        try:
            config = load_config(path)
        except ConfigError as error:
            typer.echo(f"{name:12s} (broken: {error})")
            continue
        typer.echo(f"{name:12s} {config.experiment.description}")


@app.command()
def version() -> None:
    """Print embevo's version."""
    typer.echo(__version__)


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except KeyboardInterrupt:
        console.print("interrupted: the records hold every finished generation; "
                      "continue with `embevo resume OUT`")
        sys.exit(130)
