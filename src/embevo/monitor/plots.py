"""The chapter's figure types, from an experiment's records (PNG and SVG), and an
animation of one working season (GIF)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from embevo.monitor.stats import curves  # noqa: E402
from embevo.monitor.store import Store  # noqa: E402


def _save(figure: plt.Figure, out: Path, stem: str) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.png", out / f"{stem}.svg"]
    for path in paths:
        figure.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(figure)
    return paths


def robots_figure(store: Store, out: Path, title: str, replicate: int = 0) -> list[Path]:
    """Figures 12-14: each robot's fitness per generation, with the population average."""
    fitness = store.fitness(replicate)
    generations = np.arange(1, len(fitness) + 1)
    figure, axes = plt.subplots(figsize=(9, 4.5))
    for r in range(fitness.shape[1]):
        axes.plot(generations, fitness[:, r], lw=0.8, alpha=0.8, label=f"Robot{r + 1}")
    axes.plot(generations, fitness.mean(axis=1), color="black", lw=2.0, label="PopAv")
    axes.set(xlabel="generation", ylabel="fitness", title=f"{title}: replicate {replicate}")
    axes.legend(ncol=7, fontsize=7, loc="lower right")
    axes.grid(alpha=0.3)
    return _save(figure, out, "fitness-robots")


def average_best_figure(store: Store, out: Path, title: str) -> list[Path]:
    """Figures 15-16: population average and best robot per generation; over several
    replicates the median with its interquartile band."""
    reps = curves(store)
    length = min(len(r.average) for r in reps)
    generations = np.arange(1, length + 1)
    figure, axes = plt.subplots(figsize=(9, 4.5))
    for label, key, colour in (("Average", "average", "tab:blue"), ("BestRob", "best", "tab:red")):
        series = np.stack([getattr(r, key)[:length] for r in reps])
        q1, median, q3 = np.percentile(series, [25, 50, 75], axis=0)
        axes.plot(generations, median, color=colour, lw=1.6,
                  label=label if len(reps) == 1 else f"{label} (median of {len(reps)})")
        if len(reps) > 1:
            axes.fill_between(generations, q1, q3, color=colour, alpha=0.2)
    axes.set(xlabel="generation", ylabel="fitness", title=title)
    axes.legend(loc="lower right")
    axes.grid(alpha=0.3)
    return _save(figure, out, "fitness-average-best")


def draw_arena(axes: plt.Axes, layout: dict) -> None:
    width, height = layout["width"], layout["height"]
    axes.add_patch(Polygon([(0, 0), (width, 0), (width, height), (0, height)], closed=True,
                           fill=False, lw=2))
    for wall in layout["walls"]:
        axes.plot(*zip(wall["start"], wall["end"], strict=True), color="black", lw=2)
    for box in layout["boxes"]:
        w, h = box["size"][0] / 2, box["size"][1] / 2
        angle = np.radians(box["angle"])
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) @ rot.T + box["centre"]
        axes.add_patch(Polygon(corners, closed=True, color="dimgray"))
    for cyl in layout["cylinders"]:
        axes.add_patch(Circle(cyl["centre"], cyl["radius"], color="dimgray"))
    axes.set_xlim(-0.05, width + 0.05)
    axes.set_ylim(-0.05, height + 0.05)
    axes.set_aspect("equal")


def animate_season(store: Store, out: Path, replicate: int, generation: int,
                   radius: float = 0.1, fps: int = 15, speed: float = 5.0) -> Path:
    """A GIF of one recorded working season at `speed` times real time: the arena, the
    robots (dashed while touching something) and their paths."""
    recorded = store.trajectory(replicate, generation)
    if recorded is None:
        raise ValueError(f"no trajectory recorded for replicate {replicate}, "
                         f"generation {generation}")
    every, arrays = recorded
    pose, touching = arrays["pose"], arrays["touching"]
    step = store.meta()["config"]["season"]["step"]
    stride = max(1, int(round(speed / (fps * every * step))))
    frames = range(0, len(pose), stride)
    figure, axes = plt.subplots(figsize=(4, 4), dpi=80)
    draw_arena(axes, store.meta()["arena"])
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    paths = [axes.plot([], [], lw=0.8, color=colours[r % len(colours)])[0]
             for r in range(pose.shape[1])]
    bodies = [Circle((0, 0), radius, fill=False, lw=1.5, color=colours[r % len(colours)])
              for r in range(pose.shape[1])]
    for body in bodies:
        axes.add_patch(body)
    headings = [axes.plot([], [], color="black", lw=1)[0] for _ in range(pose.shape[1])]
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
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"season-r{replicate}-g{generation + 1}.gif"
    animation.save(path, writer=PillowWriter(fps=fps))
    plt.close(figure)
    return path


def experiment_figures(store: Store, out: Path, title: str) -> list[Path]:
    """Every figure of an experiment's record."""
    return [*robots_figure(store, out, title), *average_best_figure(store, out, title)]
