"""Isolation by distance in the swarm studies' sweeps (docs/swarms.md): do robots that
stand near each other carry more alike chromosomes than robots far apart?

Run (after the sweeps of docs/swarms.md):
    .venv/bin/python studies/analyse_isolation.py results/sweep-swarms-6 \\
        results/sweep-swarms-96 results/sweep-swarms-1014 --figure docs/figures/isolation.png

For every grid point whose replicate 0 has its working seasons recorded (the presets
record replicate 0's), at generations 1, 60 and the last: the chromosomes of that
generation's working season, and where each robot stood at its end (the last recorded
pose, at most `record.trajectory_every` steps before the end: where it then mates).
Prints, as Markdown, the mean share of the evolvable bits in which two robots differ, over
all pairs and over the pairs in each band of distance apart. Under the chapter's global
season every robot hears every call, so the share should not depend on the distance; a
local protocol mates within radio range, and if its neighbourhoods breed lines of their
own, near pairs differ less than far ones. One replicate a point: the others' places are
not recorded.
"""

from __future__ import annotations

import argparse
from itertools import pairwise
from pathlib import Path

import numpy as np

from embevo.cli.reporting import print_table
from embevo.genome import ChromosomeLayout
from embevo.monitor.store import bytes_to_arrays
from embevo.monitor.sweep_store import SWEEP_STORE_NAME, SweepStore

BANDS = (0.0, 1.0, 2.0, 4.0, 8.0, 16.0)
"""Lower edges of the bands of distance apart (m); the last band is open."""
SHOWN = (1, 60)
"""Generations (1-based) shown, with the last."""
MOST_ROBOTS = 2_000
"""Robots compared at most (a seeded sample of larger populations: pairs grow as N^2)."""


def band_labels() -> list[str]:
    return [f"{lo:g}-{hi:g} m" for lo, hi in pairwise(BANDS)] + [f">= {BANDS[-1]:g} m"]


def differing_by_distance(bits: np.ndarray, places: np.ndarray
                          ) -> tuple[float, np.ndarray, np.ndarray]:
    """For robots with these bits (one row each) standing at these places (x, y in m):
    the mean share of bits in which two robots differ over all pairs, and per band of
    distance apart (`BANDS`) the mean share (NaN for an empty band) and the pairs."""
    x = bits.astype(np.float32)
    differing = (x @ (1 - x).T + (1 - x) @ x.T) / bits.shape[1]
    apart = np.hypot(*(places[:, None, :] - places[None, :, :]).transpose(2, 0, 1))
    upper = np.triu_indices(len(bits), 1)
    share, distance = differing[upper], apart[upper]
    band = np.searchsorted(BANDS, distance, side="right") - 1
    pairs = np.bincount(band, minlength=len(BANDS))
    sums = np.bincount(band, weights=share, minlength=len(BANDS))
    with np.errstate(invalid="ignore", divide="ignore"):
        return float(share.mean()), sums / pairs, pairs


def season_picture(sweep: SweepStore, point: int, generation: int
                   ) -> tuple[np.ndarray, np.ndarray] | None:
    """Replicate 0's chromosomes of working season `generation` (0-based) and the places
    where the robots stood at its end; None if the season was not recorded."""
    rows = sweep.query("SELECT data FROM trajectories WHERE point = ? AND replicate = 0 AND "
                       "generation = ?", (point, generation))
    if not rows:
        return None
    places = bytes_to_arrays(bytes(rows[0][0]))["pose"][-1, :, :2]
    blobs = sweep.query("SELECT chromosome FROM robots WHERE point = ? AND replicate = 0 "
                        "AND generation = ? ORDER BY robot", (point, generation))
    bits = np.frombuffer(b"".join(b for (b,) in blobs), dtype=np.uint8).reshape(len(blobs), -1)
    return bits, places


def point_isolation(sweep: SweepStore, point: int) -> list[tuple[int, float, np.ndarray]]:
    """(generation, share over all pairs, share per band) at the generations shown; empty
    if replicate 0's seasons were not recorded."""
    config = sweep.view(point).config_data()
    n = config["network"]
    evolvable = ChromosomeLayout(n["groups"] * n["neurons"] * 2 ** n["inputs"]
                                 ).evolvable_mask(config["evolution"]["regions"])
    last = sweep.query("SELECT max(generation) FROM robots WHERE point = ? AND replicate = 0",
                       (point,))[0][0]
    found: list[tuple[int, float, np.ndarray]] = []
    if last is None:
        return found
    for g in sorted({*(g for g in SHOWN if g <= last), last + 1}):
        picture = season_picture(sweep, point, g - 1)
        if picture is None:
            continue
        bits, places = picture
        if len(bits) > MOST_ROBOTS:
            keep = np.sort(np.random.default_rng(g).choice(len(bits), MOST_ROBOTS,
                                                            replace=False))
            bits, places = bits[keep], places[keep]
        everyone, by_band, _ = differing_by_distance(bits[:, evolvable], places)
        found.append((g, everyone, by_band))
    return found


def draw(found: dict, path: Path) -> None:
    """The share of evolvable bits two robots differ in, by distance apart, at the last
    generation: one line per size and protocol."""
    from embevo.monitor.plots import new_figure

    figure = new_figure(6, 3.8)
    axes = figure.subplots()
    middles = [0.5 * (lo + hi) for lo, hi in pairwise(BANDS)] + [2 * BANDS[-1]]
    for (robots, protocol), rows in found.items():
        _, _, by_band = rows[-1]
        style = {"chapter": "o-", "neighbourhood": "s--", "gossip": "^:"}[protocol]
        axes.plot(middles, 100 * by_band, style, lw=1.2, ms=4,
                  label=f"N = {robots}, {protocol} (generation {rows[-1][0]})")
    axes.set(xscale="log", xlabel="distance apart at the season's end (m, band middles)",
             ylabel="evolvable bits that differ (%)", title="isolation by distance")
    axes.grid(alpha=0.3)
    axes.legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, bbox_inches="tight")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", type=Path, nargs="+")
    parser.add_argument("--figure", type=Path, help="Also draw the figure into this PNG.")
    arguments = parser.parse_args()
    found = {}
    for folder in arguments.sweeps:
        sweep = SweepStore.open_readonly(folder / SWEEP_STORE_NAME)
        try:
            for p in sweep.points():
                rows = point_isolation(sweep, p.point)
                if rows:
                    found[(p.config["population"]["robots"], p.config["mating"]["protocol"])] = rows
        finally:
            sweep.close()
    print("Replicate 0: evolvable bits (%) in which two robots differ, over all pairs and "
          "by distance apart at the end of the working season\n")
    rows = [[str(robots), protocol, str(g), f"{100 * everyone:.1f}",
             *("-" if np.isnan(v) else f"{100 * v:.1f}" for v in by_band)]
            for (robots, protocol), found_rows in sorted(found.items())
            for g, everyone, by_band in found_rows]
    print_table(["N", "protocol", "generation", "all pairs", *band_labels()], rows, True, "")
    if arguments.figure:
        draw(found, arguments.figure)


if __name__ == "__main__":
    main()
