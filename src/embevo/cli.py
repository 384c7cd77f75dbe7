"""The `embevo` command: a thin layer over the library.

Every error a user can cause (a bad config or arena, a damaged or busy run folder, a bad
command line, a full disk) ends with exit code 2 and one line naming what is wrong;
never a traceback, and nothing already recorded is lost. Ctrl-C keeps every finished
generation and exits with 130. Logs go to standard error, results to standard output.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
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
from rich.text import Text

from embevo import __version__
from embevo._numba_cache import season_compiled
from embevo.experiment import runfolder
from embevo.experiment.checkpoint import CheckpointError
from embevo.experiment.config import (
    Config,
    ConfigError,
    load_config,
    parse_config,
    preset_files,
)
from embevo.experiment.runner import Run, RunError
from embevo.monitor.dashboard import HOST as DASHBOARD_HOST
from embevo.monitor.dashboard import PORT as DASHBOARD_PORT
from embevo.monitor.store import STORE_NAME, Store, StoreError, StoreGone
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
    rich_markup_mode=None,
)
console = Console(stderr=True)
USER_ERRORS = (ConfigError, ArenaError, RunError, StoreError, CheckpointError,
               runfolder.FolderError)
LOG_EVERY = 10
ANIMATE_LOG_SECONDS = 5.0
"""Outside a terminal, `animate` says how far it is at least this often."""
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


@contextmanager
def generation_progress(name: str, total: int, done: int
                        ) -> Iterator[Callable[[int, float, float, float], None]]:
    """A way to show generations done (count, average and best fitness of the last one,
    seconds elapsed): a bar on a terminal, a log line every `LOG_EVERY` generations
    elsewhere. The bar shows no fitness until the first generation ends."""
    if not console.is_terminal:
        def line(done: int, average: float, best: float, elapsed: float) -> None:
            if done % LOG_EVERY == 0 or done == total:
                log(f"generation {done}/{total}  average {average:7.1f}  "
                    f"best {best:7.1f}  elapsed {elapsed:6.1f} s")

        yield line
        return
    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("avg {task.fields[average]}  best {task.fields[best]}"),
               TimeElapsedColumn(), TimeRemainingColumn())
    waiting = "      -"
    with Progress(*columns, console=console) as bar:
        task = bar.add_task(name, total=total, completed=done, average=waiting, best=waiting)

        def show(done: int, average: float, best: float, elapsed: float) -> None:
            bar.update(task, completed=done, average=f"{average:7.1f}", best=f"{best:7.1f}")

        yield show


def drive(run: Run) -> None:
    """Run the remaining generations, showing each (`generation_progress`)."""
    started = time.perf_counter()
    with generation_progress(run.config.experiment.name, run.config.experiment.generations,
                             run.generation) as show:
        run.run(lambda summary: show(summary.generation + 1, summary.average, summary.best,
                                     time.perf_counter() - started))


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
    except StoreGone as error:
        run.close("failed")
        fail(str(error))
    except StoreError as error:
        run.close("failed")
        fail(f"{error}; the {run.generation} finished generations are kept: free space or "
             f"permissions, then `embevo resume {out}`")
    except BaseException:
        run.close("crashed")
        raise
    try:
        run.store.check_still_there()
    except StoreGone as error:
        run.close("failed")
        fail(str(error))
    try:
        figures = draw_figures(run.store, out / "figures")
    except (OSError, StoreError) as error:
        run.close("finished")
        fail(f"the run is recorded but its figures could not be written ({error}); "
             f"`embevo plot {out} --figures DIR` draws them elsewhere")
    from embevo.monitor.stats import behaviour_summary, movement_warning

    warning, behaviour = movement_warning(run.store), behaviour_summary(run.store)
    run.close("finished")
    if warning:
        log(f"warning: {warning}")
    typer.echo(f"behaviour: {behaviour}")
    typer.echo(f"records: {run.store.path}")
    typer.echo(f"figures: {', '.join(str(p) for p in figures if p.suffix == '.png')}")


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


@app.command("dashboard")
def dashboard_command(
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


def draw_figures(store: Store, folder: Path) -> list[Path]:
    from embevo.monitor.plots import experiment_figures

    name = store.meta()["config"]["experiment"]["name"]
    return experiment_figures(store, folder, name)


@app.command()
def run(
    experiment: Annotated[str, typer.Argument(help="A preset name (see `embevo experiments`) "
                                              "or the path of a TOML config.")],
    generations: Annotated[int | None, typer.Option(
        help="Generations to run [default: the experiment's].")] = None,
    replicates: Annotated[int | None, typer.Option(
        help="Independent populations [default: the experiment's].")] = None,
    seed: Annotated[int | None, typer.Option(
        help="Experiment seed [default: the experiment's].")] = None,
    out: Annotated[str | None, typer.Option(help="Output folder [default: results/NAME].")]
    = None,
    force: Annotated[bool, typer.Option(help="Overwrite a run already in the folder.")] = False,
    dashboard: Annotated[bool, typer.Option(
        help="Serve the web dashboard on the run while it runs, and after it until Ctrl-C.")]
    = False,
    port: Annotated[int, typer.Option(help="The dashboard's port (with --dashboard).",
                                      min=0, max=65535)] = DASHBOARD_PORT,
    host: Annotated[str, typer.Option(help="The dashboard's address (with --dashboard); "
                                      "loopback unless told otherwise.")] = DASHBOARD_HOST,
    processes: Annotated[bool, typer.Option(
        help="Run replicate 0 as processes: one per robot, a world and a monitor, talking "
             "over an MQTT broker (mosquitto is started if no --broker is given).")] = False,
    broker: Annotated[str | None, typer.Option(
        help="The MQTT broker (mqtt://HOST:PORT), with --processes.")] = None,
    time_scale: Annotated[float, typer.Option(
        help="Wall seconds per simulated second of the radio and of real-time working "
             "seasons, with --processes.", min=0.01, max=100.0)] = 0.25,
    real_time: Annotated[bool, typer.Option(
        help="With --processes: working seasons in (scaled) real time instead of lock-step."
    )] = False,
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
        if processes:
            run_as_processes(config, target, broker, time_scale, real_time, force, provenance)
            return
        active = Run.start(config, target, force=force, provenance=provenance)
    except USER_ERRORS as error:
        fail(str(error))
    kind = "preset" if experiment in preset_files() else "config"
    log(f"{kind}: {experiment}")
    log(f"seed: {config.experiment.seed}")
    log(f"replicates: {config.experiment.replicates}")
    log(f"output: {target}")
    if not season_compiled(dict(os.environ)):
        log("compiling the world's kernels: the first run of this embevo install takes "
            "10 to 20 s more (numba caches them)")
    if not dashboard:
        carry_out(active)
        return
    server = open_dashboard(target, host, port, active).start()
    log(f"dashboard: {server.url}")
    carry_out(active)
    log(f"dashboard: {server.url} shows the finished run; Ctrl-C stops it")
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        server.stop()


@app.command()
def sweep(
    experiment: Annotated[str | None, typer.Argument(
        help="A preset, a config file, or a study file ([sweep] and [grid]).")] = None,
    replicates: Annotated[int | None, typer.Option(
        help="Replicates of every grid point [default: the study file's].")]
    = None,
    grid: Annotated[list[str] | None, typer.Option(
        help="PATH=V1,V2: a config field and its values; several make a product.")] = None,
    preset: Annotated[list[str] | None, typer.Option(
        help="Another preset or config to sweep over (repeatable).")] = None,
    generations: Annotated[int | None, typer.Option(
        help="Generations of every point [default: the study's or each preset's].")]
    = None,
    seed: Annotated[int | None, typer.Option(
        help="Experiment seed of every point [default: the study's or each preset's].")] = None,
    scheduler: Annotated[str | None, typer.Option(
        help="An existing Dask scheduler (tcp://HOST:PORT); nothing is started.")] = None,
    workers: Annotated[int | None, typer.Option(
        help="Worker processes of the local cluster [default: one per core].")] = None,
    out: Annotated[str | None, typer.Option(help="Output folder [default: results/NAME].")]
    = None,
    force: Annotated[bool, typer.Option(help="Overwrite a sweep already in the folder.")]
    = False,
    resume: Annotated[Path | None, typer.Option(
        help="Finish the interrupted sweep in this folder (runs only what is missing).")]
    = None,
    dashboard: Annotated[bool, typer.Option(help="Open the Dask dashboard on :8787.")] = False,
) -> None:
    """Run a grid of settings x replicates on Dask: a local cluster on 127.0.0.1, or an
    existing one. Records go to OUT/sweep.sqlite, every row tagged with its grid point."""
    from embevo.experiment.sweep import (
        Sweep,
        SweepError,
        SweepSpec,
        check_scheduler,
        is_study,
        load_study,
        parse_grid,
    )

    errors = (*USER_ERRORS, SweepError)
    if workers is not None and not 1 <= workers <= 256:
        fail(f"--workers must be 1..256, got {workers}")
    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "inproc://")):
        fail(f"--scheduler must be a Dask address such as tcp://127.0.0.1:8786, got "
             f"{scheduler!r}")
    try:
        if resume is not None:
            if experiment or grid or preset or replicates or out or force:
                fail("--resume takes only the folder (and --scheduler, --workers)")
            check_scheduler(scheduler)
            active = Sweep.resume(resume)
        else:
            if experiment is None:
                fail("give a preset, a config file or a study file (or --resume DIR)")
            if generations is not None and generations < 1:
                fail(f"--generations must be 1 or more, got {generations}")
            if replicates is not None and replicates < 1:
                fail(f"--replicates must be 1 or more, got {replicates}")
            if is_study(experiment):
                spec = load_study(Path(experiment))
            else:
                if replicates is None:
                    fail("--replicates is needed (or give a study file)")
                spec = SweepSpec(Path(experiment).stem if experiment.endswith(".toml")
                                 else experiment, (experiment,), (), replicates)
            extra_grid = tuple(parse_grid(g) for g in grid or [])
            spec = SweepSpec(spec.name, spec.presets + tuple(preset or []),
                             spec.grid + extra_grid, replicates or spec.replicates,
                             generations if generations is not None else spec.generations,
                             seed if seed is not None else spec.seed, spec.variants)
            target = Path(out) if out else Path("results") / f"sweep-{spec.name}"
            if out is not None and not out.strip():
                fail("--out must name a folder (got an empty string)")
            check_scheduler(scheduler)
            active = Sweep.start(spec, target, force=force)
    except errors as error:
        fail(str(error))
    carry_out_sweep(active, scheduler, workers, dashboard)


def carry_out_sweep(active, scheduler: str | None, workers: int | None,
                    dashboard: bool) -> None:
    """Run a sweep's missing tasks with progress; Ctrl-C keeps every finished task."""
    from embevo.experiment.sweep import SweepError, TaskDone, dask_client

    points, reps = len(active.points), active.spec.replicates
    log(f"sweep: {active.spec.name}, {points} grid point(s) x {reps} replicate(s)")
    log(f"cluster: {scheduler or 'local, 127.0.0.1'}")
    log(f"output: {active.out}")
    started = time.perf_counter()
    try:
        with dask_client(scheduler, workers, dashboard) as (client, count):
            log(f"workers: {count}")
            threads = None if scheduler else max(1, (os.cpu_count() or 1) // count)
            if not console.is_terminal:
                def line(done: TaskDone) -> None:
                    ids = done.task.replicates
                    log(f"done: point {done.task.point} ({done.label}) replicates "
                        f"{ids[0]}..{ids[-1]}  {done.replicates_done}/{done.replicates_total}"
                        f"  elapsed {time.perf_counter() - started:6.1f} s")

                active.run(client, count, threads, line)
            else:
                columns = (TextColumn("[bold]sweep"), BarColumn(), MofNCompleteColumn(),
                           TextColumn("replicates"), TimeElapsedColumn(),
                           TimeRemainingColumn())
                with Progress(*columns, console=console) as bar:
                    task = bar.add_task("sweep", total=points * reps,
                                        completed=points * reps - sum(
                                            len(t.replicates) for t in active.missing(count)))

                    def show(done: TaskDone) -> None:
                        bar.update(task, completed=done.replicates_done)

                    active.run(client, count, threads, show)
    except KeyboardInterrupt:
        active.close("interrupted")
        log(f"interrupted: every finished task is kept; continue with "
            f"`embevo sweep --resume {active.out}`")
        raise typer.Exit(130) from None
    except (SweepError, StoreError) as error:
        active.close("failed")
        fail(f"{error}; finished tasks are kept: `embevo sweep --resume {active.out}`")
    except BaseException:
        active.close("crashed")
        raise
    active.close()
    typer.echo(f"records: {active.store.path}")
    typer.echo(f"report: embevo report {active.out}")


def run_as_processes(config: Config, target: Path, broker: str | None, time_scale: float,
                     real_time: bool, force: bool, provenance: dict) -> None:
    """`embevo run --processes`: the same progress, provenance, figures and last lines as
    a run in one process; a run that falls short (fewer generations than asked, or every
    robot dead) says so and exits 1."""
    from embevo.experiment.processes import ProcessError, run_processes
    from embevo.radio.mqtt import Broker, BrokerError

    total = config.experiment.generations
    started = time.perf_counter()
    try:
        address = None if broker is None else Broker.parse(broker)
        with generation_progress(config.experiment.name, total, 0) as show:
            def progress(done: int, average: float, best: float) -> None:
                show(done, average, best, time.perf_counter() - started)

            result = run_processes(config, target, address, lockstep=not real_time,
                                   time_scale=time_scale, force=force,
                                   starting=lambda url: log(
                                       f"processes: {config.population.robots} robots, a "
                                       f"world and a monitor on {url}"),
                                   progress=progress, record=provenance)
    except KeyboardInterrupt:
        log(f"interrupted: the records keep every finished generation in {target}; a run "
            "of robot processes cannot be resumed (its robots keep their state to "
            "themselves): run it again with --force")
        raise typer.Exit(130) from None
    except (*USER_ERRORS, BrokerError, ProcessError) as error:
        fail(str(error))
    minutes = (time.perf_counter() - started) / 60
    log(f"{result.recorded} generations in {60 * minutes:.1f} s "
        f"({result.recorded / minutes:.1f} a minute)")
    store = Store.open_readonly(target / STORE_NAME)
    try:
        figures = draw_figures(store, target / "figures") if result.recorded else []
        from embevo.monitor.stats import behaviour_summary

        behaviour = behaviour_summary(store) if result.recorded else None
    except (OSError, StoreError) as error:
        fail(f"the run is recorded but its figures could not be written ({error}); "
             f"`embevo plot {target} --figures DIR` draws them elsewhere")
    finally:
        store.close()
    if behaviour:
        typer.echo(f"behaviour: {behaviour}")
    typer.echo(f"records: {target / STORE_NAME}")
    if figures:
        typer.echo(f"figures: {', '.join(str(p) for p in figures if p.suffix == '.png')}")
    if (problem := result.problem()) is not None:
        log(f"error: {problem}; the records keep what was recorded")
        raise typer.Exit(1)


def counted(n: int, thing: str) -> str:
    """'1 box', '3 boxes', '0 walls'."""
    plural = thing + ("es" if thing.endswith(("s", "x")) else "s")
    return f"{n} {thing if n == 1 else plural}"


def process_config(path: Path) -> Config:
    try:
        return load_config(str(path))
    except USER_ERRORS as error:
        fail(str(error))


@app.command()
def robot(
    robot_id: Annotated[int, typer.Option("--id", help="This robot's id (1..robots).", min=1)],
    broker: Annotated[str, typer.Option(help="The MQTT broker, mqtt://HOST:PORT.")],
    config: Annotated[Path, typer.Option(help="The run's config (OUT/config.toml).")],
    epoch: Annotated[float | None, typer.Option(
        help="The run's radio clock origin (wall time) [default: now].")] = None,
    time_scale: Annotated[float, typer.Option(help="Wall seconds per radio second.",
                                              min=0.01, max=100.0)] = 1.0,
    loss: Annotated[float | None, typer.Option(
        help="Share of received frames lost [default: the config's radio.loss].",
        min=0.0, max=1.0)] = None,
    corruption: Annotated[float | None, typer.Option(
        help="Share of received frames damaged [default: the config's radio.corruption].",
        min=0.0, max=1.0)] = None,
    real_time: Annotated[bool, typer.Option(
        help="The radio on the broker's shared topic in (scaled) real time, not on the "
             "world's air in lock-step (as the world process's --real-time).")] = False,
) -> None:
    """One robot of replicate 0 as its own process: its sensors and motors from the world
    process, its radio on the broker. (`embevo run --processes` starts each robot as
    `python -m embevo.robot.process --birth FILE`, which loads nothing but the robot's own
    code; this command is the same robot, born from the config.)"""
    from embevo.experiment.processes import robot_birth
    from embevo.radio.mqtt import Broker, BrokerError, LinkFaults
    from embevo.robot.process import live

    settings = process_config(config)
    if robot_id > settings.population.robots:
        fail(f"--id {robot_id}: the team has robots 1..{settings.population.robots}")
    faults = LinkFaults(settings.radio.loss if loss is None else loss,
                        settings.radio.corruption if corruption is None else corruption)
    try:
        live(robot_birth(settings, robot_id), Broker.parse(broker), epoch, time_scale, faults,
             lockstep=not real_time)
    except BrokerError as error:
        fail(str(error))


@app.command()
def world(
    broker: Annotated[str, typer.Option(help="The MQTT broker, mqtt://HOST:PORT.")],
    config: Annotated[Path, typer.Option(help="The run's config (OUT/config.toml).")],
    time_scale: Annotated[float, typer.Option(help="Wall seconds per simulated second.",
                                              min=0.01, max=100.0)] = 1.0,
    real_time: Annotated[bool, typer.Option(help="Working seasons in real time, not "
                                            "lock-step.")] = False,
) -> None:
    """The world process: the bodies of replicate 0, each robot served its own sensors."""
    from embevo.experiment.processes import ProcessError, WorldProcess
    from embevo.radio.mqtt import Broker, BrokerError

    settings = process_config(config)
    try:
        WorldProcess(settings, Broker.parse(broker), lockstep=not real_time,
                     time_scale=time_scale).run()
    except (BrokerError, ProcessError) as error:
        fail(str(error))


@app.command()
def monitor(
    broker: Annotated[str, typer.Option(help="The MQTT broker, mqtt://HOST:PORT.")],
    config: Annotated[Path, typer.Option(help="The run's config (OUT/config.toml).")],
    out: Annotated[Path, typer.Option(help="The run folder to write records.sqlite into.")],
    time_scale: Annotated[float, typer.Option(help="Wall seconds per radio second.",
                                              min=0.01, max=100.0)] = 1.0,
) -> None:
    """The monitor process: hears the radio and every robot's reports, writes the store."""
    from embevo.experiment.processes import MonitorProcess
    from embevo.radio.mqtt import Broker, BrokerError

    settings = process_config(config)
    try:
        MonitorProcess(settings, Broker.parse(broker), out, time_scale).run()
    except (BrokerError, StoreError) as error:
        fail(str(error))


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
            said = {"at": time.monotonic()}

            def drawn(done: int, total: int) -> None:
                if done == 0:  # the season is found and whole: say what is being drawn
                    log(f"animate: replicate {replicate}, generation {generation} of {out}, "
                        f"{total} frames at {speed:g} x real time")
                bar.update(task, completed=done + 1, total=total)
                now = time.monotonic()
                if not console.is_terminal and (done == 0 or done + 1 == total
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


def _fmt(stat: tuple[float, float, float] | None, digits: int = 0, scale: float = 1.0,
         sep: str = " ") -> str:
    if stat is None or stat[0] != stat[0]:
        return "-"
    median, q1, q3 = (x * scale for x in stat)
    return f"{median:.{digits}f}{sep}[{q1:.{digits}f}, {q3:.{digits}f}]"


@contextmanager
def subjects(outs: Sequence[Path]):
    """(name, records) of every run folder and of every grid point of every sweep folder
    in `outs`, opened read-only; damage is a one-line error."""
    from embevo.monitor.sweep_store import SWEEP_STORE_NAME, SweepStore

    opened, found = [], []
    try:
        for out in outs:
            if (out / SWEEP_STORE_NAME).exists():
                sweep = SweepStore.open_readonly(out / SWEEP_STORE_NAME)
                opened.append(sweep)
                found += [(p.label, sweep.view(p.point)) for p in sweep.points()]
            else:
                store = Store.open_readonly(out / STORE_NAME)
                opened.append(store)
                name = parse_config(store.meta()["config"],
                                    f"{store.path} (the stored config)").experiment.name
                found.append((name, store))
        yield found
    except (StoreError, ConfigError) as error:
        fail(str(error))
    finally:
        for store in opened:
            store.close()


def _pick(found: list[tuple[str, object]], outs: Sequence[Path], which: str):
    """A grid point (its index or label) or a run folder, among what `report` opened."""
    for i, (name, records) in enumerate(found):
        if which in (name, str(i), f"p{i}") or (Path(which) in outs and
                                                 records.path.parent == Path(which)):
            return name, records
    fail(f"--compare {which!r}: not a grid point or run given; choose from "
         + ", ".join(f"{i}: {name}" for i, (name, _) in enumerate(found)))


MEASURES = ("average", "best", "navigating", "joint %", "coverage %", "loops %", "m/min",
            "coll/min", "FF %")
"""The report's measures at each shown generation, in order."""


STATS = (("average", 1), ("best", 1), ("joint_coverage", 100), ("coverage", 100),
         ("loop_share", 100), ("metres_per_minute", 1), ("collisions_per_minute", 1),
         ("ff_share", 100))
CSV_MEASURES = ("navigating", *(f"{name}{'_percent' if scale == 100 else ''}_{part}"
                                for name, scale in STATS for part in ("median", "q1", "q3")))


def checkpoint_numbers(c) -> list[object]:
    """One shown generation's measures as numbers (median, q1, q3 each; percentages for
    shares), for CSV."""
    numbers: list[object] = [c.navigating]
    for name, scale in STATS:
        stat = getattr(c, name)
        numbers += ["", "", ""] if stat is None or stat[0] != stat[0] else [
            round(x * scale, 6) for x in stat]
    return numbers


def checkpoint_cells(c, replicates: int, sep: str = " ") -> list[str]:
    """One shown generation's measures, median and [IQR] joined by `sep`."""
    return [_fmt(c.average, sep=sep), _fmt(c.best, sep=sep), f"{c.navigating}/{replicates}",
            _fmt(c.joint_coverage, 0, 100, sep), _fmt(c.coverage, 1, 100, sep),
            _fmt(c.loop_share, 0, 100, sep), _fmt(c.metres_per_minute, 1, sep=sep),
            _fmt(c.collisions_per_minute, 1, sep=sep), _fmt(c.ff_share, 0, 100, sep)]


@app.command()
def report(
    outs: Annotated[list[Path], typer.Argument(help="Run or sweep folders.")],
    threshold: Annotated[float | None, typer.Option(
        help="Population average to reach [default: each run's goal, the chapter's 4500 "
             "for its rules].")] = None,
    markdown: Annotated[bool, typer.Option(help="Print Markdown tables.")] = False,
    csv: Annotated[bool, typer.Option(
        "--csv", help="Print the tables as CSV (one row per experiment and generation).")]
    = False,
    compare: Annotated[tuple[str, str] | None, typer.Option(
        help="Compare two grid points (index or label) or run folders.")] = None,
) -> None:
    """Statistics over each experiment's replicates (run folders, or every grid point of a
    sweep folder). First, at generations 1, 30, 60, 120 (those the run has) and always the
    last: median [IQR] of the population average and the best robot next to what the
    robots did and what an observer sees: in how many replicates the population navigates,
    the joint coverage, the median robot's coverage and loop share, metres and collisions
    a minute, and the share of time under FF. Then the first generation whose average
    reaches the threshold and the drops of the best robot by more than 100. Dead robots do
    not count. In a terminal each experiment is a table of its own, generations across;
    --markdown and --csv give one row per experiment and generation. With --compare A B:
    per measure, the difference of medians, its 95 % bootstrap interval and a
    Mann-Whitney p-value."""
    from embevo.monitor.stats import goal_of, summarise

    if markdown and csv:
        fail("give --markdown or --csv, not both")
    with subjects(outs) as found:
        if compare is not None:
            _compare(found, outs, compare, threshold, markdown)
            return
        summaries, goals = [], []
        for name, records in found:
            goal = threshold if threshold is not None else goal_of(records.config_data())
            try:
                summaries.append(summarise(name, records, goal))
            except ValueError as error:
                fail(str(error))
            goals.append(goal)
    totals = []
    for s, goal in zip(summaries, goals, strict=True):
        first, hits = s.first_reach
        totals.append([s.name, str(s.replicates), str(s.generations), f"{goal:.0f}",
                       f"{first:.0f} ({hits}/{s.replicates})" if first
                       else f"never (0/{s.replicates})", _fmt(s.drops),
                       f"{s.drops_per_100:.1f}"])
    total_headers = ["experiment", "reps", "gens", "goal", "first avg>=goal",
                     "best drops>100", "drops/100 gen"]
    if csv:  # one table: each shown generation, with its experiment's totals repeated
        print_csv(["experiment", "replicates", "generations", "goal", "first_reach",
                   "reached", "best_drops_median", "best_drops_q1", "best_drops_q3",
                   "drops_per_100", "generation", *CSV_MEASURES],
                  [[s.name, s.replicates, s.generations, goal, s.first_reach[0] or "",
                    s.first_reach[1], *s.drops, round(s.drops_per_100, 6), c.generation,
                    *checkpoint_numbers(c)]
                   for s, goal in zip(summaries, goals, strict=True) for c in s.checkpoints])
        return
    if markdown:
        rows = [[s.name, str(s.replicates), str(c.generation),
                 *checkpoint_cells(c, s.replicates)] for s in summaries for c in s.checkpoints]
        print_table(["experiment", "reps", "gen", *MEASURES], rows, True, "")
        typer.echo("")
        print_table(total_headers, totals, True, "")
        return
    out = Console(width=None if sys.stdout.isatty() else 100)
    for s in summaries:
        out.print(Text(f"{s.name}: {s.replicates} replicate(s), median [IQR]", style="bold"))
        table = Table("measure", *(f"gen {c.generation}" for c in s.checkpoints))
        cells = [checkpoint_cells(c, s.replicates, "\n") for c in s.checkpoints]
        for i, measure in enumerate(MEASURES):
            table.add_row(measure, *(Text(column[i]) for column in cells))
        out.print(table)
    out.print(Text("reaching the goal; instability", style="bold"))
    table = Table(*total_headers)
    for cells in totals:
        table.add_row(*map(Text, cells))
    for column in table.columns:
        column.overflow = "fold"
    out.print(table)


def print_csv(headers: list[str], rows: list[list[object]]) -> None:
    import csv as csv_module
    import io

    text = io.StringIO()
    writer = csv_module.writer(text, lineterminator="\n")
    writer.writerow(headers)
    writer.writerows(rows)
    typer.echo(text.getvalue(), nl=False)


def print_table(headers: list[str], rows: list[list[str]], markdown: bool, title: str) -> None:
    if markdown:
        typer.echo("| " + " | ".join(headers) + " |")
        typer.echo("|" + "---|" * len(headers))
        for cells in rows:
            typer.echo("| " + " | ".join(cells) + " |")
        return
    table = Table(*headers, title=title)
    for cells in rows:
        table.add_row(*map(Text, cells))
    for column in table.columns:
        column.overflow = "fold"
    Console(width=None if sys.stdout.isatty() else 100).print(table)


def _compare(found, outs, pair: tuple[str, str], threshold: float | None,
             markdown: bool) -> None:
    from embevo.monitor.compare import compare, replicate_measures
    from embevo.monitor.stats import goal_of

    (name_a, a), (name_b, b) = (_pick(found, outs, which) for which in pair)
    try:
        measures_a, measures_b = (
            replicate_measures(x, threshold if threshold is not None else
                               goal_of(x.config_data())) for x in (a, b))
    except ValueError as error:
        fail(str(error))
    rows, refusals = [], []
    for measure in measures_a:
        try:
            c = compare(measure, measures_a[measure], measures_b[measure])
        except ValueError as error:
            refusals.append(str(error))
            rows.append([measure, "-", "-", "-", "-", "-", "not enough values"])
            continue
        rows.append([c.measure, f"{c.median_a:.1f}", f"{c.median_b:.1f}", f"{c.difference:.1f}",
                     f"[{c.low:.1f}, {c.high:.1f}]", f"{c.p_value:.3g}", f"{c.n_a}/{c.n_b}"])
    if len(refusals) == len(rows):
        fail(refusals[0])
    typer.echo(f"A: {name_a}\nB: {name_b}")
    headers = ["measure", "median A", "median B", "A - B", "95 % bootstrap", "Mann-Whitney p",
               "reps A/B"]
    print_table(headers, rows, markdown, "A against B, one value per replicate")


@app.command()
def export(
    outs: Annotated[list[Path], typer.Argument(help="Run or sweep folders.")],
    format: Annotated[str, typer.Option("--format", help="csv or parquet.")] = "csv",
    to: Annotated[Path | None, typer.Option(
        help="The file to write [default: logbook.csv or .parquet in the first folder].")]
    = None,
    force: Annotated[bool, typer.Option(help="Overwrite the --to file if it exists.")] = False,
) -> None:
    """Write the per-generation logbook (grid point, replicate, generation; fitness average,
    std, min, max, best; mean distance and collisions per live robot) as CSV or Parquet.
    The logbook in the first folder is written anew each time; a --to file that exists is
    kept unless --force."""
    from embevo.monitor.logbook import grid_columns, logbook_rows, write_logbook

    if format not in ("csv", "parquet"):
        fail(f"--format must be csv or parquet, got {format!r}")
    if to is not None and to.exists() and not force:
        fail(f"{to} exists; use --force to overwrite it")
    target = to or outs[0] / f"logbook.{format}"
    with subjects(outs) as found:
        rows, settings = [], []
        for name, records in found:
            point = getattr(records, "point", None)
            setting = records.setting() if point is not None else ("", {})
            found_rows = list(logbook_rows(records, point, name))
            rows += found_rows
            settings += [setting] * len(found_rows)
    sweep = any(getattr(records, "point", None) is not None for _, records in found)
    extra, rows = grid_columns(rows, settings) if sweep else ((), rows)
    try:
        path = write_logbook(rows, target, format, extra)
    except OSError as error:
        fail(f"cannot write {target} ({error.strerror or error}); give --to FILE")
    typer.echo(str(path))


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
    width = max(map(len, presets), default=0)
    for name in presets:
        try:
            config = load_config(name)
        except ConfigError as error:
            typer.echo(f"{name:{width}s} (broken: {error})")
            continue
        typer.echo(f"{name:{width}s} {config.experiment.description}")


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
        parts = [counted(len(layout.walls), "wall"), counted(len(layout.boxes), "box"),
                 counted(len(layout.cylinders), "cylinder")]
        typer.echo(f"{name:12s} {arena.width:g} x {arena.height:g} m, {', '.join(parts)}")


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
