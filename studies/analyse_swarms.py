"""The tables and figure of docs/swarms.md, from the swarm studies' sweeps.

Run:
    .venv/bin/embevo sweep studies/swarms-6.toml --out results/sweep-swarms-6
    .venv/bin/embevo sweep studies/swarms-96.toml --out results/sweep-swarms-96
    .venv/bin/embevo sweep studies/swarms-1014.toml --out results/sweep-swarms-1014
    .venv/bin/python studies/analyse_swarms.py results/sweep-swarms-6 \\
        results/sweep-swarms-96 results/sweep-swarms-1014 --figure docs/figures/swarms.png
Prints, as Markdown, per population size and mating protocol: the navigation verdict
(replicates navigating at the last generation and in any generation, the share of
generations navigating), the population average, the mating season (radio seconds, the
share of frames lost to a collision at some radio, the share of robots that heard no call
and kept their chromosome), and diversity: the share of distinct chromosomes and the
gene diversity (the mean over evolvable bits of 2 p (1 - p), p the share of robots with
the bit set: the chance two robots differ there) at generations 1, 60 and the last; and the
early generations, which the shortest runs (10,086 robots) have: the population average's
range over replicates at generations 1, 10 and 20, and the generation in which each
replicate first navigates; and what the robots did at the last generation, which tells
fitness earned by exploring from fitness earned by racing into walls or circling: the
median robot's coverage (as a multiple of what the verdict asks), loop share, collisions
and metres a minute, the robots' share of FF, and how many replicates fail each of the
verdict's criteria. Each local protocol is compared with the chapter's at the same
size (difference of medians, 95 % bootstrap interval, Mann-Whitney p; `monitor.compare`).
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

from embevo.cli.reporting import print_table
from embevo.genome import ChromosomeLayout
from embevo.monitor.compare import compare
from embevo.monitor.navigation import (
    Navigation,
    criteria_met,
    first_navigating,
    navigation,
    thresholds_of,
)
from embevo.monitor.report_rows import median_iqr as median_iqr_text
from embevo.monitor.stats import ReplicateBehaviour, behaviour, curves, median_iqr
from embevo.monitor.sweep_store import SWEEP_STORE_NAME, SweepStore

SHOWN = (1, 60)
"""Generations (1-based) whose diversity is shown, with the last."""
EARLY = (1, 10, 20)
"""Generations (1-based) whose population average is shown as a range over replicates."""
CRITERIA = {"joint_coverage": "joint", "coverage": "coverage", "loop_share": "loops",
            "collisions_per_minute": "collisions", "metres_per_minute": "metres"}
"""The verdict's criteria, as the behaviour table names them."""


def shown_generations(last: int) -> list[tuple[str, int]]:
    """(column label, generation) of the diversity shown: SHOWN that the runs have, and
    the last."""
    return [*((str(g), g) for g in SHOWN if g < last), ("last", last)]


def fmt(values: list[float], digits: int = 0, scale: float = 1.0) -> str:
    """Median [IQR] of the finite values, as `embevo report` writes it."""
    return median_iqr_text(median_iqr(values), digits, scale)


def diversity(sweep: SweepStore, point: int, replicate: int,
              evolvable: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per generation: the share of distinct chromosomes and the gene diversity."""
    rows = sweep.query("SELECT generation, chromosome FROM robots WHERE point = ? AND "
                       "replicate = ? ORDER BY generation, robot", (point, replicate))
    by_generation: dict[int, list[bytes]] = {}
    for g, blob in rows:
        by_generation.setdefault(g, []).append(blob)
    distinct, genes = [], []
    for g in sorted(by_generation):
        blobs = by_generation[g]
        distinct.append(len(set(blobs)) / len(blobs))
        bits = np.frombuffer(b"".join(blobs), dtype=np.uint8).reshape(len(blobs), -1)
        p = bits[:, evolvable].mean(axis=0)
        genes.append(float((2 * p * (1 - p)).mean()))
    return np.array(distinct), np.array(genes)


def point_measures(sweep: SweepStore, point: int) -> dict[str, list]:
    """Per replicate of a grid point: its measures, and (under "average curve" and
    "genes curve") its population average and gene diversity per generation."""
    view = sweep.view(point)
    config = view.config_data()
    n = config["network"]
    layout = ChromosomeLayout(n["groups"] * n["neurons"] * 2 ** n["inputs"])
    evolvable = layout.evolvable_mask(config["evolution"]["regions"])
    reps, seen, acts = curves(view), navigation(view), behaviour(view)
    limits = thresholds_of(config)
    last = min(len(r.average) for r in reps)
    out: dict[str, list[float]] = {}

    def put(key: str, value: float) -> None:
        out.setdefault(key, []).append(float(value))

    for b, r, v, a in zip(view.replicates(), reps, seen, acts, strict=True):
        put("average", r.average[last - 1])
        put("navigates", v.navigates[last - 1])
        put("navigated", v.navigates[:last].any())
        put("navigating share", v.navigates[:last].mean())
        first = first_navigating(v.navigates[:last])
        put("first navigating", np.nan if first is None else first)
        for key, value in behaviour_at(v, a, limits, last - 1).items():
            put(key, value)
        for g in (g for g in EARLY if g <= last):
            put(f"average@{g}", r.average[g - 1])
        seasons = sweep.query("SELECT mating_seconds, frames_sent, frames_collided FROM "
                              "seasons WHERE point = ? AND replicate = ?", (point, b))
        put("mating seconds", np.median([s[0] for s in seasons]))
        put("collided", sum(s[2] for s in seasons) / max(1, sum(s[1] for s in seasons)))
        roles = sweep.query("SELECT role = 'keep' FROM robots WHERE point = ? AND "
                            "replicate = ?", (point, b))
        put("kept", np.mean([k for (k,) in roles]))
        distinct, genes = diversity(sweep, point, b, evolvable)
        out.setdefault("average curve", []).append(r.average)
        out.setdefault("genes curve", []).append(genes)
        for label, g in shown_generations(last):
            put(f"distinct@{label}", distinct[g - 1])
            put(f"genes@{label}", genes[g - 1])
    out["last"] = [last]
    out["robots"] = [config["population"]["robots"]]
    return out


def behaviour_at(seen: Navigation, acts: ReplicateBehaviour, limits: dict[str, float],
                 g: int) -> dict[str, float]:
    """What one replicate's robots did in generation `g` (0-based): the median robot's
    measures, the mean robot's share of FF, and which of the verdict's criteria fail."""
    met = criteria_met(seen, limits)
    return {"coverage x": seen.coverage[g] / limits["coverage"],
            "loops": seen.loop_share[g], "collisions a minute": seen.collisions_per_minute[g],
            "metres a minute": seen.metres_per_minute[g], "ff": acts.ff_share[g],
            **{f"fails {name}": not met[name][g] for name in CRITERIA}}


def versus(a: list[float], b: list[float]) -> str:
    try:
        c = compare("", a, b)
    except ValueError:
        return "-"
    return f"{c.difference:+.1f} [{c.low:+.1f}, {c.high:+.1f}], p = {c.p_value:.2g}"


def table(headers: list[str], rows: list[list[str]]) -> None:
    """A Markdown table, then a blank line."""
    print_table(headers, rows, True, "")
    print()


def draw(found: dict, path: Path) -> None:
    """Population average and gene diversity over generations, one line per size and
    protocol (medians over replicates)."""
    from embevo.monitor.plots import new_figure

    figure = new_figure(10, 3.8)
    fitness_axes, genes_axes = figure.subplots(1, 2)
    for (robots, protocol), (averages, genes) in found.items():
        label = f"N = {robots}, {protocol}"
        style = {"chapter": "-", "neighbourhood": "--", "gossip": ":"}[protocol]
        x = np.arange(1, averages.shape[1] + 1)
        fitness_axes.plot(x, np.median(averages, axis=0), style, lw=1.2, label=label)
        genes_axes.plot(x, np.median(genes, axis=0), style, lw=1.2, label=label)
    fitness_axes.set(xlabel="generation", ylabel="population average",
                     title="fitness (median replicate)")
    genes_axes.set(xlabel="generation", ylabel="gene diversity",
                   title="how often two robots differ in a bit")
    for axes in (fitness_axes, genes_axes):
        axes.grid(alpha=0.3)
    genes_axes.legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, bbox_inches="tight")


def read_sweeps(folders: list[Path]) -> tuple[dict, dict]:
    """Per (population size, protocol): the measures of its grid point, and its curves
    (population averages and gene diversity per replicate and generation)."""
    results, curves_found = {}, {}
    for folder in folders:
        sweep = SweepStore.open_readonly(folder / SWEEP_STORE_NAME)
        try:
            for p in sweep.points():
                protocol = p.config["mating"]["protocol"]
                m = point_measures(sweep, p.point)
                key = (int(m["robots"][0]), protocol)
                results[key] = m
                curves_found[key] = (np.array(m.pop("average curve")),
                                     np.array(m.pop("genes curve")))
        finally:
            sweep.close()
    return results, curves_found


def verdict_table(results: dict) -> None:
    rows = []
    for (robots, protocol), m in sorted(results.items()):
        reps, last = len(m["average"]), int(m["last"][0])
        chapter = results.get((robots, "chapter"))
        rows.append([str(robots), protocol, str(reps), str(last),
                     f"{int(sum(m['navigates']))}/{reps}", f"{int(sum(m['navigated']))}/{reps}",
                     fmt(m["navigating share"], 0, 100), fmt(m["average"]),
                     "" if chapter is None or protocol == "chapter" else
                     versus(m["average"], chapter["average"]),
                     fmt(m["mating seconds"], 1), fmt(m["collided"], 0, 100),
                     fmt(m["kept"], 0, 100)])
    table(["N", "protocol", "reps", "gens", "navigating at the end", "navigated at all",
           "generations navigating %", "average at the end", "average - chapter",
           "mating s", "frames collided %", "kept (heard no call) %"], rows)


def diversity_table(results: dict) -> None:
    rows = []
    labels = [*(str(g) for g in SHOWN), "last"]
    for (robots, protocol), m in sorted(results.items()):
        rows.append([str(robots), protocol,
                     *(fmt(m[f"distinct@{g}"], 0, 100) if f"distinct@{g}" in m else "-"
                       for g in labels),
                     *(fmt(m[f"genes@{g}"], 3) if f"genes@{g}" in m else "-" for g in labels)])
    table(["N", "protocol", *(f"distinct % @{g}" for g in labels),
           *(f"gene diversity @{g}" for g in labels)], rows)


def value_range(values: list[float]) -> str:
    return f"{min(values):.0f}-{max(values):.0f}"


def early_table(results: dict) -> None:
    """The population average's range at the early generations, and when the replicates
    first navigate: what runs of 20 generations can be compared on."""
    rows = []
    for (robots, protocol), m in sorted(results.items()):
        first = np.array(m["first navigating"])
        found = first[np.isfinite(first)]
        rows.append([str(robots), protocol, str(len(first)),
                     *(value_range(m[f"average@{g}"]) if f"average@{g}" in m else "-"
                       for g in EARLY),
                     f"{int((found <= EARLY[-1]).sum())}/{len(first)}",
                     "-" if not len(found) else
                     f"{np.median(found):.0f} [{found.min():.0f}, {found.max():.0f}]"])
    table(["N", "protocol", "reps", *(f"average @{g} (range)" for g in EARLY),
           f"navigating by {EARLY[-1]}", "first navigating: median [range]"], rows)


def behaviour_table(results: dict) -> None:
    """What the robots did at the last generation, and which criteria of the verdict
    fail in how many replicates."""
    rows = []
    for (robots, protocol), m in sorted(results.items()):
        reps = len(m["average"])
        rows.append([str(robots), protocol, str(reps), fmt(m["coverage x"], 1),
                     fmt(m["loops"], 0, 100), fmt(m["collisions a minute"], 1),
                     fmt(m["metres a minute"], 1), fmt(m["ff"], 0, 100),
                     " / ".join(str(int(sum(m[f"fails {name}"]))) for name in CRITERIA)])
    table(["N", "protocol", "reps", "coverage / needed", "loops %", "collisions a minute",
           "metres a minute", "FF %", "replicates failing " + " / ".join(CRITERIA.values())],
          rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", type=Path, nargs="+")
    parser.add_argument("--figure", type=Path, help="Also draw the figure into this PNG.")
    arguments = parser.parse_args()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        results, curves_found = read_sweeps(arguments.sweeps)
    print("Median [IQR] over replicates; against the chapter's protocol at the same size: "
          "difference of medians [95 % bootstrap], Mann-Whitney p\n")
    verdict_table(results)
    diversity_table(results)
    early_table(results)
    behaviour_table(results)
    if arguments.figure:
        draw(curves_found, arguments.figure)


if __name__ == "__main__":
    main()
