"""The checkpoint a run resumes from: data only, read back whole, anything else refused."""

from __future__ import annotations

import io
import json
import pickle

import numpy as np
import pytest

from embevo.experiment.checkpoint import FORMAT, CheckpointError, pack_checkpoint, unpack_checkpoint
from embevo.monitor.records import arrays_to_bytes


def state(rng: np.random.Generator, masks: bool = True) -> tuple[dict, list[dict]]:
    world = {"pose": rng.random((2, 6, 3)), "clock": np.arange(2, dtype=np.int64)}
    replicates = []
    for b in range(2):
        robots = [{"generation": 4, "fitness": 4100 + i, "history": [1.5, 2.0],
                   "chromosome": rng.integers(0, 2, 222, dtype=np.uint8),
                   "marked": rng.integers(0, 2, 222).astype(bool) if masks else None}
                  for i in range(6)]
        replicates.append({"medium": {"clock": 12.5 + b, "dead": []}, "robots": robots})
    return world, replicates


@pytest.mark.parametrize("masks", [True, False])
def test_a_checkpoint_reads_back_what_was_packed(masks):
    world, replicates = state(np.random.default_rng(3), masks)
    got_world, got = unpack_checkpoint(pack_checkpoint(world, replicates))
    assert set(got_world) == set(world)
    for name in world:
        np.testing.assert_array_equal(got_world[name], world[name])
        assert got_world[name].dtype == world[name].dtype
    for saved, read in zip(replicates, got, strict=True):
        assert read["medium"] == saved["medium"]
        for robot, back in zip(saved["robots"], read["robots"], strict=True):
            assert {k: v for k, v in back.items() if k not in ("chromosome", "marked")} == {
                k: v for k, v in robot.items() if k not in ("chromosome", "marked")}
            np.testing.assert_array_equal(back["chromosome"], robot["chromosome"])
            if masks:
                np.testing.assert_array_equal(back["marked"], robot["marked"])
            else:
                assert back["marked"] is None


def test_a_checkpoint_holds_no_pickle_and_is_read_without_one():
    """A run folder is data someone may send: the archive holds arrays of plain types, so
    `allow_pickle=False` reads it whole."""
    blob = pack_checkpoint(*state(np.random.default_rng(4)))
    with np.load(io.BytesIO(blob), allow_pickle=False) as archive:
        assert all(archive[name].dtype != object for name in archive.files)


def test_a_pickled_array_in_the_archive_is_refused():
    evil = np.array([{"run": "code"}], dtype=object)
    buffer = io.BytesIO()
    np.savez(buffer, state=np.frombuffer(b"{}", dtype=np.uint8), evil=evil)
    with pytest.raises(CheckpointError, match="not in embevo's checkpoint format"):
        unpack_checkpoint(buffer.getvalue())


@pytest.mark.parametrize("blob", [b"", b"garbage", pickle.dumps({"format": FORMAT}),
                                  arrays_to_bytes(x=np.zeros(3))])
def test_what_is_not_a_checkpoint_is_one_error(blob):
    with pytest.raises(CheckpointError):
        unpack_checkpoint(blob)


@pytest.mark.parametrize("found", [1, FORMAT + 1, None])
def test_another_format_is_refused_naming_it(found):
    document = {"format": found, "world": [], "replicates": []}
    blob = arrays_to_bytes(state=np.frombuffer(json.dumps(document).encode(), dtype=np.uint8))
    with pytest.raises(CheckpointError, match=f"format {found!r}; this embevo reads format "
                                              f"{FORMAT} only"):
        unpack_checkpoint(blob)


def test_a_checkpoint_missing_an_array_it_names_is_incomplete():
    document = {"format": FORMAT, "world": ["pose"], "replicates": []}
    blob = arrays_to_bytes(state=np.frombuffer(json.dumps(document).encode(), dtype=np.uint8))
    with pytest.raises(CheckpointError, match="incomplete"):
        unpack_checkpoint(blob)
