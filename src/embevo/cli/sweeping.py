"""`embevo sweep`: a grid of settings x replicates on Dask, resumable."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Annotated

import typer

from embevo.cli.common import USER_ERRORS, fail, log
from embevo.cli.progress import counter
from embevo.monitor.store import StoreError


def sweep(
    experiment: Annotated[str | None, typer.Argument(
        help="A preset, a config file, or a study file ([sweep] and [grid]).")] = None,
    replicates: Annotated[int | None, typer.Option(
        help="Replicates of every grid point [default: the study file's]; with --resume, "
             "more than the sweep has adds the new replicates to it.")]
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
    from embevo.experiment.study import SweepError, command_line_study
    from embevo.experiment.sweep import Sweep, check_scheduler

    if workers is not None and not 1 <= workers <= 256:
        fail(f"--workers must be 1..256, got {workers}")
    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "inproc://")):
        fail(f"--scheduler must be a Dask address such as tcp://127.0.0.1:8786, got "
             f"{scheduler!r}")
    try:
        if resume is not None:
            if experiment or grid or preset or out or force:
                fail("--resume takes only the folder (and --replicates, --scheduler, "
                     "--workers)")
            check_scheduler(scheduler)
            active = Sweep.resume(resume, replicates)
        else:
            spec = command_line_study(experiment, replicates, grid or [], preset or [],
                                      generations, seed)
            if out is not None and not out.strip():
                fail("--out must name a folder (got an empty string)")
            target = Path(out) if out else Path("results") / f"sweep-{spec.name}"
            check_scheduler(scheduler)
            active = Sweep.start(spec, target, force=force)
    except (*USER_ERRORS, SweepError) as error:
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
            total = points * reps
            left = sum(len(t.replicates) for t in active.missing(count))
            with counter("sweep", total, total - left, "replicates") as show:
                def done(task: TaskDone) -> None:
                    ids = task.task.replicates
                    show(task.replicates_done,
                         f"done: point {task.task.point} ({task.label}) replicates "
                         f"{ids[0]}..{ids[-1]}  {task.replicates_done}/{task.replicates_total}"
                         f"  elapsed {time.perf_counter() - started:6.1f} s")

                active.run(client, count, threads, done)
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
