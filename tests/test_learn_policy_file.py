"""The policy file: round trip with memory, transitions and learner state; a clear error for
a missing, foreign, truncated, corrupt, other-version or other-state-space file."""

from __future__ import annotations

import io
import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from stereo_sketch.actions import N_ACTIONS
from stereo_sketch.learn.memory import MemoryAugmentedStates
from stereo_sketch.learn.policy_file import (
    PolicyFile,
    PolicyFileError,
    _digest,
    discrete_state_space,
    read_policy,
    space_hash,
    stereo_state_space,
    write_policy,
)
from stereo_sketch.learn.qlearner import QLearner
from stereo_sketch.learn.transitions import TransitionModel
from stereo_sketch.states import N_STATES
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


def test_save_and_load_a_learner(tmp_path: Path) -> None:
    learner = QLearner(25, 4, seed=1)
    learner.fit(GridWorld(), episodes=20)
    write_policy(tmp_path / "q.npz", PolicyFile.from_learner(learner))
    back = read_policy(tmp_path / "q.npz", expected_space=discrete_state_space(25)).to_learner()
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


def _rewrite_meta(path: Path, edit: dict[str, object], remove: list[str] | None = None) -> None:
    """Change the JSON metadata and rewrite the zip with valid CRCs (a deliberate edit)."""
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    meta = json.loads(np.load(io.BytesIO(members["meta.npy"])).tobytes().decode())
    meta.update(edit)
    for key in remove or []:
        del meta[key]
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


# ------------------------------------------------------------- crafted files (issue 16)


def stereo_file(tmp_path: Path, **edit: object) -> Path:
    """A well-formed policy for this program's state space, with ``edit`` applied to the
    PolicyFile before it is written (write_policy computes valid checksums for anything)."""
    learner = QLearner(N_STATES, N_ACTIONS)
    policy = PolicyFile.from_learner(
        learner, state_space=stereo_state_space(), config={"max_repeats": 20}, checkpoint=False
    )
    for name, value in edit.items():
        setattr(policy, name, value)
    return write_policy(tmp_path / "crafted.npz", policy)


def test_a_well_formed_stereo_policy_reads(tmp_path: Path) -> None:
    back = read_policy(stereo_file(tmp_path), expected_space=stereo_state_space())
    assert back.q.shape == (N_STATES, N_ACTIONS) and back.max_repeats == 20


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_q_table_with_non_finite_values_is_refused(tmp_path: Path, bad: float) -> None:
    q = np.zeros((N_STATES, N_ACTIONS))
    q[7, 3] = bad
    path = stereo_file(tmp_path, q=q)
    with pytest.raises(PolicyFileError, match=r"crafted.npz: Q table has 1 non-finite"):
        read_policy(path, expected_space=stereo_state_space())


def test_an_all_nan_q_table_is_refused(tmp_path: Path) -> None:
    path = stereo_file(tmp_path, q=np.full((N_STATES, N_ACTIONS), np.nan))
    with pytest.raises(PolicyFileError, match="non-finite"):
        read_policy(path, expected_space=stereo_state_space())


def test_a_table_for_another_action_set_is_refused(tmp_path: Path) -> None:
    path = stereo_file(
        tmp_path,
        q=np.zeros((N_STATES, 4)),
        visits=np.zeros((N_STATES, 4), dtype=np.int64),
        n_actions=4,
    )
    # This program's state space goes with its 9 wheel primitives, asked or not.
    with pytest.raises(PolicyFileError, match="made for 4 actions, expected 9"):
        read_policy(path, expected_space=stereo_state_space())
    with pytest.raises(PolicyFileError, match="made for 4 actions, expected 9"):
        read_policy(path)
    # Another program's space may have any action count, but not another than asked for.
    other = QLearner(25, 4)
    small = write_policy(tmp_path / "grid.npz", PolicyFile.from_learner(other))
    assert read_policy(small).n_actions == 4
    with pytest.raises(PolicyFileError, match="made for 4 actions, expected 5"):
        read_policy(small, expected_actions=5)


@pytest.mark.parametrize(
    "visits",
    [
        np.zeros((N_STATES - 1, N_ACTIONS), dtype=np.int64),
        np.zeros((N_STATES, N_ACTIONS), dtype=np.float64),
        np.full((N_STATES, N_ACTIONS), -1, dtype=np.int64),
    ],
    ids=["shape", "dtype", "negative"],
)
def test_a_bad_visits_table_is_refused(tmp_path: Path, visits: np.ndarray) -> None:
    path = stereo_file(tmp_path)
    _replace_member(path, "visits", visits)
    with pytest.raises(PolicyFileError, match="visits table"):
        read_policy(path, expected_space=stereo_state_space())


def test_a_q_table_of_another_dtype_is_refused(tmp_path: Path) -> None:
    path = stereo_file(tmp_path)
    _replace_member(path, "q", np.zeros((N_STATES, N_ACTIONS), dtype=np.float32))
    with pytest.raises(PolicyFileError, match="Q table dtype float32, expected float64"):
        read_policy(path)


def _replace_member(path: Path, name: str, array: np.ndarray) -> None:
    """Swap one array and fix its checksum: a deliberate, self-consistent edit."""
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    meta = json.loads(np.load(io.BytesIO(members["meta.npy"])).tobytes().decode())
    meta["checksums"][name] = _digest(array)
    for member, value in ((f"{name}.npy", array), ("meta.npy", None)):
        buf = io.BytesIO()
        if value is None:
            value = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        np.save(buf, value)
        members[member] = buf.getvalue()
    with zipfile.ZipFile(path, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ({"state_space": None}, "metadata 'state_space' must be an object"),
        ({"n_actions": None}, "metadata 'n_actions' must be an integer >= 1"),
        ({"n_actions": "9"}, "metadata 'n_actions' must be an integer >= 1"),
        ({"n_actions": True}, "metadata 'n_actions' must be an integer >= 1"),
        ({"checksums": None}, "metadata 'checksums' must be an object"),
        ({"config": []}, "metadata 'config' must be an object"),
        ({"training": "x"}, "metadata 'training' must be an object"),
        ({"learner": 3}, "metadata 'learner' must be an object or null"),
        ({"config": {"max_repeats": "20"}}, "config.max_repeats must be an integer >= 1"),
        ({"config": {"max_repeats": 0}}, "config.max_repeats must be an integer >= 1"),
        ({"config": {"cycle_repeats": -1}}, "config.cycle_repeats must be an integer >= 0"),
        ({"config": {"cycle_repeats": True}}, "config.cycle_repeats must be an integer >= 0"),
        ({"config": {"position_band": "0"}}, "config.position_band is invalid"),
        ({"config": {"position_band": 0.5}}, "config.position_band is invalid"),
        ({"config": {"position_band": -0.01}}, "config.position_band is invalid"),
        ({"config": {"q": {"alpha": "x"}}}, "config.q is invalid"),
        ({"config": {"memory_q": {"nope": 1}}}, "config.memory_q is invalid"),
    ],
)
def test_metadata_keys_must_be_present_and_typed(
    tmp_path: Path, edit: dict[str, object], message: str
) -> None:
    path = stereo_file(tmp_path)
    removed = {k: v for k, v in edit.items() if v is None}
    _rewrite_meta(path, {k: v for k, v in edit.items() if v is not None}, remove=list(removed))
    with pytest.raises(PolicyFileError, match=re.escape(message)) as caught:
        read_policy(path, expected_space=stereo_state_space())
    assert str(caught.value).startswith(str(path))


def test_a_missing_state_space_size_is_refused(tmp_path: Path) -> None:
    path = stereo_file(tmp_path)
    space = {"name": "x"}
    _rewrite_meta(path, {"state_space": space, "state_space_hash": space_hash(space)})
    with pytest.raises(PolicyFileError, match=r"state_space.n_states must be an integer"):
        read_policy(path)


def _central_method_offsets(data: bytes) -> list[int]:
    """Where each central-directory entry keeps its compression method (2 bytes)."""
    out, at = [], data.find(b"PK\x01\x02")
    while at >= 0:
        out.append(at + 10)
        at = data.find(b"PK\x01\x02", at + 4)
    return out


@pytest.mark.parametrize("bit", [0, 1, 3], ids=["shrink", "reduce", "deflate"])
def test_a_flipped_compression_method_bit_is_a_policy_file_error(tmp_path: Path, bit: int) -> None:
    path = stereo_file(tmp_path)
    data = bytearray(path.read_bytes())
    for at in _central_method_offsets(bytes(data)):  # every member's entry, or only the first
        data[at] ^= 1 << bit
        break
    path.write_bytes(bytes(data))
    with pytest.raises(PolicyFileError, match=r"crafted.npz: corrupt .*compression method"):
        read_policy(path)


@pytest.mark.slow
def test_every_single_byte_flip_is_a_policy_file_error_or_harmless(tmp_path: Path) -> None:
    """Hostile bytes: a flip anywhere in the archive's headers and tables reads or is refused
    with PolicyFileError, never another exception."""
    _, _, policy = make_file(tmp_path)  # small, with every kind of member
    policy.learner_state = None  # (its parsing is tested apart; it is slow to repeat)
    path = write_policy(tmp_path / "flips.npz", policy)
    good = path.read_bytes()
    rng = np.random.default_rng(3)
    # The headers (every local and central entry, the end record) and a sample elsewhere.
    spots = {i for sig in (b"PK\x03\x04", b"PK\x01\x02", b"PK\x05\x06") for i in _all(good, sig)}
    places = sorted({j for i in spots for j in range(i, min(i + 30, len(good)))})
    places += rng.integers(0, len(good), 100).tolist()
    for i in places:
        data = bytearray(good)
        data[i] ^= 1 << (3 * i % 8)  # one bit per byte, every bit position in turn
        path.write_bytes(bytes(data))
        try:
            read_policy(path)
        except PolicyFileError:
            pass


def _all(data: bytes, sig: bytes) -> list[int]:
    out, at = [], data.find(sig)
    while at >= 0:
        out.append(at)
        at = data.find(sig, at + 1)
    return out


def test_a_compressed_member_is_refused(tmp_path: Path) -> None:
    path = stereo_file(tmp_path)
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for n, b in members.items():
            z.writestr(n, b)
    with pytest.raises(PolicyFileError, match="claims compression method 8"):
        read_policy(path)


def test_a_bad_memory_table_is_refused(tmp_path: Path) -> None:
    path, _, _ = make_file(tmp_path)
    _replace_member(path, "memory", np.array([[3, 99, 25]], dtype=np.int64))
    with pytest.raises(PolicyFileError, match="a context outside the states"):
        read_policy(path)
    _replace_member(path, "memory", np.array([[3, 2]], dtype=np.int64))
    with pytest.raises(PolicyFileError, match=r"bad memory table \(shape"):
        read_policy(path)


def test_bad_transition_counts_and_learner_state_are_refused(tmp_path: Path) -> None:
    path, _, _ = make_file(tmp_path)
    _replace_member(path, "transition_shape", np.array([25, 5], dtype=np.int64))
    with pytest.raises(PolicyFileError, match="transition counts for"):
        read_policy(path)
    path, _, _ = make_file(tmp_path)
    _rewrite_meta(path, {"learner": {"config": {}}})
    with pytest.raises(PolicyFileError, match="bad learner state"):
        read_policy(path)
