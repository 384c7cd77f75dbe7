"""The numbers and figures of docs/reproduction.md, from the reproduction study's sweep.

Run:
    .venv/bin/embevo sweep studies/reproduction.toml --out results/sweep-reproduction
    .venv/bin/python studies/analyse_reproduction.py results/sweep-reproduction
Prints the document's tables as Markdown (fitness next to what the robots did and the
navigation verdict). With --figures DIR and --figure LABEL (repeatable), writes the
fitness and behaviour figures of those grid points (small PNGs), from this sweep or any
other.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

from embevo.monitor.compare import compare
from embevo.monitor.navigation import criteria_met, navigation, thresholds_of
from embevo.monitor.plots import average_best_plot, behaviour_plot
from embevo.monitor.stats import (
    behaviour,
    best_drops,
    curves,
    first_reaching,
    goal_of,
    median_iqr,
)
from embevo.monitor.sweep_store import SWEEP_STORE_NAME, SweepStore


def fmt(stat: tuple[float, float, float], digits: int = 0) -> str:
    median, q1, q3 = stat
    if median != median:
        return "-"
    return f"{median:.{digits}f} [{q1:.{digits}f}, {q3:.{digits}f}]"


def percent(values: list[float]) -> tuple[float, float, float]:
    return median_iqr([100 * v for v in values])


def point_measures(view) -> dict:
    """Per replicate of one grid point, every measure the document uses."""
    reps, acts, seen = curves(view), behaviour(view), navigation(view)
    length = min(len(r.average) for r in reps)
    goal = goal_of(view.config_data())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return {
            "avg@120": [r.average[length - 1] for r in reps],
            "best@120": [r.best[length - 1] for r in reps],
            "first": [first_reaching(r.average[:length], goal) for r in reps],
            "nav@35": [bool(n.navigates[34]) for n in seen],
            "nav@120": [bool(n.navigates[length - 1]) for n in seen],
            "cover@120": [n.coverage[length - 1] for n in seen],
            "joint@120": [n.joint_coverage[length - 1] for n in seen],
            "loops@120": [n.loop_share[length - 1] for n in seen],
            "dist@1": [a.distance_per_minute[0] for a in acts],
            "dist@120": [a.distance_per_minute[length - 1] for a in acts],
            "coll@1": [a.collisions_per_minute[0] for a in acts],
            "coll@35": [a.collisions_per_minute[34] for a in acts],
            "coll@120": [a.collisions_per_minute[length - 1] for a in acts],
            "ff@120": [a.ff_share[length - 1] for a in acts],
            "best drops": [best_drops(r.best[:length]) for r in reps],
            "average drops": [best_drops(r.average[:length]) for r in reps],
            "avg@1": [r.average[0] for r in reps],
            "low 2-20": [float(np.min(r.average[1:20])) for r in reps],
            "low at": [int(np.argmin(r.average[1:20])) + 2 for r in reps],
            "avg@30": [r.average[29] for r in reps],
        }


def verdict_breakdown(view) -> list[int]:
    """At the last generation: how many replicates meet each of the verdict's five
    criteria, all of them, and in how many the population navigates in some generation."""
    seen, limits = navigation(view), thresholds_of(view.config_data())
    g = min(len(n.navigates) for n in seen) - 1
    met = [criteria_met(n, limits) for n in seen]
    return [*(sum(bool(m[name][g]) for m in met) for name in met[0]),
            sum(bool(n.navigates[g]) for n in seen),
            sum(bool(n.navigates.any()) for n in seen)]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("sweep", type=Path)
    parser.add_argument("--figures", type=Path, default=None)
    parser.add_argument("--figure", action="append", default=[], metavar="LABEL",
                        help="a grid point whose figures to write (repeatable)")
    args = parser.parse_args()
    store = SweepStore.open_readonly(args.sweep / SWEEP_STORE_NAME)
    points = store.points()
    measures = {p.label: point_measures(store.view(p.point)) for p in points}

    print("### Every reading at a glance (median [IQR] over 30 replicates)\n")
    print("| experiment [reading] | avg@120 | reached 4500 (first gen) | navigating@120 "
          "| joint %@120 | coverage %@120 | loops %@120 | m/min@1 | m/min@120 "
          "| coll/min@1 | coll/min@120 | FF share@120 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for label, m in measures.items():
        hits = [f for f in m["first"] if f is not None]
        n = len(m["first"])
        reach = f"{len(hits)}/{n} ({np.median(hits):.0f})" if hits else f"0/{n}"
        print(f"| {label} | {fmt(median_iqr(m['avg@120']))} | {reach} | "
              f"{sum(m['nav@120'])}/{n} | {fmt(percent(m['joint@120']))} | "
              f"{fmt(percent(m['cover@120']), 1)} | {fmt(percent(m['loops@120']))} | "
              f"{fmt(median_iqr(m['dist@1']), 1)} | {fmt(median_iqr(m['dist@120']), 1)} | "
              f"{fmt(median_iqr(m['coll@1']), 1)} | {fmt(median_iqr(m['coll@120']), 1)} | "
              f"{fmt(median_iqr([100 * x for x in m['ff@120']]))} % |")

    print("\n### The verdict, criterion by criterion (replicates meeting each at 120)\n")
    print("| experiment [reading] | joint coverage | coverage | loop share | collisions | "
          "speed | all: navigating@120 | navigating in some generation |")
    print("|---|---|---|---|---|---|---|---|")
    for p in points:
        view = store.view(p.point)
        n = len(view.replicates())
        print(f"| {p.label} | " + " | ".join(f"{int(k)}/{n}" for k in verdict_breakdown(view))
              + " |")

    print("\n### Experiment 1: collisions a minute at generation 35; instability\n")
    print("| reading | coll/min@35 | navigating@35 | best drops > 100 in 120 gen | "
          "average drops > 100 |")
    print("|---|---|---|---|---|")
    for label, m in measures.items():
        if label.startswith("exp1 "):
            print(f"| {label} | {fmt(median_iqr(m['coll@35']), 2)} | "
                  f"{sum(m['nav@35'])}/{len(m['nav@35'])} | "
                  f"{fmt(median_iqr(m['best drops']))} | {fmt(median_iqr(m['average drops']))} |")

    print("\n### Experiment 1, hand-designed init: lost, then recovered?\n")
    print("| reading | avg@1 | lowest avg in gen 2-20 | at gen | avg@30 | avg@120 | "
          "coll/min@1 |")
    print("|---|---|---|---|---|---|---|")
    for label, m in measures.items():
        if label.startswith("exp1-hand"):
            print(f"| {label} | {fmt(median_iqr(m['avg@1']))} | {fmt(median_iqr(m['low 2-20']))} "
                  f"| {fmt(median_iqr(m['low at']))} | {fmt(median_iqr(m['avg@30']))} | "
                  f"{fmt(median_iqr(m['avg@120']))} | {fmt(median_iqr(m['coll@1']), 2)} |")

    print("\n### Experiment 2 against Experiment 1: drops of the best robot (> 100)\n")
    print("| reading | exp1 median | exp2 median | exp1 - exp2 [95 % bootstrap] | "
          "Mann-Whitney p |")
    print("|---|---|---|---|---|")
    readings = sorted({label.split("[")[1].rstrip("]") for label in measures if "[" in label},
                      key=lambda r: [p.label for p in points].index(f"exp1 [{r}]")
                      if f"exp1 [{r}]" in measures else 99)
    for reading in readings:
        a, b = measures.get(f"exp1 [{reading}]"), measures.get(f"exp2 [{reading}]")
        if a is None or b is None:
            continue
        c = compare("best drops", a["best drops"], b["best drops"])
        print(f"| {reading} | {c.median_a:.0f} | {c.median_b:.0f} | {c.difference:.0f} "
              f"[{c.low:.0f}, {c.high:.0f}] | {c.p_value:.3g} |")

    if args.figures:
        args.figures.mkdir(parents=True, exist_ok=True)
        for p in points:
            if p.label in args.figure:
                stem = p.label.replace(" [", "-").rstrip("]")
                view = store.view(p.point)
                for kind, draw in (("fitness", average_best_plot), ("behaviour", behaviour_plot)):
                    figure = draw(view, p.label)
                    figure.savefig(args.figures / f"{stem}-{kind}.png", dpi=55,
                                   bbox_inches="tight")
    store.close()


if __name__ == "__main__":
    main()
