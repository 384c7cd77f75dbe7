"""`BatchWorld`: B independent arenas x R robots, stepped together.

Arrays are shaped (arena, robot, ...); one arena is a batch of one. The world keeps the
robots' bodies between working seasons (a robot's life is continuous) and takes each
robot's configuration as data: its RAM network (asked code by code) or its command
table, its enabled sensors and its speed levels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from embevo.commands import COMMAND_COUNT
from embevo.fitness import COMMAND_STEPS, FITNESS, STATE_FIELDS, FitnessRules, new_state
from embevo.genome import SPEED_LEVEL_VELOCITY
from embevo.ramnet import CODE_COUNT, UNSEEN, Networks, adder_words
from embevo.seeding import ArenaStream, child, generator, seed_sequence
from embevo.world.arena import Arena
from embevo.world.body import Body, SensorModel
from embevo.world.clearance import clearance_field
from embevo.world.entered_cells import EnteredCells
from embevo.world.exploration import (
    begin_watching,
    coverage,
    entered_cells,
    loop_share,
    new_observer,
    reachable_cells,
    with_room,
)
from embevo.world.grid import build_grid, cell_edges
from embevo.world.kernel_data import Drive, Geometry, Population, Recorder, Senses, new_scratch
from embevo.world.placement import start_poses
from embevo.world.recording import Recording, Trajectory, buffers
from embevo.world.rescue import BACK_OFF_SECONDS
from embevo.world.season import (
    COLLISIONS,
    HELD_AND_RESCUE,
    STATUS_FIELDS,
    run_season,
    sense_all,
)
from embevo.world.sensors import ray_offsets, sensing_reach

Seed = int | np.random.SeedSequence


@dataclass(frozen=True)
class Exploration:
    """The observer's measures of a season, per arena and robot (`world.exploration`):
    coverage, loop share (NaN for a season shorter than a loop window), and per arena the
    coverage cells each robot's centre entered (`world.entered_cells`)."""

    coverage: np.ndarray
    loop_share: np.ndarray
    visited: list[EnteredCells]

    def cell_map(self, b: int, r: int) -> np.ndarray:
        """The cells robot r of arena b entered, as an (nx, ny) map of booleans."""
        return self.visited[b].cell_map(r)


@dataclass(frozen=True)
class SeasonResult:
    """Per arena and robot: fitness, collision count, distance travelled (m), the steps
    spent under each command (FF .. TLL, RESCUE) as (arena, robot, 8), and what the
    observer saw of each robot's exploration."""

    fitness: np.ndarray
    collisions: np.ndarray
    distance: np.ndarray
    command_steps: np.ndarray
    exploration: Exploration
    trajectory: Trajectory | None = None


def arena_seeds(seed: Seed | Sequence[Seed], arenas: int) -> list[np.random.SeedSequence]:
    """One SeedSequence per arena: spawned from one seed, or given one per arena."""
    if isinstance(seed, int | np.integer | np.random.SeedSequence):
        return [child(seed, b) for b in range(arenas)]
    seeds = [seed_sequence(s) for s in seed]
    if len(seeds) != arenas:
        raise ValueError(f"{len(seeds)} seeds given for {arenas} arenas")
    return seeds


def rescue_velocity(levels: np.ndarray) -> np.ndarray:
    """The rescue routine's speed: Slow, or Medium when Slow is 0 (or Fast when both are)."""
    table = np.asarray(SPEED_LEVEL_VELOCITY)
    fast, medium, slow = table[levels[..., 0]], table[levels[..., 1]], table[levels[..., 2]]
    return np.where(slow > 0, slow, np.where(medium > 0, medium, fast))


ROBOT_CELL_MARGIN = 0.01
"""Added to the robot grid's cell side (m), beyond the farthest robots interact."""


def arena_geometry(arena: Arena, reach: float, radius: float) -> Geometry:
    """The static arena as the kernels read it, for robots of `radius` that sense up to
    `reach` from their centre: obstacle grid, clearance field and robot grid."""
    grid = build_grid(arena, reach)
    field = clearance_field(arena)
    robot_cell = max(reach + radius, 2 * radius) + ROBOT_CELL_MARGIN
    return Geometry(*cell_edges(grid, arena.segments, arena.discs), float(grid.cell), int(grid.nx),
                    int(grid.ny), field.lower, float(field.cell), int(field.nx),
                    int(field.ny), float(robot_cell), max(1, int(arena.width // robot_cell)),
                    max(1, int(arena.height // robot_cell)))


class BatchWorld:
    """B arenas of the same layout, each with R robots, each arena stepped by one call of
    the compiled season, arenas on threads."""

    def __init__(
        self,
        arena: Arena,
        rules: FitnessRules,
        arenas: int = 1,
        robots: int = 6,
        seed: Seed | Sequence[Seed] = 0,
        body: Body = Body(),
        sensors: SensorModel = SensorModel(),
        step_seconds: float = 0.01,
    ) -> None:
        self.arena, self.rules, self.body, self.sensors = arena, rules, body, sensors
        self.step_seconds = step_seconds
        self.arenas, self.robots = arenas, robots
        self._senses = Senses(sensors.angles, sensors.beam,
                              ray_offsets(sensors.angles, sensors.beam), float(sensors.range),
                              float(sensors.noise_sd), float(sensors.false_rate),
                              sensing_reach(body.radius, sensors.range, sensors.noise_sd))
        self._drive = Drive(float(body.radius), float(body.wheel_base), float(step_seconds),
                            int(round(BACK_OFF_SECONDS / step_seconds)))
        self._geometry = arena_geometry(arena, self._senses.reach, body.radius)
        self._scratch = new_scratch(arenas, robots, self._geometry, self._senses)
        self.reachable = reachable_cells(arena, body.radius)
        self._observer = new_observer(arenas, robots, self.reachable, step_seconds)
        self._params = rules.params(step_seconds)
        noise_seeds, self._placement = [], []
        for ss in arena_seeds(seed, arenas):
            noise_seeds.append(child(ss, ArenaStream.NOISE).generate_state(1, np.uint64)[0])
            self._placement.append(generator(ss, ArenaStream.PLACEMENT))
        self.seeds = np.array(noise_seeds, dtype=np.uint64)
        self.pose = np.stack([start_poses(arena, robots, body.radius, rng)
                              for rng in self._placement])
        self.status = np.zeros((arenas, robots, len(STATUS_FIELDS)), dtype=np.int64)
        self.clock = np.zeros(arenas, dtype=np.int64)
        self.tables = np.zeros((arenas, robots, CODE_COUNT), dtype=np.uint8)
        self._words = np.zeros((arenas, robots, 1, 1), dtype=np.uint64)
        self._connectivity = np.zeros((arenas, 1, 1), dtype=np.int64)
        self._groups = COMMAND_COUNT
        self.code_mask = np.full((arenas, robots), CODE_COUNT - 1, dtype=np.int64)
        self.levels = np.full((arenas, robots, 3), 10, dtype=np.int64)
        self.walkers = np.zeros((arenas, robots), dtype=np.bool_)

    def configure(
        self,
        tables: np.ndarray | None = None,
        enabled: np.ndarray | None = None,
        levels: np.ndarray | None = None,
        networks: Networks | None = None,
        walkers: np.ndarray | None = None,
    ) -> None:
        """Set what each robot is: its command table (B, R, 65536) or its RAM network
        (`networks`, asked for a code the first time the code arrives, as the robot's
        hardware would be), its enabled sensors (B, R, 8) and its speed levels (B, R, 3)
        as Fast, Medium, Slow; `walkers` (B, R) marks the robots that the sensor-blind
        random walk drives instead (`world.walk`, a reference controller). Arrays
        broadcast over arenas; what is not given stays."""
        shape = (self.arenas, self.robots)
        if tables is not None and networks is not None:
            raise ValueError("give a robot its command table or its network, not both")
        if tables is not None:
            tables = np.array(np.broadcast_to(tables, (*shape, CODE_COUNT)), dtype=np.uint8)
            if tables.size and tables.max() >= COMMAND_COUNT:
                raise ValueError(f"command tables hold commands 0..{COMMAND_COUNT - 1}, "
                                 f"found {tables.max()}")
            self.tables = tables
            self._words = np.zeros((*shape, 1, 1), dtype=np.uint64)
        if networks is not None:
            self._set_networks(networks)
        if enabled is not None:
            enabled = np.broadcast_to(np.asarray(enabled, dtype=bool), (*shape, 8))
            pair_bits = (enabled[..., :, None] * np.array([1, 2])).reshape(*shape, 16)
            self.code_mask = (pair_bits.astype(bool) << np.arange(16)).sum(axis=-1)
        if levels is not None:
            self.levels = np.array(np.broadcast_to(levels, (*shape, 3)), dtype=np.int64)
        if walkers is not None:
            self.walkers = np.array(np.broadcast_to(walkers, shape), dtype=np.bool_)

    def _set_networks(self, networks: Networks) -> None:
        spec, shape = networks.spec, (self.arenas, self.robots)
        connectivity = np.broadcast_to(np.asarray(networks.connectivity, dtype=np.int64),
                                       (self.arenas, spec.neurons, spec.inputs))
        bits = np.broadcast_to(np.asarray(networks.bits, dtype=np.uint8),
                               (*shape, spec.total_bits))
        self._words = adder_words(spec, bits.reshape(-1, spec.total_bits)).reshape(
            *shape, spec.neurons, spec.bits_per_neuron)
        self._connectivity = np.array(connectivity, order="C")
        self._groups = spec.groups
        if self.tables.shape == (*shape, CODE_COUNT):  # 64 kB a robot: refilled, not remade
            self.tables.fill(UNSEEN)
        else:
            self.tables = np.full((*shape, CODE_COUNT), UNSEEN, dtype=np.uint8)

    def speeds(self) -> np.ndarray:
        """(B, R, 3) wheel velocities: Fast, Medium, rescue speed (m/s)."""
        table = np.asarray(SPEED_LEVEL_VELOCITY)
        return np.stack([table[self.levels[..., 0]], table[self.levels[..., 1]],
                         rescue_velocity(self.levels)], axis=-1)

    def working_season(self, seconds: float, record: Recording | None = None) -> SeasonResult:
        """Run one working season of `seconds` s in every arena and score every robot.

        Held commands and rescues left from the previous season are cleared (the robots
        stopped for the mating season); the bodies stay where they stopped.
        """
        steps = int(round(seconds / self.step_seconds))
        score, distance = self.begin_season(steps)
        rec = buffers(record, self.arenas, self.robots, steps)
        self.step(steps, score, distance, rec)
        exploration = self.exploration()
        trajectory = None
        if record is not None:
            trajectory = Trajectory(record.arenas, record.every, *rec[2:],
                                    [exploration.visited[b] for b in record.arenas])
        return SeasonResult(score[..., FITNESS].copy(), self.status[..., COLLISIONS].copy(),
                            distance, score[..., COMMAND_STEPS:].copy(), exploration,
                            trajectory)

    def exploration(self) -> Exploration:
        """What the observer saw of the season so far (since `begin_season`)."""
        entered = entered_cells(self._observer)
        return Exploration(coverage(entered, self.reachable), loop_share(self._observer),
                           entered)

    def begin_season(self, steps: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Clear what the last season left (held commands, rescues, the collision count:
        the robots stopped for the mating season); a fresh supervisor state and distance
        for `step` to add to. The observer gets room for `steps` control periods at once
        (for a caller that runs the kernel itself, `kernel_arguments`); `step` makes more
        when it needs it."""
        self.status[..., HELD_AND_RESCUE] = 0
        self.status[..., COLLISIONS] = 0
        self._observer = begin_watching(self._observer, self.pose, steps)
        score = new_state(self.arenas * self.robots, self._params).reshape(
            self.arenas, self.robots, -1)
        return score, np.zeros((self.arenas, self.robots))

    def step(self, steps: int, score: np.ndarray, distance: np.ndarray, rec=None) -> None:
        """Advance every arena `steps` control periods, accumulating into score (the
        supervisor's state, `fitness.new_state`) and distance. The compiled kernel does
        not check bounds, so the shapes are checked here."""
        shape = (self.arenas, self.robots)
        if score.shape != (*shape, len(STATE_FIELDS)) or score.dtype != np.int64:
            raise ValueError(f"score must be int64 of shape {(*shape, len(STATE_FIELDS))} "
                             f"(fitness.new_state), got {score.dtype} {score.shape}")
        if distance.shape != shape or distance.dtype != np.float64:
            raise ValueError(f"distance must be float64 of shape {shape}, got "
                             f"{distance.dtype} {distance.shape}")
        self._observer = with_room(self._observer, steps)
        run_season(steps, *self.kernel_arguments(score, distance, rec))

    def kernel_arguments(self, score: np.ndarray, distance: np.ndarray, rec=None) -> tuple:
        """The records the compiled season reads, after its step count. Their types are
        the same whatever the batch size or the way the robots were configured, so that
        one compiled kernel serves every world."""
        rec = rec if rec is not None else buffers(None, self.arenas, self.robots, 0)
        population = Population(self.pose, self.status, score, distance, self.clock,
                                self.tables, self.code_mask, self.speeds(), self.seeds,
                                self._words, self._connectivity, self._groups, self.walkers)
        return (population, self._geometry, self._senses, self._drive, self._params,
                Recorder(*rec), self._scratch, self._observer)

    def read_sensors(self) -> np.ndarray:
        """The 16-line code each robot's sensor module reads now, (B, R)."""
        codes = np.zeros((self.arenas, self.robots), dtype=np.int64)
        sense_all(self.pose, self.code_mask, self.seeds, self.clock, self.body.radius,
                  self._geometry, self._senses, self._scratch, codes)
        return codes

    def state(self) -> dict[str, np.ndarray]:
        """Everything needed to resume the bodies exactly (for checkpoints)."""
        return {"pose": self.pose.copy(), "status": self.status.copy(),
                "clock": self.clock.copy()}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        """Put the bodies back as `state()` saw them; arrays of another shape are refused."""
        for name, now in (("pose", self.pose), ("status", self.status), ("clock", self.clock)):
            if np.shape(state[name]) != now.shape:
                raise ValueError(f"world {name} of shape {np.shape(state[name])}, "
                                 f"expected {now.shape}")
        self.pose = np.array(state["pose"], dtype=np.float64)
        self.status = np.array(state["status"], dtype=np.int64)
        self.clock = np.array(state["clock"], dtype=np.int64)
