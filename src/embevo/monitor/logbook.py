"""The per-generation logbook of a run or a sweep: the table a user loads into pandas.

One row per (grid point, replicate, generation): the population's fitness average, std,
min, max and best (the best robot's fitness, the figures' BestRob); the mean distance (m),
collisions, coverage and loop share per live robot in that working season; the joint
coverage of the population; and the observer's verdict, whether the population navigates
(1 or 0; `monitor.navigation`). Dead robots count nowhere. A sweep's rows end with the
grid point's preset and each config field the grid set, as columns of their own.
"""

from __future__ import annotations

import csv
import json
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from embevo.monitor.navigation import replicate_navigation

COLUMNS = ("point", "label", "replicate", "generation", "robots", "average", "std", "min",
           "max", "best", "distance", "collisions", "coverage", "loop_share", "joint_coverage",
           "navigates")
MEANS = ("distance", "collisions", "coverage", "loop_share")
"""The per-robot measures the logbook gives as means over live robots."""


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def logbook_rows(store, point: int | None = None, label: str = "") -> Iterator[tuple]:
    """The logbook rows of a run store or of one grid point's view."""
    for b in store.replicates():
        fitness = store.per_robot(b, "fitness")
        means = [store.per_robot(b, column) for column in MEANS]
        seen = replicate_navigation(store, b)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            for g in range(len(fitness)):
                live = np.isfinite(fitness[g])
                f = fitness[g][live]
                yield (point, label, b, g + 1, int(live.sum()),
                       *(float(x) if len(f) else None for x in
                         (f.mean(), f.std(), f.min(), f.max(), f.max())),
                       *(_finite(np.nanmean(m[g])) if len(f) else None for m in means),
                       _finite(seen.joint_coverage[g]), int(seen.navigates[g]))


def grid_columns(rows: list[tuple], settings: list[tuple[str, dict[str, object]]]
                 ) -> tuple[tuple[str, ...], list[tuple]]:
    """The grid's own columns (`preset`, then each config field a grid point set, by its
    dotted path) and the rows with them appended; `settings[i]` is row i's grid point's
    (preset, fields). A run's rows get empty values."""
    paths = sorted({path for _, fields in settings for path in fields})
    extra = ("preset", *paths)
    if extra[1:] and set(extra) & set(COLUMNS):
        raise ValueError(f"a grid path is named like a logbook column: {extra}")
    return extra, [(*row, preset, *(cell(fields.get(p)) for p in paths))
                   for row, (preset, fields) in zip(rows, settings, strict=True)]


def cell(value: object) -> object:
    """A grid value as a logbook cell: a list or table as its JSON text."""
    return json.dumps(value) if isinstance(value, list | dict) else value


def write_logbook(rows: list[tuple], path: Path, form: str,
                  extra: tuple[str, ...] = ()) -> Path:
    """Write `rows` as CSV or Parquet at `path` (`extra`: the grid's columns at the end)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    names = (*COLUMNS, *extra)
    if form == "csv":
        with path.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(names)
            writer.writerows(rows)
        return path
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = list(zip(*rows, strict=True)) if rows else [[] for _ in names]
    types = [pa.int64(), pa.string(), pa.int64(), pa.int64(), pa.int64(), *[pa.float64()] * 10,
             pa.int64()]
    table = pa.table({name: pa.array(list(values), type=kind)
                      for name, values, kind in zip(COLUMNS, columns, types, strict=False)}
                     | {name: pa.array([None if v is None else str(v) for v in values],
                                       type=pa.string())
                        for name, values in zip(extra, columns[len(COLUMNS):], strict=True)})
    pq.write_table(table, path)
    return path
