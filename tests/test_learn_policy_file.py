"""The policy file: round trip with memory, transitions and learner state; a clear error for
a missing, foreign, truncated, corrupt, other-version or other-state-space file."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from stereo_sketch.learn.memory import MemoryAugmentedStates
from stereo_sketch.learn.policy_file import (
    PolicyFile,
    PolicyFileError,
    discrete_state_space,
    read_policy,
    space_hash,
    stereo_state_space,
    write_policy,
)
from stereo_sketch.learn.qlearner import QLearner
from stereo_sketch.learn.transitions import TransitionModel
from tests.learn_envs import GridWorld


def make_file(tmp_path: Path) -> tuple[Path, QLearner, PolicyFile]:
    learner = QLearner(25, 4, seed=5)
    model = TransitionModel(25, 4)
    learner.fit(GridWorld(), episodes=30, transitions=model)
    memory = MemoryAugmentedStates(25, {3: [2, 8]})
    aug = QLearner(memory.n_augmented, 4, seed=5)
    aug.q = memory.warm_start(learner.q)
    policy = PolicyFile.from_learner(
        aug,
        state_space=discrete_state_space(25, "grid"),
        memory=memory,
        config={"alpha": 0.2},
        training={"episodes": 30},
        transitions=model,
        extra={"phase": "memory"},
    )
    path = write_policy(tmp_path / "p.npz", policy)
    return path, aug, policy


def test_round_trip(tmp_path: Path) -> None:
    path, aug, policy = make_file(tmp_path)
    back = read_policy(path, expected_space=discrete_state_space(25, "grid"))
    np.testing.assert_array_equal(back.q, aug.q)
    assert back.memory is not None and back.memory.table == policy.memory.table  # type: ignore[union-attr]
    assert back.config == {"alpha": 0.2} and back.training == {"episodes": 30}
    assert back.extra == {"phase": "memory"}
    assert back.transitions is not None and back.transitions.counts == policy.transitions.counts  # type: ignore[union-attr]
    again = back.to_learner()
    assert again.rng.bit_generator.state == aug.rng.bit_generator.state
    assert again.greedy(3) == back.greedy(3)
    assert not list(tmp_path.glob("*.tmp"))  # the temporary file was renamed


def test_save_and_load_through_the_learner(tmp_path: Path) -> None:
    learner = QLearner(25, 4, seed=1)
    learner.fit(GridWorld(), episodes=20)
    learner.save(tmp_path / "q.npz")
    back = QLearner.load(tmp_path / "q.npz", expected_space=discrete_state_space(25))
    np.testing.assert_array_equal(back.q, learner.q)
    assert back.episodes_done == 20


def test_missing_and_foreign_files(tmp_path: Path) -> None:
    with pytest.raises(PolicyFileError, match="no such policy file"):
        read_policy(tmp_path / "nope.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(PolicyFileError, match="not a policy file"):
        read_policy(tmp_path / "text.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(PolicyFileError, match="not a policy file"):
        read_policy(tmp_path / "other.npz")


@pytest.mark.parametrize("keep", [0.3, 0.9, 0.999])
def test_truncated(tmp_path: Path, keep: float) -> None:
    path, _, _ = make_file(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(PolicyFileError, match="truncated or corrupt"):
        read_policy(path)


def test_flipped_byte_in_the_q_table(tmp_path: Path) -> None:
    path, _, _ = make_file(tmp_path)
    # Rewrite the zip with one changed Q value and valid CRCs: only the checksum catches it.
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    q = bytearray(members["q.npy"])
    q[-3] ^= 0x40
    members["q.npy"] = bytes(q)
    with zipfile.ZipFile(path, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)
    with pytest.raises(PolicyFileError, match="checksum of 'q'"):
        read_policy(path)


def test_raw_corruption_is_caught(tmp_path: Path) -> None:
    path, _, _ = make_file(tmp_path)
    data = bytearray(path.read_bytes())
    data[len(data) // 3] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(PolicyFileError, match=r"corrupt"):
        read_policy(path)


def _rewrite_meta(path: Path, edit: dict[str, object]) -> None:
    """Change the JSON metadata and rewrite the zip with valid CRCs (a deliberate edit)."""
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    meta = json.loads(np.load(io.BytesIO(members["meta.npy"])).tobytes().decode())
    meta.update(edit)
    buf = io.BytesIO()
    np.save(buf, np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))
    members["meta.npy"] = buf.getvalue()
    with zipfile.ZipFile(path, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)


def test_other_version_and_other_state_space(tmp_path: Path) -> None:
    path, _, _ = make_file(tmp_path)
    with pytest.raises(PolicyFileError, match="another state space"):
        read_policy(path, expected_space=stereo_state_space())
    _rewrite_meta(path, {"version": 99})
    with pytest.raises(PolicyFileError, match="format version 99"):
        read_policy(path)
    path, _, _ = make_file(tmp_path)
    _rewrite_meta(path, {"state_space": discrete_state_space(26, "grid")})
    with pytest.raises(PolicyFileError, match="state-space hash"):
        read_policy(path)


def test_state_space_hash_is_stable() -> None:
    space = stereo_state_space()
    assert space["n_states"] == 1444 and len(space["image_statuses"]) == 38
    assert space_hash(space) == space_hash(json.loads(json.dumps(space)))
    assert space_hash(space) != space_hash(discrete_state_space(1444))


def test_shape_mismatch_is_refused_on_write(tmp_path: Path) -> None:
    learner = QLearner(10, 4)
    policy = PolicyFile.from_learner(learner, state_space=discrete_state_space(12))
    with pytest.raises(ValueError, match="does not fit"):
        write_policy(tmp_path / "x.npz", policy)
