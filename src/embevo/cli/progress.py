"""How long work shows its progress: a bar on a terminal, log lines elsewhere."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from embevo.cli import common
from embevo.cli.common import log

LOG_EVERY = 10
"""Generations between log lines when standard error is not a terminal."""


@contextmanager
def counter(name: str, total: int, done: int, shown: str = "",
            waiting: dict[str, str] | None = None) -> Iterator[Callable[..., None]]:
    """A way to show work done out of `total`: `show(done, line, **fields)` moves a bar on
    a terminal (`shown` formats the fields, `waiting` is what they show before the first
    update), and elsewhere logs `line` when it is given."""
    if not common.console.is_terminal:
        def say(done: int, line: str | None = None, **fields: str) -> None:
            if line:
                log(line)

        yield say
        return
    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn(shown), TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=common.console) as bar:
        task = bar.add_task(name, total=total, completed=done, **(waiting or {}))

        def show(done: int, line: str | None = None, **fields: str) -> None:
            bar.update(task, completed=done, **fields)

        yield show


@contextmanager
def generation_progress(name: str, total: int, done: int
                        ) -> Iterator[Callable[[int, float, float, float], None]]:
    """A way to show generations done (count, average and best fitness of the last one,
    seconds elapsed): a bar on a terminal, a log line every `LOG_EVERY` generations
    elsewhere. The bar shows no fitness until the first generation ends."""
    waiting = "      -"
    with counter(name, total, done, "avg {task.fields[average]}  best {task.fields[best]}",
                 {"average": waiting, "best": waiting}) as update:
        def show(done: int, average: float, best: float, elapsed: float) -> None:
            line = (f"generation {done}/{total}  average {average:7.1f}  "
                    f"best {best:7.1f}  elapsed {elapsed:6.1f} s"
                    if done % LOG_EVERY == 0 or done == total else None)
            update(done, line, average=f"{average:7.1f}", best=f"{best:7.1f}")

        yield show
