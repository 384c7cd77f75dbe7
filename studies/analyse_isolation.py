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
from scipy.stats import binomtest

from embevo.cli.reporting import print_table
from embevo.genome import ChromosomeLayout
from embevo.monitor.report_rows import median_iqr as median_iqr_text
from embevo.monitor.stats import median_iqr
from embevo.monitor.store import bytes_to_arrays
from embevo.monitor.sweep_store import SWEEP_STORE_NAME, SweepStore

BANDS = (0.0, 1.0, 2.0, 4.0, 8.0, 16.0)
"""Lower edges of the bands of distance apart (m); the last band is open."""
SHOWN = (1, 60)
"""Generations (1-based) shown, with the last."""
MOST_ROBOTS = 2_000
"""Robots compared at most (a seeded sample of larger populations: pairs grow as N^2)."""


def fmt(values: np.ndarray) -> str:
    """Median [IQR] in %, of the replicates that have pairs in the band ("-" if none)."""
    return median_iqr_text(median_iqr(100 * values), 1)


def median_text(values: np.ndarray) -> str:
    """The median in % of the replicates that have pairs in the band ("-" if none)."""
    finite = values[np.isfinite(values)]
    return f"{100 * np.median(finite):.1f}" if finite.size else "-"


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


def season_picture(sweep: SweepStore, point: int, replicate: int, generation: int
                   ) -> tuple[np.ndarray, np.ndarray] | None:
    """A replicate's chromosomes of working season `generation` (0-based) and the places
    where its robots stood at its end; None if the season was not recorded."""
    rows = sweep.query("SELECT data FROM trajectories WHERE point = ? AND replicate = ? AND "
                       "generation = ?", (point, replicate, generation))
    if not rows:
        return None
    places = bytes_to_arrays(bytes(rows[0][0]))["pose"][-1, :, :2]
    blobs = sweep.query("SELECT chromosome FROM robots WHERE point = ? AND replicate = ? "
                        "AND generation = ? ORDER BY robot", (point, replicate, generation))
    bits = np.frombuffer(b"".join(b for (b,) in blobs), dtype=np.uint8).reshape(len(blobs), -1)
    return bits, places


def point_isolation(sweep: SweepStore, point: int) -> dict[int, list[np.ndarray]]:
    """By generation shown: for each replicate whose seasons were recorded, the share over
    all pairs followed by the share per band (`BANDS`); empty if none was recorded."""
    config = sweep.view(point).config_data()
    n = config["network"]
    evolvable = ChromosomeLayout(n["groups"] * n["neurons"] * 2 ** n["inputs"]
                                 ).evolvable_mask(config["evolution"]["regions"])
    found: dict[int, list[np.ndarray]] = {}
    recorded = sweep.query("SELECT replicate, max(generation) FROM trajectories WHERE "
                           "point = ? GROUP BY replicate ORDER BY replicate", (point,))
    for replicate, last in recorded:
        for g in sorted({*(g for g in SHOWN if g <= last), last + 1}):
            picture = season_picture(sweep, point, replicate, g - 1)
            if picture is None:
                continue
            bits, places = picture
            if len(bits) > MOST_ROBOTS:
                keep = np.sort(np.random.default_rng(g).choice(len(bits), MOST_ROBOTS,
                                                                replace=False))
                bits, places = bits[keep], places[keep]
            everyone, by_band, _ = differing_by_distance(bits[:, evolvable], places)
            found.setdefault(g, []).append(np.array([everyone, *by_band]))
    return found


def nearer_alike(shares: list[np.ndarray]) -> str:
    """In how many replicates pairs less than 1 m apart differ in fewer bits than the
    pairs of the farthest band (the farthest that every replicate has pairs in), with the
    two-sided sign test's p (scipy's binomial test against one half)."""
    farthest = max(i for i in range(1, len(BANDS) + 1)
                   if all(not np.isnan(s[i]) for s in shares))
    nearer = sum(bool(s[1] < s[farthest]) for s in shares)
    if len(shares) < 2:
        return f"{nearer}/{len(shares)}"
    p = binomtest(nearer, len(shares)).pvalue
    return f"{nearer}/{len(shares)} (p = {p:.2g})"


def draw(found: dict, path: Path) -> None:
    """The share of evolvable bits two robots differ in, by distance apart, at the last
    generation: one line per size and protocol (median over replicates)."""
    from embevo.monitor.plots import new_figure

    figure = new_figure(6, 3.8)
    axes = figure.subplots()
    middles = [0.5 * (lo + hi) for lo, hi in pairwise(BANDS)] + [2 * BANDS[-1]]
    for (robots, protocol), by_generation in found.items():
        last = max(by_generation)
        shares = np.array(by_generation[last])
        style = {"chapter": "o-", "neighbourhood": "s--", "gossip": "^:"}[protocol]
        medians = [np.median(c[np.isfinite(c)]) if np.isfinite(c).any() else np.nan
                   for c in shares[:, 1:].T]
        axes.plot(middles, 100 * np.array(medians), style, lw=1.2, ms=4,
                  label=f"N = {robots}, {protocol} ({len(shares)} replicate"
                        f"{'' if len(shares) == 1 else 's'}, generation {last})")
    axes.set(xscale="log", xlabel="distance apart at the season's end (m, band middles)",
             ylabel="evolvable bits that differ (%)", title="isolation by distance")
    axes.grid(alpha=0.3)
    axes.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, bbox_inches="tight")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", type=Path, nargs="+")
    parser.add_argument("--figure", type=Path, help="Also draw the figure into this PNG.")
    arguments = parser.parse_args()
    found: dict[tuple[int, str], dict[int, list[np.ndarray]]] = {}
    for folder in arguments.sweeps:
        sweep = SweepStore.open_readonly(folder / SWEEP_STORE_NAME)
        try:
            for p in sweep.points():
                rows = point_isolation(sweep, p.point)
                if rows:
                    found[(p.config["population"]["robots"], p.config["mating"]["protocol"])] = rows
        finally:
            sweep.close()
    print("Evolvable bits (%) in which two robots differ, over all pairs and by distance "
          "apart at the end of the working season: over all pairs median [IQR] over the "
          "replicates whose seasons were recorded, by distance the median; 'near alike': "
          "replicates in which pairs under 1 m apart differ less than the farthest pairs "
          "(two-sided sign test p)\n")
    rows = []
    for (robots, protocol), by_generation in sorted(found.items()):
        for g, shares in sorted(by_generation.items()):
            columns = np.array(shares).T
            rows.append([str(robots), protocol, str(len(shares)), str(g),
                         fmt(columns[0]), *(median_text(c) for c in columns[1:]),
                         nearer_alike(shares)])
    print_table(["N", "protocol", "reps", "generation", "all pairs", *band_labels(),
                 "near alike"], rows, True, "")
    if arguments.figure:
        draw(found, arguments.figure)


if __name__ == "__main__":
    main()
