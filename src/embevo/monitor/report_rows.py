"""The rows of `embevo report`: each shown generation's measures as text cells (median
[IQR]) or as numbers (CSV), and each experiment's totals, in the order of their
headers here."""

from __future__ import annotations

from embevo.monitor.stats import Checkpoint, ExperimentSummary


def median_iqr(stat: tuple[float, float, float] | None, digits: int = 0, scale: float = 1.0,
               sep: str = " ") -> str:
    """A (median, q1, q3) as "median [q1, q3]", "-" when there is none."""
    if stat is None or stat[0] != stat[0]:
        return "-"
    median, q1, q3 = (x * scale for x in stat)
    return f"{median:.{digits}f}{sep}[{q1:.{digits}f}, {q3:.{digits}f}]"

MEASURES = ("average", "best", "navigating", "joint %", "coverage %", "loops %", "m/min",
            "coll/min", "FF %")
"""The report's measures at each shown generation, in order."""

STATS = (("average", 1), ("best", 1), ("joint_coverage", 100), ("coverage", 100),
         ("loop_share", 100), ("metres_per_minute", 1), ("collisions_per_minute", 1),
         ("ff_share", 100))

CSV_MEASURES = ("navigating", *(f"{name}{'_percent' if scale == 100 else ''}_{part}"
                                for name, scale in STATS for part in ("median", "q1", "q3")))


def checkpoint_numbers(c: Checkpoint) -> list[object]:
    """One shown generation's measures as numbers (median, q1, q3 each; percentages for
    shares), for CSV."""
    numbers: list[object] = [c.navigating]
    for name, scale in STATS:
        stat = getattr(c, name)
        numbers += ["", "", ""] if stat is None or stat[0] != stat[0] else [
            round(x * scale, 6) for x in stat]
    return numbers


def checkpoint_cells(c: Checkpoint, replicates: int, sep: str = " ") -> list[str]:
    """One shown generation's measures, median and [IQR] joined by `sep`."""
    return [median_iqr(c.average, sep=sep), median_iqr(c.best, sep=sep),
            f"{c.navigating}/{replicates}", median_iqr(c.joint_coverage, 0, 100, sep),
            median_iqr(c.coverage, 1, 100, sep), median_iqr(c.loop_share, 0, 100, sep),
            median_iqr(c.metres_per_minute, 1, sep=sep),
            median_iqr(c.collisions_per_minute, 1, sep=sep),
            median_iqr(c.ff_share, 0, 100, sep)]


TOTAL_HEADERS = ("experiment", "reps", "gens", "goal", "first avg>=goal", "best drops>100",
                 "drops/100 gen")
CSV_TOTAL_HEADERS = ("experiment", "replicates", "generations", "goal", "first_reach",
                     "reached", "best_drops_median", "best_drops_q1", "best_drops_q3",
                     "drops_per_100")


def total_cells(s: ExperimentSummary, goal: float) -> list[str]:
    """An experiment's totals: when its average first reached the goal, and the drops of
    its best robot."""
    first, hits = s.first_reach
    return [s.name, str(s.replicates), str(s.generations), f"{goal:.0f}",
            f"{first:.0f} ({hits}/{s.replicates})" if first else f"never (0/{s.replicates})",
            median_iqr(s.drops), f"{s.drops_per_100:.1f}"]


def csv_rows(summaries: list[ExperimentSummary], goals: list[float]) -> list[list[object]]:
    """One row per experiment and shown generation, its experiment's totals repeated."""
    return [[s.name, s.replicates, s.generations, goal, s.first_reach[0] or "",
             s.first_reach[1], *s.drops, round(s.drops_per_100, 6), c.generation,
             *checkpoint_numbers(c)]
            for s, goal in zip(summaries, goals, strict=True) for c in s.checkpoints]
