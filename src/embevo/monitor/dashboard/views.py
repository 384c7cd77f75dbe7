"""What the dashboard shows, as plain JSON-ready tables read from a store.

Each function answers one of the page's questions (the run, a page of generations, a
recorded working season, a mating season as the monitor heard it, one robot's chromosome,
a sweep's grid points) from a store opened read-only. Nothing here knows of HTTP; every
answer is bounded in size (pages of generations, down-sampled seasons), so a
300-generation, 30-replicate run stays light in the browser.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from embevo.commands import Command
from embevo.fitness import COMMAND_NAMES
from embevo.genome import ChromosomeLayout, decode, network_genes
from embevo.monitor.budget import individuals
from embevo.monitor.navigation import replicate_navigation, thresholds_of
from embevo.monitor.plots import caption, stored_arena
from embevo.monitor.records import COMMAND_COLUMNS, DEAD
from embevo.monitor.stats import rules_maximum
from embevo.monitor.store import Store
from embevo.monitor.stored_robot import NoSuchRobot, stored_robot
from embevo.monitor.sweep_store import SweepStore
from embevo.radio.frames import Channel
from embevo.ramnet import compile_tables
from embevo.world.arena import box_corners
from embevo.world.body import Body, SensorModel
from embevo.world.entered_cells import EnteredCells
from embevo.world.exploration import COVER_CELL

PAGE = 500
"""Most generations one answer holds; the page asks for the next page while it has more."""
MAX_SAMPLES = 1200
"""Most samples of a recorded working season one answer holds (every 50 ms of a 60 s one)."""


class NotFound(LookupError):
    """What was asked for is not in the records; the message says what is."""


def finite(value: float) -> float | None:
    """`value`, or None (JSON null) where it is NaN: a dead robot has no score."""
    return None if value is None or not math.isfinite(value) else float(value)


def column(values: np.ndarray, digits: int = 3) -> list:
    return [finite(round(float(v), digits)) for v in values]


def arena_shape(store: Store) -> dict:
    """The arena to scale: size, wall segments, box corners, cylinders (m)."""
    arena = stored_arena(store)
    layout = arena.layout
    return {"width": arena.width, "height": arena.height,
            "walls": [[*w.start, *w.end] for w in layout.walls],
            "boxes": [[list(map(float, c)) for c in box_corners(b)] for b in layout.boxes],
            "cylinders": [[float(x), float(y), float(r)] for x, y, r in arena.discs]}


SHOWN_ROBOTS = 60
"""Most robots the page plots one by one; a larger population shows this many, spread
evenly over its ids (its average, best and verdict stay the whole population's)."""


def shown_robots(count: int) -> list[int]:
    """The robot ids the page plots for a population of `count`."""
    if count <= SHOWN_ROBOTS:
        return list(range(1, count + 1))
    return [int(round(x)) for x in np.linspace(1, count, SHOWN_ROBOTS)]


def run_summary(store: Store) -> dict:
    """What the page needs first: the run's settings, arena, robots and extent."""
    config = store.config_data()
    world = config["world"]
    sensors = SensorModel(range_setting=world["range"])
    generations = store.query("SELECT max(generation) + 1 FROM robots")[0][0] or 0
    return {"kind": "run", "name": config["experiment"]["name"], "caption": caption(config),
            "generations_planned": config["experiment"]["generations"],
            "generations_done": int(generations), "replicates": store.replicates(),
            "robots": len(shown_robots(individuals(config))),
            "shown_robots": shown_robots(individuals(config)),
            "population": individuals(config), "arena_robots": config["population"]["robots"],
            "selection": config["evolution"]["selection"],
            "maximum": rules_maximum(config),
            "season_seconds": config["season"]["seconds"], "step": config["season"]["step"],
            "recorded_replicates": sorted({r for (r,) in store.query(
                "SELECT DISTINCT replicate FROM trajectories")}),
            "arena": arena_shape(store),
            "body": {"radius": Body().radius},
            "sensors": {"angles": [float(a) for a in sensors.angles],
                        "range": sensors.range},
            "commands": list(COMMAND_NAMES),
            "navigation": thresholds_of(config)}


def _page(start: int, stop: int | None, total: int) -> tuple[int, int]:
    if start < 0 or (stop is not None and stop < start):
        raise NotFound(f"no generations {start}..{stop}")
    return start, max(start, min(total if stop is None else stop, start + PAGE, total))


def generations_done(store: Store, replicate: int) -> int:
    """How many generations of one replicate are recorded (0 before the first)."""
    return int(store.query("SELECT max(generation) + 1 FROM robots WHERE replicate = ?",
                           (replicate,))[0][0] or 0)


def generations(store: Store, replicate: int, start: int = 0, stop: int | None = None) -> dict:
    """Generations [start, stop) of one replicate (at most PAGE): each robot's fitness,
    coverage and loop share, the population's average and best, what the robots did
    (metres and collisions a minute, population means), what an observer saw (the median
    robot's coverage and loop share, the joint coverage, whether the population
    navigates) and the mating season's roles and partners. A replicate the run makes but
    has not recorded yet (a run just started) is an empty page."""
    total = generations_done(store, replicate)
    config = store.config_data()
    planned = int(config["experiment"]["replicates"])
    if total == 0 and not 0 <= replicate < planned:
        raise NotFound(f"no replicate {replicate}; the run makes replicates 0 to {planned - 1}")
    robots = individuals(config)
    minutes = float(config["season"]["seconds"]) / 60.0
    start, stop = _page(start, stop, total)
    seen = [name if store.has_measure("robots", name) else "NULL"
            for name in ("coverage", "loop_share")]
    rows = store.query(
        f"SELECT generation, robot, role, partner, fitness, collisions, distance, {seen[0]}, "
        f"{seen[1]} FROM robots WHERE replicate = ? AND generation >= ? AND generation < ? "
        "ORDER BY generation, robot", (replicate, start, stop))
    n = stop - start
    fitness, distance, collisions, coverage, loops = (np.full((n, robots), np.nan)
                                                      for _ in range(5))
    roles = [[DEAD] * robots for _ in range(n)]
    partners: list[list[int | None]] = [[None] * robots for _ in range(n)]
    for g, robot, role, partner, fit, coll, dist, cover, loop in rows:
        i, r = g - start, robot - 1
        roles[i][r], partners[i][r] = role, partner
        if role != DEAD:
            fitness[i, r], distance[i, r], collisions[i, r] = fit, dist, coll
            coverage[i, r] = np.nan if cover is None else cover
            loops[i, r] = np.nan if loop is None else loop
    verdict = replicate_navigation(store, replicate)
    window = slice(start, stop)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        average, best = np.nanmean(fitness, axis=1), np.nanmax(fitness, axis=1)
        moved = np.nanmean(distance, axis=1) / minutes
        hit = np.nanmean(collisions, axis=1) / minutes
    shown = [r - 1 for r in shown_robots(robots)]
    return {"replicate": replicate, "start": start, "stop": stop, "total": int(total),
            "generations": list(range(start, stop)),
            "fitness": [column(fitness[:, r], 1) for r in shown],
            "average": column(average, 2), "best": column(best, 1),
            "distance_per_minute": column(moved), "collisions_per_minute": column(hit),
            "robot_coverage": [column(coverage[:, r], 4) for r in shown],
            "robot_loop_share": [column(loops[:, r], 4) for r in shown],
            "coverage": column(verdict.coverage[window], 4),
            "loop_share": column(verdict.loop_share[window], 4),
            "joint_coverage": column(verdict.joint_coverage[window], 4),
            "navigates": [bool(v) for v in verdict.navigates[window]],
            "roles": [[row[r] for r in shown] for row in roles],
            "partners": [[row[r] for r in shown] for row in partners]}


def season(store: Store, replicate: int, generation: int) -> dict:
    """One recorded working season, down-sampled to at most MAX_SAMPLES: per sample and
    robot the pose (x, y, heading), the command (RESCUE last), the 16-bit sensor code
    (two lines per sensor; null for records made before it was kept) and whether the
    bumper touches something; and the coverage cells each robot's centre entered in the
    season (`visited`: cell side, grid size and each robot's cell indices ix * ny + iy;
    null for records made before they were kept)."""
    recorded = store.trajectory(replicate, generation)
    if recorded is None:
        raise NotFound(f"no working season recorded for replicate {replicate}, generation "
                       f"{generation + 1} (record.trajectory_replicates chooses which)")
    every, arrays = recorded
    stride = max(1, math.ceil(len(arrays["pose"]) / MAX_SAMPLES))
    pose = np.round(arrays["pose"][::stride].astype(np.float64), 4)
    code = arrays.get("code")
    step = float(store.config_data()["season"]["step"])
    return {"replicate": replicate, "generation": generation,
            "interval": every * stride * step, "samples": len(pose),
            "pose": pose.tolist(), "command": arrays["command"][::stride].tolist(),
            "touching": arrays["touching"][::stride].astype(int).tolist(),
            "code": None if code is None else code[::stride].tolist(),
            "visited": visited_cells(arrays)}


def visited_cells(arrays) -> dict | None:
    """A recorded season's coverage cells as the page draws them (cell side, grid size,
    each robot's cell indices), from the sparse record (`world.entered_cells`) or the
    maps of every cell that records made before it hold; None for records without them or
    whose cells do not hold together."""
    if "visited_cells" in arrays:
        try:
            entered = EnteredCells.from_arrays(arrays)
        except (KeyError, ValueError):
            return None
        return {"cell": COVER_CELL, "nx": entered.nx, "ny": entered.ny,
                "robots": [entered.of(r).tolist() for r in range(entered.robots)]}
    visited = arrays.get("visited")
    if visited is None or visited.ndim != 3:
        return None
    return {"cell": COVER_CELL, "nx": int(visited.shape[1]), "ny": int(visited.shape[2]),
            "robots": [np.flatnonzero(v).tolist() for v in visited]}


def mating(store: Store, replicate: int, generation: int) -> dict:
    """One mating season as the monitor heard it: every frame with its airtime and its
    time from the season's first frame (`opened`, on the radio's clock), the medium's
    counts of what was sent, collided, lost and damaged, and who mated with whom."""
    rows = store.query("SELECT time, source, kind, damaged, length(data) FROM frames "
                       "WHERE replicate = ? AND generation = ? ORDER BY idx",
                       (replicate, generation))
    counts = store.query("SELECT mating_seconds, frames_sent, frames_collided, frames_lost, "
                         "frames_damaged FROM seasons WHERE replicate = ? AND generation = ?",
                         (replicate, generation))
    if not counts:
        raise NotFound(f"no mating season recorded for replicate {replicate}, generation "
                       f"{generation + 1}")
    config = store.config_data()
    radio = Channel(bit_rate=float(config["radio"]["bit_rate"]))
    seconds, sent, collided, lost, damaged = counts[0]
    opened = rows[0][0] if rows else 0.0
    pairs = store.query("SELECT robot, role, partner, fitness FROM robots WHERE replicate = ? "
                        "AND generation = ? ORDER BY robot", (replicate, generation))
    shown = set(shown_robots(individuals(config)))
    pairs = [pair for pair in pairs if pair[0] in shown]
    return {"replicate": replicate, "generation": generation, "seconds": seconds,
            "sent": sent, "collided": collided, "lost": lost, "damaged": damaged,
            "opened": opened,
            "frames": [{"time": t - opened, "source": s, "kind": k, "damaged": bool(d), "bytes": n,
                        "airtime": radio.airtime(int(n))} for t, s, k, d, n in rows],
            "pairs": [{"robot": r, "role": role, "partner": p, "fitness": f}
                      for r, role, p, f in pairs]}


def robot(store: Store, replicate: int, generation: int, number: int) -> dict:
    """One robot's chromosome in one generation (the one its working season ran), what it
    configures (enabled sensors, speed levels) and its command table in brief: the share
    of the 2^16 sensor codes for which the network picks each command."""
    seen = [name if store.has_measure("robots", name) else "NULL"
            for name in ("coverage", "loop_share")]
    try:
        found = stored_robot(store, store.config_data(), replicate, generation, number,
                             ("role", "partner", "fitness", "distance", "collisions",
                              *seen, *COMMAND_COLUMNS))
    except NoSuchRobot as error:
        raise NotFound(str(error)) from None
    role, partner, fitness, distance, collisions, coverage, loops, *steps = found.columns
    spec, bits, connectivity = found.spec, found.chromosome, found.connectivity
    layout = ChromosomeLayout(spec.total_bits)
    speeds_evolved = found.speeds_evolved
    phenotype = decode(bits, speeds_evolved=speeds_evolved)
    table = compile_tables(spec, connectivity, network_genes(bits, layout))
    shares = np.bincount(table, minlength=len(Command)) / len(table)
    periods = max(1, sum(steps))
    return {"replicate": replicate, "generation": generation, "robot": number,
            "role": role, "partner": partner, "fitness": fitness, "distance": distance,
            "collisions": collisions, "coverage": coverage, "loop_share": loops,
            "chromosome": "".join(map(str, bits.tolist())),
            "regions": {name: [layout.region(name).start, layout.region(name).stop]
                        for name in ("sensors", "speeds", "network")},
            "enabled": list(phenotype.enabled), "levels": list(phenotype.levels),
            "velocities": list(phenotype.velocities),
            "table": {c.name: float(shares[c]) for c in Command},
            "used": {name: s / periods for name, s in zip(COMMAND_NAMES, steps, strict=True)}}


def sweep_summary(store: SweepStore) -> dict:
    """A sweep: per grid point, over its replicates, the median and interquartile band of
    the population's average fitness per generation."""
    points = []
    for point in store.points():
        view = store.view(point.point)
        curves = []
        for b in view.replicates():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                curves.append(np.nanmean(view.fitness(b), axis=1))
        if not curves:
            points.append({"point": point.point, "label": point.label, "replicates": 0,
                           "median": [], "low": [], "high": []})
            continue
        length = min(len(c) for c in curves)
        stack = np.array([c[:length] for c in curves])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            low, median, high = np.nanpercentile(stack, [25, 50, 75], axis=0)
        points.append({"point": point.point, "label": point.label,
                       "replicates": len(curves), "median": column(median, 2),
                       "low": column(low, 2), "high": column(high, 2)})
    spec = store.meta().get("spec")
    name = spec.get("sweep", {}).get("name") if isinstance(spec, dict) else None
    return {"kind": "sweep", "name": str(name or store.path.parent.name), "points": points}
