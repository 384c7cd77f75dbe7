"""`BatchWorld`: B independent arenas x R robots, stepped together.

Arrays are shaped (arena, robot, ...); one arena is a batch of one. The world keeps the
robots' bodies between working seasons (a robot's life is continuous) and takes each
robot's configuration as data: its compiled command table, its enabled sensors and its
speed levels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from embevo.fitness import COMMAND_STEPS, FITNESS, STATE_FIELDS, FitnessRules, new_state
from embevo.genome import SPEED_LEVEL_VELOCITY
from embevo.ramnet import CODE_COUNT
from embevo.seeding import child, generator, seed_sequence
from embevo.world.arena import Arena
from embevo.world.body import Body, SensorModel
from embevo.world.grid import build_grid
from embevo.world.placement import start_poses
from embevo.world.recording import Recording, Trajectory, buffers
from embevo.world.rescue import BACK_OFF_SECONDS
from embevo.world.season import (
    COLLISIONS,
    HELD_AND_RESCUE,
    STATUS_FIELDS,
    run_season,
    run_season_serial,
    sense_all,
)

Seed = int | np.random.SeedSequence


@dataclass(frozen=True)
class SeasonResult:
    """Per arena and robot: fitness, collision count, distance travelled (m), and the
    steps spent under each command (FF .. TLL, RESCUE) as (arena, robot, 8)."""

    fitness: np.ndarray
    collisions: np.ndarray
    distance: np.ndarray
    command_steps: np.ndarray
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


class BatchWorld:
    """B arenas of the same layout, each with R robots, stepped in one compiled loop."""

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
        self._grid = build_grid(arena, body.radius + sensors.range + 0.01)
        self._params = rules.params(step_seconds)
        noise_seeds, self._placement = [], []
        for ss in arena_seeds(seed, arenas):
            noise_seeds.append(child(ss, 0).generate_state(1, np.uint64)[0])
            self._placement.append(generator(ss, 1))
        self.seeds = np.array(noise_seeds, dtype=np.uint64)
        self.pose = np.stack([start_poses(arena, robots, body.radius, rng)
                              for rng in self._placement])
        self.status = np.zeros((arenas, robots, len(STATUS_FIELDS)), dtype=np.int64)
        self.clock = np.zeros(arenas, dtype=np.int64)
        self.tables = np.zeros((arenas, robots, CODE_COUNT), dtype=np.uint8)
        self.code_mask = np.full((arenas, robots), CODE_COUNT - 1, dtype=np.int64)
        self.levels = np.full((arenas, robots, 3), 10, dtype=np.int64)

    def configure(
        self,
        tables: np.ndarray,
        enabled: np.ndarray | None = None,
        levels: np.ndarray | None = None,
    ) -> None:
        """Set every robot's command table (B, R, 65536), enabled sensors (B, R, 8) and
        speed levels (B, R, 3) as Fast, Medium, Slow; arrays broadcast over arenas."""
        shape = (self.arenas, self.robots)
        self.tables = np.ascontiguousarray(np.broadcast_to(tables, (*shape, CODE_COUNT)),
                                           dtype=np.uint8)
        if enabled is not None:
            enabled = np.broadcast_to(np.asarray(enabled, dtype=bool), (*shape, 8))
            pair_bits = (enabled[..., :, None] * np.array([1, 2])).reshape(*shape, 16)
            self.code_mask = (pair_bits.astype(bool) << np.arange(16)).sum(axis=-1)
        if levels is not None:
            self.levels = np.array(np.broadcast_to(levels, (*shape, 3)), dtype=np.int64)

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
        self.status[..., HELD_AND_RESCUE] = 0
        self.status[..., COLLISIONS] = 0
        score = new_state(self.arenas * self.robots, self._params).reshape(
            self.arenas, self.robots, -1)
        distance = np.zeros((self.arenas, self.robots))
        rec = buffers(record, self.arenas, self.robots, steps)
        self.step(steps, score, distance, rec)
        trajectory = None
        if record is not None:
            trajectory = Trajectory(record.arenas, record.every, *rec[2:])
        return SeasonResult(score[..., FITNESS].copy(), self.status[..., COLLISIONS].copy(),
                            distance, score[..., COMMAND_STEPS:].copy(), trajectory)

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
        rec = rec if rec is not None else buffers(None, self.arenas, self.robots, steps)
        g = self._grid
        kernel = run_season if self.arenas > 1 else run_season_serial
        kernel(
            steps, self.pose, self.status, score, distance, self.clock, self.tables,
            self.code_mask, self.speeds(), self.seeds, self._params, self.body.radius,
            self.body.wheel_base, self.step_seconds, self.sensors.angles, self.sensors.beam,
            self.sensors.range,
            self.sensors.noise_sd, self.sensors.false_rate, self.arena.segments,
            self.arena.discs, g.seg_start, g.seg_ids, g.disc_start, g.disc_ids, g.cell, g.nx,
            g.ny, int(round(BACK_OFF_SECONDS / self.step_seconds)), *rec,
        )

    def read_sensors(self) -> np.ndarray:
        """The 16-line code each robot's sensor module reads now, (B, R)."""
        g = self._grid
        return sense_all(
            self.pose, self.code_mask, self.seeds, self.clock, self.body.radius,
            self.sensors.angles, self.sensors.beam, self.sensors.range, self.sensors.noise_sd,
            self.sensors.false_rate, self.arena.segments, self.arena.discs, g.seg_start,
            g.seg_ids, g.disc_start, g.disc_ids, g.cell, g.nx, g.ny,
        )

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
