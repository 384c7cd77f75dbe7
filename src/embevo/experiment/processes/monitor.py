"""The monitor process: hears the radio, the world and every robot's reports, and writes
the run's records, as the chapter's monitor PC did.

In real time it hears the radio's shared topic itself; in lock-step the world's air
tells it each transmission as it ends, and the mating season's counts. A robot's report
is taken only whole (`well_formed`); a robot that reports nothing for a generation is
recorded dead.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

from embevo import __version__
from embevo.experiment.builders import replicate_connectivity
from embevo.experiment.config import Config
from embevo.monitor.records import DEAD, FrameRecord, RobotRecord, SeasonRecord
from embevo.monitor.store import STORE_NAME, Store
from embevo.radio.frames import Channel, FrameError, decode
from embevo.radio.link import Broker, Inbox, Link
from embevo.radio.wire import (
    ANY_STATUS,
    EVENTS,
    HEARD_TOPIC,
    MATING,
    MONITOR_STATUS,
    RADIO,
    SEASON,
    Heard,
    report_of,
)
from embevo.world.arena import load_arena


@dataclass
class MonitorProcess:
    """Hears the radio, the world and every robot's reports; writes the store."""

    config: Config
    broker: Broker
    out: Path
    time_scale: float = 1.0
    silence: float = 10.0

    def run(self) -> int:
        """Generations recorded."""
        config = self.config
        robots = config.population.robots
        arena = load_arena(config.world.arena, robots)
        store = Store.create(self.out / STORE_NAME, {
            "config": config.model_dump(mode="json"), "arena": arena.layout.model_dump(
                mode="json"), "embevo": __version__, "replicates": [0], "processes": True,
            "connectivity": {"0": replicate_connectivity(config, 0).tolist()}})
        inbox = Inbox([RADIO, HEARD_TOPIC, ANY_STATUS, SEASON, MATING, EVENTS])
        c = Link("monitor", self.broker, inbox.topics, inbox.put).open()
        c.publish(MONITOR_STATUS, json.dumps({"event": "ready"}), retain=True)
        channel = Channel(bit_rate=config.radio.bit_rate)
        done, self._ended, self.dropped = 0, False, {}
        try:
            while not self._ended and (
                    g := self._generation(inbox, store, channel, done, robots)) is not None:
                done = g + 1
                store.note("link_dropped", self.dropped)
        finally:
            c.publish(MONITOR_STATUS, b"", retain=True).wait_for_publish(5)
            c.close()
            store.close()
        return done

    def _generation(self, inbox: Inbox, store: Store, channel: Channel, g: int,
                    robots: int) -> int | None:
        season = None
        while season is None:
            got = inbox.get(3600)
            if got is None or got[0] == EVENTS:
                return None
            if got[0] == SEASON:
                season = json.loads(got[1])
        lockstep = bool(season.get("lockstep"))
        alive = set(season["alive"])
        mated: dict[int, dict] = {}
        frames: list[FrameRecord] = []
        mating: dict | None = None
        started = time.time()
        while set(mated) < alive or (lockstep and mating is None):
            got = inbox.get(self.silence + 2 * 60 - (time.time() - started))
            if got is None:
                break
            topic, payload = got
            if topic == RADIO and not lockstep:
                frames.append(self._frame(g, len(frames), payload, time.time(), False))
            elif topic == HEARD_TOPIC and lockstep:
                try:
                    heard = Heard.unpack(payload)
                except ValueError:
                    continue
                frames.append(self._frame(g, len(frames), heard.frame, heard.time,
                                          heard.collided))
            elif topic == MATING and lockstep:
                mating = json.loads(payload)
                alive &= set(mating["alive"])
                self.dropped["world"] = mating["dropped"]
            elif topic == EVENTS:
                self._ended = True  # the world is done; this last mating season goes on
            elif (found := report_of(topic, payload)) and found[1].get("event") == "mated" \
                    and found[1].get("generation") == g and found[0] in alive \
                    and well_formed(found[1]):
                mated[found[0]] = found[1]
                self.dropped[str(found[0])] = found[1].get("dropped", 0)
        rows = [self._row(g, i, mated.get(i), season) for i in range(1, robots + 1)]
        joint = season.get("joint_coverage")
        if mating is not None:
            record = SeasonRecord(0, g, mating["seconds"], mating["sent"], mating["collided"],
                                  mating["lost"], mating["damaged"], joint)
        else:
            length = ((frames[-1].time - frames[0].time) / self.time_scale
                      + channel.airtime(len(frames[-1].data)) if frames else 0.0)
            record = SeasonRecord(0, g, length, len(frames), 0, 0,
                                  sum(f.damaged for f in frames), joint)
        store.write_generation(g, rows, [record], frames, [], b"")
        return g

    @staticmethod
    def _frame(g: int, idx: int, data: bytes, when: float, collided: bool) -> FrameRecord:
        """A frame the monitor heard at `when`; damaged if it collided or does not parse."""
        try:
            frame = decode(data)
            return FrameRecord(0, g, idx, when, frame.source, frame.kind.name, collided, data)
        except FrameError:
            return FrameRecord(0, g, idx, when, -1, "?", True, data)

    @staticmethod
    def _row(g: int, i: int, report: dict | None, season: dict) -> RobotRecord:
        collisions = int(season["collisions"][i - 1])
        distance = float(season["distance"][i - 1])
        steps = tuple(int(n) for n in season["command_steps"][i - 1])
        seen = (season["coverage"][i - 1], season["loop_share"][i - 1])
        if report is None:
            return RobotRecord(0, g, i, 0, 0.0, DEAD, None, b"", b"", collisions, distance,
                               steps, *seen)
        bits = bytes(int(ch) for ch in report.get("chromosome", ""))
        mask = bytes(int(ch) for ch in report.get("mask", ""))
        return RobotRecord(0, g, i, int(report["fitness"]), float(report["score"]),
                           str(report["role"]), report.get("partner"), bits, mask, collisions,
                           distance, steps, *seen)


def well_formed(report: dict) -> bool:
    """A robot's `mated` report with every field the records need, of the right type."""
    bits, mask = report.get("chromosome"), report.get("mask", "")
    return (isinstance(report.get("fitness"), int)
            and isinstance(report.get("score"), int | float)
            and isinstance(report.get("role"), str)
            and (report.get("partner") is None or isinstance(report.get("partner"), int))
            and isinstance(bits, str) and set(bits) <= {"0", "1"}
            and isinstance(mask, str) and set(mask) <= {"0", "1"})
