"""The tables of docs/baselines.md, from the baselines study's sweep.

Run:
    .venv/bin/embevo sweep studies/baselines.toml --out results/sweep-baselines
    .venv/bin/python studies/analyse_baselines.py results/sweep-baselines
    .venv/bin/python studies/analyse_baselines.py results/sweep-baselines \
        --figure docs/figures/baselines.png
Prints, as Markdown: per method, the robot-minutes of evaluation (and the robots' own
simulated hours, mating seasons or the host's uploads included) until the population
first navigates, the share of replicates that get there within each budget, and
fitness and behaviour at equal budgets; each central method against Experiment 3 with the
difference of medians, its 95 % bootstrap interval and the Mann-Whitney p-value
(`monitor.compare`, as `embevo report --compare` gives them). With --figure, draws
per method the share of replicates navigating and the median population average against
robot-minutes of evaluation (in bins of 60 robot-minutes, ten generations of six
robots or one of sixty).
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

from embevo.cli.reporting import print_table
from embevo.monitor.budget import generations_within, robot_minutes, robots_clock
from embevo.monitor.compare import compare
from embevo.monitor.navigation import first_navigating, navigation
from embevo.monitor.report_rows import median_iqr as median_iqr_text
from embevo.monitor.stats import curves, median_iqr
from embevo.monitor.sweep_store import SWEEP_STORE_NAME, SweepStore

SHARES = (0.25, 0.5, 1.0)
"""The budgets compared, as shares of the largest every method spent (for the study's
2,880 robot-minutes: Experiment 3's own 720, 1,440 and 2,880)."""
EMBEDDED = "exp3"


def fmt(values: list[float], digits: int = 0, scale: float = 1.0) -> str:
    """Median [IQR] of the finite values, as `embevo report` writes it."""
    return median_iqr_text(median_iqr(values), digits, scale)


def method_measures(view, budgets: tuple[int, ...]) -> dict[str, list[float]]:
    """Per replicate of one grid point: when it first navigates within the largest
    budget (robot-minutes, robots' hours; NaN if never), and at every budget its fitness
    and behaviour."""
    config = view.config_data()
    reps, seen = curves(view), navigation(view)
    out: dict[str, list[float]] = {"minutes": [], "hours": []}
    last = max(budgets)
    for b, r, n in zip(view.replicates(), reps, seen, strict=True):
        first = first_navigating(n.navigates[:generations_within(config, last)])
        clock = robots_clock(config, view.per_season(b, "mating_seconds"))
        out["minutes"].append(np.nan if first is None else robot_minutes(config, first))
        out["hours"].append(np.nan if first is None else clock[first - 1] / 3600)
        for budget in budgets:
            k = generations_within(config, budget)
            for key, value in (("average", r.average[k - 1]), ("best", r.best[k - 1]),
                               ("navigates", float(n.navigates[k - 1])),
                               ("navigated", float(n.navigates[:k].any())),
                               ("navigating share", float(n.navigates[:k].mean())),
                               ("joint", n.joint_coverage[k - 1]),
                               ("coverage", n.coverage[k - 1]), ("loops", n.loop_share[k - 1]),
                               ("m/min", n.metres_per_minute[k - 1]),
                               ("coll/min", n.collisions_per_minute[k - 1]),
                               ("hours", clock[k - 1] / 3600)):
                out.setdefault(f"{key}@{budget}", []).append(float(value))
    out["censored minutes"] = [m if m == m else last + robot_minutes(config, 1)
                               for m in out["minutes"]]
    return out


BIN = 60
"""Robot-minutes per point of the figure."""


def binned(config: dict, per_generation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(robot-minutes at each bin's end, the mean of a (replicates, generations) array
    over the generations of each bin and the replicates)."""
    per_bin = max(1, generations_within(config, BIN))
    bins = per_generation.shape[1] // per_bin
    means = per_generation[:, :bins * per_bin].reshape(len(per_generation), bins, per_bin)
    ends = np.array([robot_minutes(config, (k + 1) * per_bin) for k in range(bins)])
    return ends, means.mean(axis=2)


def draw(views: dict, path: Path) -> None:
    """The figure of the module docstring, as a PNG at `path`."""
    from embevo.monitor.plots import new_figure

    figure = new_figure(10, 3.8)
    share, average = figure.subplots(1, 2)
    for name, view in views.items():
        config = view.config_data()
        verdicts = np.array([n.navigates for n in navigation(view)], dtype=float)
        averages = np.array([r.average for r in curves(view)])
        x, y = binned(config, verdicts)
        share.plot(x, 100 * y.mean(axis=0), label=name, lw=1.2)
        x, y = binned(config, averages)
        average.plot(x, np.median(y, axis=0), label=name, lw=1.2)
    share.set(xlabel="robot-minutes of evaluation", ylabel="replicates navigating (%)",
              title="the observer's verdict")
    average.set(xlabel="robot-minutes of evaluation", ylabel="population average",
                title="fitness (median replicate)")
    for axes in (share, average):
        axes.grid(alpha=0.3)
    average.legend(fontsize=7, loc="lower right")
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, bbox_inches="tight")


def table(headers: list[str], rows: list[list[str]]) -> None:
    """A Markdown table, then a blank line."""
    print_table(headers, rows, True, "")
    print()


def versus(measure: str, a: list[float], b: list[float]) -> str:
    try:
        c = compare(measure, a, b)
    except ValueError:
        return "-"
    return f"{c.difference:+.1f} [{c.low:+.1f}, {c.high:+.1f}], p = {c.p_value:.2g}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path)
    parser.add_argument("--figure", type=Path, help="Also draw the figure into this PNG.")
    arguments = parser.parse_args()
    folder = arguments.sweep
    sweep = SweepStore.open_readonly(folder / SWEEP_STORE_NAME)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            views = {p.label.split(" [")[0]: sweep.view(p.point) for p in sweep.points()}
            spent = min(robot_minutes(v.config_data(), v.config_data()["experiment"][
                "generations"]) for v in views.values())
            budgets = tuple(round(share * spent) for share in SHARES)
            methods = {name: method_measures(v, budgets) for name, v in views.items()}
            if arguments.figure:
                draw(views, arguments.figure)
    finally:
        sweep.close()
    embedded = methods[EMBEDDED]
    replicates = len(embedded["minutes"])
    print(f"{replicates} replicates per method; median [IQR]; A - B against {EMBEDDED}: "
          "difference of medians [95 % bootstrap], Mann-Whitney p\n")
    rows = []
    for name, m in methods.items():
        reached = " / ".join(f"{int(sum(m[f'navigated@{b}']))}" for b in budgets)
        rows.append([name, reached, fmt(m["minutes"]), fmt(m["hours"], 1),
                     "" if name == EMBEDDED else versus(
                         "robot-minutes", m["censored minutes"], embedded["censored minutes"])])
    table(["method", f"navigated within {' / '.join(map(str, budgets))} robot-min (of "
           f"{replicates})", "robot-minutes to first navigating", "robots' hours to it",
           f"robot-minutes - {EMBEDDED} (never = past the budget)"], rows)
    for budget in budgets:
        rows = []
        for name, m in methods.items():
            at = {k.split("@")[0]: v for k, v in m.items() if k.endswith(f"@{budget}")}
            rows.append([name, fmt(at["average"]), fmt(at["best"]),
                         f"{int(sum(at['navigates']))}/{replicates}",
                         fmt(at["navigating share"], 0, 100), fmt(at["joint"], 0, 100),
                         fmt(at["coverage"], 1, 100), fmt(at["loops"], 0, 100),
                         fmt(at["m/min"], 1), fmt(at["coll/min"], 1), fmt(at["hours"], 1),
                         "" if name == EMBEDDED else versus(
                             "average", at["average"], embedded[f"average@{budget}"])])
        print(f"At {budget} robot-minutes of evaluation:\n")
        table(["method", "average", "best", "navigating", "generations navigating %",
               "joint %", "coverage %", "loops %", "m/min", "coll/min", "robots' hours",
               f"average - {EMBEDDED}"], rows)


if __name__ == "__main__":
    main()
