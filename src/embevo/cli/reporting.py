"""`embevo report` and `embevo export`: statistics over replicates, comparisons of two
experiments, and the per-generation logbook, from run and sweep folders."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

from embevo.cli.common import fail
from embevo.experiment.config import (
    ConfigError,
    parse_config,
)
from embevo.monitor.report_rows import (
    CSV_MEASURES,
    CSV_TOTAL_HEADERS,
    MEASURES,
    TOTAL_HEADERS,
    checkpoint_cells,
    csv_rows,
    total_cells,
)
from embevo.monitor.store import STORE_NAME, Store, StoreError


@contextmanager
def subjects(outs: Sequence[Path]):
    """(name, records) of every run folder and of every grid point of every sweep folder
    in `outs`, opened read-only, each read as one snapshot (a run in progress adds
    generations meanwhile); damage is a one-line error."""
    from embevo.monitor.sweep_store import SWEEP_STORE_NAME, SweepStore

    opened, found = [], []
    try:
        with ExitStack() as snapshots:
            for out in outs:
                if (out / SWEEP_STORE_NAME).exists():
                    sweep = SweepStore.open_readonly(out / SWEEP_STORE_NAME)
                    opened.append(sweep)
                    snapshots.enter_context(sweep.snapshot())
                    found += [(p.label, sweep.view(p.point)) for p in sweep.points()]
                    continue
                store = Store.open_readonly(out / STORE_NAME)
                opened.append(store)
                snapshots.enter_context(store.snapshot())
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
    totals = [total_cells(s, goal) for s, goal in zip(summaries, goals, strict=True)]
    if csv:  # one table: each shown generation, with its experiment's totals repeated
        print_csv([*CSV_TOTAL_HEADERS, "generation", *CSV_MEASURES], csv_rows(summaries, goals))
        return
    if markdown:
        rows = [[s.name, str(s.replicates), str(c.generation),
                 *checkpoint_cells(c, s.replicates)] for s in summaries for c in s.checkpoints]
        print_table(["experiment", "reps", "gen", *MEASURES], rows, True, "")
        typer.echo("")
        print_table(list(TOTAL_HEADERS), totals, True, "")
        return
    print_report(summaries, totals)


def print_report(summaries: list, totals: list[list[str]]) -> None:
    """The report in a terminal: a table per experiment, generations across, then the
    totals."""
    out = Console(width=None if sys.stdout.isatty() else 100)
    for s in summaries:
        out.print(Text(f"{s.name}: {s.replicates} replicate(s), median [IQR]", style="bold"))
        table = Table("measure", *(f"gen {c.generation}" for c in s.checkpoints))
        cells = [checkpoint_cells(c, s.replicates, "\n") for c in s.checkpoints]
        for i, measure in enumerate(MEASURES):
            table.add_row(measure, *(Text(column[i]) for column in cells))
        out.print(table)
    out.print(Text("reaching the goal; instability", style="bold"))
    table = Table(*TOTAL_HEADERS)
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
