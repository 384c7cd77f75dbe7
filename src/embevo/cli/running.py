"""`embevo run` and `embevo resume`: an experiment driven to its end in one process (or
as robot processes with --processes), its figures drawn, what the robots did said."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Annotated

import typer

from embevo._numba_cache import season_compiled
from embevo.cli.common import (
    USER_ERRORS,
    draw_figures,
    fail,
    log,
    open_dashboard,
    output_folder,
    override,
)
from embevo.cli.progress import generation_progress
from embevo.experiment import runfolder
from embevo.experiment.config import (
    Config,
    load_config,
    preset_files,
)
from embevo.experiment.runner import Run
from embevo.experiment.runs import resume_run, start_run
from embevo.monitor.dashboard import HOST as DASHBOARD_HOST
from embevo.monitor.dashboard import PORT as DASHBOARD_PORT
from embevo.monitor.store import STORE_NAME, Store, StoreError, StoreGone
from embevo.radio.birth import CONTROLLERS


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
    controller: Annotated[str, typer.Option(
        help="With --processes: what each robot decides with, embevo's network (python) or "
             "its exported C compiled for this host by gcc, rebuilt after every mating "
             "season (c).")] = "python",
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
        if controller != "python" and not processes:
            fail("--controller is for robot processes: give --processes as well")
        if processes:
            run_as_processes(config, target, broker, time_scale, real_time, force, provenance,
                             controller)
            return
        active = start_run(config, target, force=force, provenance=provenance)
    except USER_ERRORS as error:
        fail(str(error))
    say_start(experiment, config, target)
    if dashboard:
        carry_out_watched(active, host, port)
    else:
        carry_out(active)


def say_start(experiment: str, config: Config, target: Path) -> None:
    """What is run, from what seed, into which folder (and that a first run compiles)."""
    kind = "preset" if experiment in preset_files() else "config"
    log(f"{kind}: {experiment}")
    log(f"seed: {config.experiment.seed}")
    log(f"replicates: {config.experiment.replicates}")
    log(f"output: {target}")
    if not season_compiled(dict(os.environ)):
        log("compiling the world's kernels: the first run of this embevo install takes "
            "10 to 20 s more (numba caches them)")


def carry_out_watched(active: Run, host: str, port: int) -> None:
    """`carry_out` with the dashboard serving the run as it grows, and after it until
    Ctrl-C."""
    target = active.out
    server = open_dashboard(target, host, port, active).start()
    log(f"dashboard: {server.url}")
    carry_out(active)
    try:  # entered before the line that invites Ctrl-C, which may come at once
        log(f"dashboard: {server.url} shows the finished run; Ctrl-C stops it")
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        server.stop()


def resume(out: Annotated[Path, typer.Argument(help="The folder of a run.")]) -> None:
    """Continue a killed or unfinished run exactly where its records end."""
    try:
        active = resume_run(out)
    except USER_ERRORS as error:
        fail(str(error))
    total = active.config.experiment.generations
    if active.finished:
        log(f"{out}: all {total} generations are done")
    else:
        log(f"resuming {out} at generation {active.generation + 1} of {total}")
    carry_out(active)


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


def run_as_processes(config: Config, target: Path, broker: str | None, time_scale: float,
                     real_time: bool, force: bool, provenance: dict,
                     controller: str = "python") -> None:
    """`embevo run --processes`: the same progress, provenance, figures and last lines as
    a run in one process; a run that falls short (fewer generations than asked, or every
    robot dead) says so and exits 1."""
    from embevo.experiment.processes import ProcessError
    from embevo.experiment.processes.launcher import run_processes
    from embevo.radio.link import Broker, BrokerError

    if controller not in CONTROLLERS:
        fail(f"--controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    if config.central is not None:
        fail("--processes: a central baseline ([central]) is evolved by a host, not by "
             "robots of their own; run it without --processes")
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
                                   progress=progress, record=provenance,
                                   controller=controller)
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
