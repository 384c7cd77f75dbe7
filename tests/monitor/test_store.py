"""The run store: made whole or not at all, one generation per transaction, rows written
from their record dataclasses in the order the tables name their columns."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from embevo.fitness import COMMAND_NAMES
from embevo.monitor.navigation import replicate_navigation
from embevo.monitor.records import (
    FrameRecord,
    RobotRecord,
    SeasonRecord,
    TrajectoryRecord,
    arrays_to_bytes,
    bytes_to_arrays,
    columns_of,
)
from embevo.monitor.store import STORE_NAME, Store, StoreError

META = {"config": {"experiment": {"name": "t"}}, "arena": {}, "embevo": "test"}


def robot(g: int, i: int, role: str = "mate") -> RobotRecord:
    return RobotRecord(0, g, i, 4000 + i, 4000.5 + i, role, 1 if role == "mate" else None,
                       bytes([0, 1, 1]), b"", i, 1.25 * i, tuple(range(len(COMMAND_NAMES))),
                       0.05 * i, float("nan") if i == 1 else 0.1)


def generation(store: Store, g: int, checkpoint: bytes = b"state") -> None:
    store.write_generation(
        g, [robot(g, i, "dead" if i == 6 else "mate") for i in range(1, 7)],
        [SeasonRecord(0, g, 3.9, 14, 1, 0, 2, 0.25)],
        [FrameRecord(0, g, k, 0.1 * k, 1, "STOP", False, b"\x01\x02") for k in range(3)],
        [TrajectoryRecord(0, g, 10, arrays_to_bytes(pose=np.ones((2, 6, 3))))], checkpoint)


@pytest.mark.parametrize("record, table", [(RobotRecord, "robots"), (SeasonRecord, "seasons"),
                                           (FrameRecord, "frames"),
                                           (TrajectoryRecord, "trajectories")])
def test_a_record_names_its_tables_columns_in_order(tmp_path, record, table):
    store = Store.create(tmp_path / STORE_NAME, META)
    try:
        assert columns_of(record) == store.columns(table)
    finally:
        store.close()


def test_a_generation_reads_back_as_it_was_written(tmp_path):
    store = Store.create(tmp_path / STORE_NAME, META)
    generation(store, 0)
    generation(store, 1, b"after 2")
    store.close()
    reader = Store.open_readonly(tmp_path / STORE_NAME)
    try:
        rows = reader.robot_rows()
        assert len(rows) == 12 and rows[0] == robot(0, 1).row()
        assert rows[0][-1] is None  # a NaN measure is kept as NULL
        assert reader.generations_done() == 2 and reader.checkpoint() == (2, b"after 2")
        fitness = reader.fitness(0)
        assert fitness.shape == (2, 6) and np.isnan(fitness[:, 5]).all()  # the dead
        assert fitness[1, 0] == 4001
        every, arrays = reader.trajectory(0, 1)
        assert every == 10 and (arrays["pose"] == 1).all()
    finally:
        reader.close()


def test_a_failed_generation_leaves_the_store_as_it_was(tmp_path):
    store = Store.create(tmp_path / STORE_NAME, META)
    generation(store, 0)
    with pytest.raises(StoreError):
        generation(store, 0)  # the same keys again: the whole generation is refused
    assert store.generations_done() == 1
    assert len(store.robot_rows()) == 6 and len(store.frame_rows()) == 3
    store.close()


def test_a_store_is_created_whole_or_not_at_all(tmp_path):
    """Meta that cannot be written (a set is no JSON) leaves no store and no half of one."""
    path = tmp_path / STORE_NAME
    with pytest.raises(TypeError):
        Store.create(path, META | {"replicates": {0, 1}})
    assert not path.exists() and not path.with_name(path.name + ".partial").exists()
    with pytest.raises(StoreError, match="cannot create it"):
        Store.create(tmp_path / "missing" / STORE_NAME, META)


def test_the_connectivity_a_run_kept_is_read_back(tmp_path):
    matrix = [[9, 8], [13, 7], [7, 5]]
    store = Store.create(tmp_path / STORE_NAME, META | {"connectivity": {"0": matrix}})
    try:
        np.testing.assert_array_equal(store.connectivity(0), np.array(matrix))
        assert store.connectivity(1) is None
    finally:
        store.close()
    older = Store.create(tmp_path / "older.sqlite", META)
    assert older.connectivity(0) is None  # a store from before runs kept it
    older.close()


def test_a_store_from_before_the_exploration_measures_gains_them_when_opened(tmp_path):
    path = tmp_path / STORE_NAME
    Store.create(path, META).close()
    db = sqlite3.connect(path)
    db.execute("ALTER TABLE robots DROP COLUMN loop_share")
    db.execute("ALTER TABLE seasons DROP COLUMN joint_coverage")
    db.commit()
    db.close()
    reader = Store.open_readonly(path)
    assert not reader.has_measure("robots", "loop_share")
    reader.close()
    writer = Store.open(path)
    try:
        assert writer.has_measure("robots", "loop_share")
        assert writer.has_measure("seasons", "joint_coverage")
        generation(writer, 0)
        assert writer.generations_done() == 1
    finally:
        writer.close()


def test_a_reader_cannot_write(tmp_path):
    Store.create(tmp_path / STORE_NAME, META).close()
    reader = Store.open_readonly(tmp_path / STORE_NAME)
    try:
        with pytest.raises(StoreError, match="readonly"):
            generation(reader, 0)
    finally:
        reader.close()


def test_npz_blobs_round_trip_stored_or_deflated():
    arrays = {"pose": np.arange(12.0).reshape(2, 2, 3), "code": np.arange(4, dtype=np.uint16)}
    for compress in (True, False):
        back = bytes_to_arrays(arrays_to_bytes(compress, **arrays))
        assert set(back) == set(arrays)
        for name, array in arrays.items():
            np.testing.assert_array_equal(back[name], array)
            assert back[name].dtype == array.dtype


def test_a_snapshot_holds_one_state_while_a_generation_lands(tmp_path):
    writer = Store.create(tmp_path / STORE_NAME, META)
    generation(writer, 0)
    reader = Store.open_readonly(tmp_path / STORE_NAME)
    try:
        with reader.snapshot():
            assert len(reader.per_robot(0, "coverage")) == 1
            generation(writer, 1)
            with reader.snapshot():
                assert len(reader.per_robot(0, "coverage")) == 1
            assert len(reader.per_season(0, "joint_coverage")) == 1
        assert len(reader.per_robot(0, "coverage")) == 2
        assert len(reader.per_season(0, "joint_coverage")) == 2
    finally:
        reader.close()
        writer.close()


def test_the_verdict_of_a_run_in_progress_reads_one_state(tmp_path, monkeypatch):
    meta = {**META, "config": {"experiment": {"name": "t"}, "season": {"seconds": 60}}}
    writer = Store.create(tmp_path / STORE_NAME, meta)
    generation(writer, 0)
    reader = Store.open_readonly(tmp_path / STORE_NAME)
    read = reader.per_robot

    def read_as_a_generation_lands(replicate: int, column: str) -> np.ndarray:
        table = read(replicate, column)
        if writer.generations_done() == 1:
            generation(writer, 1)
        return table

    monkeypatch.setattr(reader, "per_robot", read_as_a_generation_lands)
    try:
        seen = replicate_navigation(reader, 0)
        assert writer.generations_done() == 2
        assert [len(m) for m in (seen.coverage, seen.loop_share, seen.metres_per_minute,
                                 seen.joint_coverage, seen.navigates)] == [1] * 5
        assert len(replicate_navigation(reader, 0).coverage) == 2
    finally:
        reader.close()
        writer.close()
