"""The checkpoint written after every generation: the state a run resumes from, as data.

A run folder is data someone may send you, so a checkpoint holds only numpy arrays and
plain JSON values, never pickled objects: opening it cannot run code. It is an `.npz`
archive, stored uncompressed (one is kept, rewritten every generation), read with
`allow_pickle=False`, of the world's arrays, every robot's chromosome
and mask, and one JSON document with everything else, tagged with `FORMAT`; another
format is refused.
"""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np

from embevo.monitor.records import arrays_to_bytes

FORMAT = 2
"""The checkpoint layout; bump it when the layout changes. (2: each replicate's
chromosomes and masks as one array each; a run checkpointed by an embevo that wrote 1
is finished by that embevo, whose world it was run in.)"""
ROBOT_ARRAYS = ("chromosome", "marked")
"""The robot state values that go into the archive, one (robots, bits) array each per
replicate; a replicate whose robots have no mask stores none."""


class CheckpointError(ValueError):
    """A checkpoint that is damaged or of another format; the message says which."""


def pack_checkpoint(world: dict[str, np.ndarray], replicates: list[dict]) -> bytes:
    """The bytes of a checkpoint: the world's arrays and each replicate's state, where a
    replicate's state is {"medium": {...}, "robots": [robot state, ...]}; the robots'
    arrays (ROBOT_ARRAYS) go into the archive stacked, one array per replicate and key."""
    arrays = {f"world/{k}": np.asarray(v) for k, v in world.items()}
    documents = []
    for b, replicate in enumerate(replicates):
        robots = [{k: v for k, v in robot.items() if k not in ROBOT_ARRAYS}
                  for robot in replicate["robots"]]
        for key in ROBOT_ARRAYS:
            values = [robot[key] for robot in replicate["robots"]]
            if values and values[0] is not None:
                arrays[f"replicate/{b}/{key}"] = np.stack([np.asarray(v) for v in values])
        documents.append({"medium": replicate["medium"], "robots": robots})
    state = {"format": FORMAT, "world": sorted(world), "replicates": documents}
    arrays["state"] = np.frombuffer(json.dumps(state).encode(), dtype=np.uint8)
    return arrays_to_bytes(compress=False, **arrays)


def unpack_checkpoint(blob: bytes) -> tuple[dict[str, np.ndarray], list[dict]]:
    """(world arrays, replicate states) from `pack_checkpoint`'s bytes."""
    try:
        with np.load(io.BytesIO(blob), allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
        state = json.loads(arrays.pop("state").tobytes().decode())
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, UnicodeDecodeError):
        raise CheckpointError("the checkpoint is not in embevo's checkpoint format "
                              f"{FORMAT} (damaged, or written by an older embevo)") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        found = state.get("format") if isinstance(state, dict) else None
        raise CheckpointError(f"the checkpoint has format {found!r}; this embevo reads "
                              f"format {FORMAT} only")
    try:
        world = {k: arrays[f"world/{k}"] for k in state["world"]}
        replicates = []
        for b, replicate in enumerate(state["replicates"]):
            robots = []
            for i, robot in enumerate(replicate["robots"]):
                full = dict(robot)
                for key in ROBOT_ARRAYS:
                    stacked = arrays.get(f"replicate/{b}/{key}")
                    full[key] = None if stacked is None else stacked[i]
                robots.append(full)
            replicates.append({"medium": replicate["medium"], "robots": robots})
    except (KeyError, TypeError, IndexError):
        raise CheckpointError("the checkpoint is incomplete (damaged)") from None
    return world, replicates
