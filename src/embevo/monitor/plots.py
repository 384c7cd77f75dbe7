"""The chapter's figure types, from an experiment's records (PNG and SVG), and an
animation of one working season (GIF).

Figures are drawn on their own `Figure` objects with the Agg canvas, never through
pyplot's global state, so importing this module changes nothing for anyone else. Arena
geometry and the body size come from `world/` (the one source of both).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from embevo.monitor.navigation import navigation, thresholds_of
from embevo.monitor.stats import behaviour, curves, population_curves, rules_maximum
from embevo.monitor.store import Store
from embevo.world.arena import Arena, box_corners, build_arena
from embevo.world.body import Body

COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
           "tab:pink", "tab:gray", "tab:olive", "tab:cyan")


def new_figure(width: float, height: float, dpi: int = 100) -> Figure:
    figure = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(figure)
    return figure


def save(figure: Figure, out: Path, stem: str) -> list[Path]:
    """`stem`.png and `stem`.svg in `out`, both cropped to the same tight box, which is
    worked out once (matplotlib's `bbox_inches="tight"` would draw each file twice)."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.png", out / f"{stem}.svg"]
    figure.set_dpi(120)
    renderer = figure.canvas.get_renderer()
    tight = figure.get_tightbbox(renderer).padded(0.1)
    for path in paths:
        figure.savefig(path, dpi=120, bbox_inches=tight)
    return paths


def caption(config: dict) -> str:
    """The settings a reader needs to judge a figure."""
    e, central = config["evolution"], config.get("central")
    selection = (f"selection {e['selection']}" if not central else
                 f"central GA of {central['population']}, {central['operators']} operators, "
                 f"tournament {central['tournament_size']}, elite {central['elite']}")
    mating, radio = config.get("mating", {}), config["radio"]
    if mating.get("protocol", "chapter") != "chapter":
        reach = f"{radio['range']:g} m" if radio.get("range") else "everyone"
        selection += f" | mating {mating['protocol']} within {reach}"
    return (f"preset {config['experiment']['name']} | {selection} | "
            f"mutation rate {e['mutation_rate']:g} | rules {config['fitness']['rules']} | "
            f"seed {config['experiment']['seed']}")


LABELLED_LINES = 12
"""Most robots a figure names one by one; a central population's are one entry."""


def line_label(prefix: str, r: int, count: int) -> str:
    """The legend entry of robot r's line (matplotlib leaves out "_" labels)."""
    if count <= LABELLED_LINES:
        return f"{prefix}{r + 1}"
    return f"{prefix}1..{count}" if r == 0 else "_individual"


def robots_plot(store: Store, title: str, replicate: int = 0) -> Figure:
    """Figures 12-14: each robot's fitness per generation, with the population average
    (live robots only; a dead robot's line ends where it died) and the rules' maximum."""
    config = store.config_data()
    fitness = store.fitness(replicate)
    generations = np.arange(1, len(fitness) + 1)
    figure = new_figure(9, 4.5)
    axes = figure.add_subplot()
    for r in range(fitness.shape[1]):
        axes.plot(generations, fitness[:, r], lw=0.8, alpha=0.8,
                  label=line_label("Robot", r, fitness.shape[1]),
                  color=COLOURS[r % len(COLOURS)])
    axes.plot(generations, population_curves(fitness).average, color="black", lw=2.0,
              label="PopAv")
    maximum = rules_maximum(config)
    axes.axhline(maximum, color="gray", ls="--", lw=1.0, label=f"maximum {maximum}")
    axes.set(xlabel="generation", ylabel="fitness", title=f"{title}: replicate {replicate}")
    axes.legend(ncol=8, fontsize=7, loc="lower right")
    axes.grid(alpha=0.3)
    figure.text(0.01, -0.02, caption(config), fontsize=7, color="dimgray")
    return figure


def avrn_plot(store: Store, title: str, replicate: int = 0) -> Figure:
    """Figure 14's kind: each robot's AvRn (its body's mean fitness over the inheritance
    window, the score selection ranks) per generation."""
    config = store.config_data()
    score = store.per_robot(replicate, "score")
    generations = np.arange(1, len(score) + 1)
    figure = new_figure(9, 4.5)
    axes = figure.add_subplot()
    for r in range(score.shape[1]):
        axes.plot(generations, score[:, r], lw=0.9, label=line_label("AvR", r, score.shape[1]),
                  color=COLOURS[r % len(COLOURS)])
    axes.set(xlabel="generation", ylabel=f"AvRn (mean of {config['evolution']['window']} "
             "generations)", title=f"{title}: replicate {replicate}")
    axes.legend(ncol=6, fontsize=7, loc="lower right")
    axes.grid(alpha=0.3)
    figure.text(0.01, -0.02, caption(config), fontsize=7, color="dimgray")
    return figure


BEHAVIOUR_PANELS = (
    ("distance (m / min)", (("distance_per_minute", "mean robot"),)),
    ("collisions / min", (("collisions_per_minute", "mean robot"),)),
    ("FF share", (("ff_share", "mean robot"),)),
    ("coverage", (("coverage", "median robot"), ("joint_coverage", "joint"))),
    ("loop share", (("loop_share", "median robot"),)),
)
"""The behaviour figure's panels: a label, then the series drawn in it (a field of
`stats.ReplicateBehaviour` or `navigation.Navigation`, and its legend). The series of the
median robot and the joint coverage get the navigation verdict's threshold as a dashed
line."""
SERIES_COLOURS = ("tab:green", "tab:purple")


def behaviour_plot(store: Store, title: str) -> Figure:
    """What the chapter's observers saw: metres and collisions a minute and the share of
    time under FF (means over live robots), the coverage of the arena (median robot, and
    joint) and the share of time spent going round in small circles (median robot), per
    generation; and, over several replicates, in how many the population navigates. One
    replicate: its values; several: the median of the replicates' values with its
    interquartile band."""
    acts, seen = behaviour(store), navigation(store)
    limits = thresholds_of(store.config_data())
    length = min(len(a.ff_share) for a in acts)
    generations = np.arange(1, length + 1)
    figure = new_figure(9, 11.5)
    panels = figure.subplots(len(BEHAVIOUR_PANELS) + 1, 1, sharex=True)
    several = len(acts) > 1
    for axes, (label, series) in zip(panels, BEHAVIOUR_PANELS, strict=False):
        for (key, legend), colour in zip(series, SERIES_COLOURS, strict=False):
            source = acts if hasattr(acts[0], key) else seen
            values = np.stack([getattr(a, key)[:length] for a in source])
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                q1, median, q3 = np.nanpercentile(values, [25, 50, 75], axis=0)
            name = f"{legend}, median of {len(acts)} replicates" if several else legend
            axes.plot(generations, median, color=colour, lw=1.5, label=name)
            if several:
                axes.fill_between(generations, q1, q3, color=colour, alpha=0.2)
            if key in limits and source is seen:
                axes.axhline(limits[key], color=colour, ls="--", lw=0.8)
        axes.set_ylabel(label)
        axes.grid(alpha=0.3)
        axes.legend(loc="upper right", fontsize=7)
    navigating = np.mean([n.navigates[:length] for n in seen], axis=0)
    axes = panels[-1]
    axes.step(generations, 100 * navigating, where="mid", color="black", lw=1.2)
    axes.set(ylabel="navigating (% of reps)", ylim=(-5, 105))
    axes.grid(alpha=0.3)
    panels[0].set_title(f"{title}: what the robots did (dashed: the navigation verdict's "
                        "thresholds)")
    panels[-1].set_xlabel("generation")
    figure.text(0.01, -0.02, caption(store.config_data()), fontsize=7, color="dimgray")
    return figure


def average_best_plot(store: Store, title: str) -> Figure:
    """Figures 15-16: population average and best robot per generation; over several
    replicates the median with its interquartile band."""
    reps = curves(store)
    length = min(len(r.average) for r in reps)
    generations = np.arange(1, length + 1)
    figure = new_figure(9, 4.5)
    axes = figure.add_subplot()
    for label, key, colour in (("Average", "average", "tab:blue"), ("BestRob", "best", "tab:red")):
        series = np.stack([getattr(r, key)[:length] for r in reps])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            q1, median, q3 = np.nanpercentile(series, [25, 50, 75], axis=0)
        axes.plot(generations, median, color=colour, lw=1.6,
                  label=label if len(reps) == 1 else f"{label} (median of {len(reps)})")
        if len(reps) > 1:
            axes.fill_between(generations, q1, q3, color=colour, alpha=0.2,
                              label=f"{label} interquartile range")
    axes.set(xlabel="generation", ylabel="fitness", title=title)
    axes.legend(loc="lower right")
    axes.grid(alpha=0.3)
    return figure


def draw_arena(axes: Axes, arena: Arena) -> None:
    """The arena to scale: outer walls, walls, boxes and cylinders."""
    width, height = arena.width, arena.height
    axes.add_patch(Polygon([(0, 0), (width, 0), (width, height), (0, height)], closed=True,
                           fill=False, lw=2))
    for wall in arena.layout.walls:
        axes.plot(*zip(wall.start, wall.end, strict=True), color="black", lw=2)
    for box in arena.layout.boxes:
        axes.add_patch(Polygon(box_corners(box), closed=True, color="dimgray"))
    for x, y, r in arena.discs:
        axes.add_patch(Circle((x, y), r, color="dimgray"))
    axes.set_xlim(-0.05, width + 0.05)
    axes.set_ylim(-0.05, height + 0.05)
    axes.set_aspect("equal")


def stored_arena(store: Store) -> Arena:
    """The arena a run ran in, rebuilt from its records."""
    meta = store.meta()
    return build_arena(meta["arena"], str(store.path), meta["config"]["population"]["robots"])


def animate_season(store: Store, out: Path, replicate: int, generation: int,
                   fps: int = 15, speed: float = 5.0,
                   progress: Callable[[int, int], None] | None = None) -> Path:
    """A GIF of one recorded working season at `speed` times real time: the arena, the
    robots (dashed while touching something) and their paths. `progress(done, total)`
    is called as frames are drawn."""
    recorded = store.trajectory(replicate, generation)
    if recorded is None:
        raise ValueError(f"no trajectory recorded for replicate {replicate}, "
                         f"generation {generation + 1}")
    every, arrays = recorded
    pose, touching = arrays["pose"], arrays["touching"]
    radius = Body().radius
    step = store.meta()["config"]["season"]["step"]
    stride = max(1, int(round(speed / (fps * every * step))))
    frames = range(0, len(pose), stride)
    out.mkdir(parents=True, exist_ok=True)
    figure = new_figure(4, 4, dpi=80)
    axes = figure.add_subplot()
    draw_arena(axes, stored_arena(store))
    robots = pose.shape[1]
    paths = [axes.plot([], [], lw=0.8, color=COLOURS[r % len(COLOURS)])[0]
             for r in range(robots)]
    bodies = [Circle((0, 0), radius, fill=False, lw=1.5, color=COLOURS[r % len(COLOURS)])
              for r in range(robots)]
    for body in bodies:
        axes.add_patch(body)
    headings = [axes.plot([], [], color="black", lw=1)[0] for _ in range(robots)]
    label = axes.set_title("")

    def draw(k: int):
        for r, (path, body, heading) in enumerate(zip(paths, bodies, headings, strict=True)):
            x, y, theta = pose[k, r]
            path.set_data(pose[: k + 1, r, 0], pose[: k + 1, r, 1])
            body.center = (x, y)
            body.set_linestyle("--" if touching[k, r] else "-")
            heading.set_data([x, x + radius * np.cos(theta)], [y, y + radius * np.sin(theta)])
        label.set_text(f"generation {generation + 1}, t = {k * every * step:5.1f} s")
        return [*paths, *bodies, *headings, label]

    animation = FuncAnimation(figure, draw, frames=frames, blit=False)
    path = out / f"season-r{replicate}-g{generation + 1}.gif"
    animation.save(path, writer=PillowWriter(fps=fps), progress_callback=progress)
    return path


def experiment_figures(store: Store, out: Path, title: str) -> list[Path]:
    """Every figure of an experiment's record: fitness next to behaviour, and for
    inheritance selection each robot's AvRn."""
    paths = [*save(robots_plot(store, title), out, "fitness-robots"),
             *save(average_best_plot(store, title), out, "fitness-average-best"),
             *save(behaviour_plot(store, title), out, "behaviour")]
    if store.config_data()["evolution"]["selection"] == "inheritance":
        paths += save(avrn_plot(store, title), out, "avrn-robots")
    return paths
