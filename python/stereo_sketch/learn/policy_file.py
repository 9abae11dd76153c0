"""The versioned policy file: Q table, state-space definition and hash, memory table, config,
training metadata; and, for checkpoints, the learner's full state and the transition counts.

The container is an uncompressed ``.npz`` (a zip of ``.npy`` arrays, read with
``allow_pickle=False``) whose ``meta`` member holds UTF-8 JSON. The JSON carries a SHA-256 of
every array, so a flipped byte is caught even where the zip's CRC is not checked. Files are
written to a temporary file in the same directory and renamed over the target, so a crash
leaves either the old file or the new one, never half of one.

A file that is not a policy, is truncated or corrupt, has another format version, or was made
for another state space raises :class:`PolicyFileError` with a message that says which.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stereo_sketch.actions import HOLD_CAP
from stereo_sketch.learn.memory import MemoryAugmentedStates
from stereo_sketch.learn.qlearner import QLearner
from stereo_sketch.learn.transitions import TransitionModel

FORMAT = "stereo-sketch-policy"
VERSION = 1


class PolicyFileError(ValueError):
    """A policy file that cannot be used, with the reason."""


def stereo_state_space() -> dict[str, Any]:
    """The definition of :mod:`stereo_sketch.states` as data (what the hash covers)."""
    from stereo_sketch.states import GOAL_ID, N_IMAGE_STATUSES, N_STATES, ImageStatus

    return {
        "name": "stereo-sketch-states",
        "n_states": N_STATES,
        "id": "n_image_statuses * left.index + right.index",
        "image_statuses": [ImageStatus.from_index(i).short for i in range(N_IMAGE_STATUSES)],
        "goal": GOAL_ID,
    }


def discrete_state_space(n_states: int, name: str = "discrete") -> dict[str, Any]:
    """A plain Discrete space's definition, for envs other than ours."""
    return {"name": name, "n_states": n_states}


def space_hash(space: dict[str, Any]) -> str:
    """SHA-256 of the canonical JSON of a state-space definition."""
    text = json.dumps(space, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _digest(a: NDArray[Any]) -> str:
    h = hashlib.sha256()
    h.update(str(a.dtype).encode())
    h.update(repr(a.shape).encode())
    h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


@dataclass(slots=True)
class PolicyFile:
    """Everything a policy (or a checkpoint) file holds.

    Attributes:
        q: the Q table over the (augmented) state space.
        visits: the update counts, same shape.
        state_space: the plain state-space definition; its hash is checked on load.
        n_actions: the Discrete action size.
        memory: the hidden-state memory table, or None for a plain policy.
        config: the run's configuration (learner, env, detection ...), JSON-ready.
        training: metadata (episodes, seconds, seed, versions ...), JSON-ready.
        learner_state: the learner's state (:meth:`QLearner.state_dict`) for exact resumes.
        transitions: the transition counts, when kept.
        extra: any further JSON-ready data (a checkpoint's phase, ...).
    """

    q: NDArray[np.float64]
    visits: NDArray[np.int64]
    state_space: dict[str, Any]
    n_actions: int
    memory: MemoryAugmentedStates | None = None
    config: dict[str, Any] = field(default_factory=dict)
    training: dict[str, Any] = field(default_factory=dict)
    learner_state: dict[str, Any] | None = None
    transitions: TransitionModel | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_learner(
        cls,
        learner: QLearner,
        state_space: dict[str, Any] | None = None,
        memory: MemoryAugmentedStates | None = None,
        config: dict[str, Any] | None = None,
        training: dict[str, Any] | None = None,
        transitions: TransitionModel | None = None,
        extra: dict[str, Any] | None = None,
        checkpoint: bool = True,
    ) -> PolicyFile:
        """Wrap a learner; the plain space defaults to a Discrete one of its size."""
        plain = memory.n_states if memory is not None else learner.n_states
        return cls(
            q=learner.q,
            visits=learner.visits,
            state_space=state_space or discrete_state_space(plain),
            n_actions=learner.n_actions,
            memory=memory,
            config=dict(config or {}),
            training=dict(training or {}),
            learner_state=learner.state_dict() if checkpoint else None,
            transitions=transitions,
            extra=dict(extra or {}),
        )

    @property
    def max_repeats(self) -> int:
        """The cap (primitives) on a held action the policy was trained with (``HOLD_CAP`` if
        unsaid)."""
        return int(self.config.get("max_repeats", HOLD_CAP))

    @property
    def cap_renews_context(self) -> bool:
        """Whether its memory was learned with ``QConfig.cap_renews_context``: after a capped
        hold the state is its own context (the memory-phase learner's setting; False for files
        from before the option)."""
        learner = self.config.get("memory_q") or self.config.get("q") or {}
        return bool(learner.get("cap_renews_context", False))

    @property
    def n_states(self) -> int:
        """The plain state count."""
        return int(self.state_space["n_states"])

    def to_learner(self) -> QLearner:
        """A learner with this Q table (and its full state when the file has it)."""
        if self.learner_state is not None:
            return QLearner.from_state(self.q, self.visits, self.learner_state)
        out = QLearner(self.q.shape[0], self.q.shape[1])
        out.q = self.q.copy()
        out.visits = self.visits.copy()
        return out

    def greedy(self, augmented_state: int) -> int:
        """The greedy action of a state (lowest index on ties)."""
        return int(np.argmax(self.q[augmented_state]))


def write_policy(path: str | os.PathLike[str], policy: PolicyFile) -> Path:
    """Write ``policy`` atomically; returns the path."""
    target = Path(path)
    arrays: dict[str, NDArray[Any]] = {
        "q": np.asarray(policy.q, dtype=np.float64),
        "visits": np.asarray(policy.visits, dtype=np.int64),
    }
    if policy.memory is not None:
        arrays["memory"] = policy.memory.to_array()
    if policy.transitions is not None:
        arrays.update(policy.transitions.to_arrays())
    expected_rows = policy.memory.n_augmented if policy.memory is not None else policy.n_states
    if arrays["q"].shape != (expected_rows, policy.n_actions):
        raise ValueError(
            f"Q table shape {arrays['q'].shape} does not fit {expected_rows} states "
            f"x {policy.n_actions} actions"
        )
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "state_space": policy.state_space,
        "state_space_hash": space_hash(policy.state_space),
        "n_actions": policy.n_actions,
        "config": policy.config,
        "training": policy.training,
        "learner": policy.learner_state,
        "extra": policy.extra,
        "checksums": {name: _digest(a) for name, a in arrays.items()},
    }
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=target.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)  # type: ignore[arg-type]
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return target


def read_policy(
    path: str | os.PathLike[str], expected_space: dict[str, Any] | None = None
) -> PolicyFile:
    """Read and check a policy file; ``expected_space`` must match its state space if given."""
    source = Path(path)
    try:
        raw = source.read_bytes()
    except FileNotFoundError:
        raise PolicyFileError(f"{source}: no such policy file") from None
    except OSError as exc:
        raise PolicyFileError(f"{source}: cannot read the policy file ({exc})") from exc
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        hint = "truncated or corrupt" if raw[:2] == b"PK" else "not a policy file"
        raise PolicyFileError(f"{source}: {hint} ({type(exc).__name__}: {exc})") from exc
    if "meta" not in arrays:
        raise PolicyFileError(f"{source}: not a policy file (no 'meta' member)")
    try:
        meta = json.loads(arrays.pop("meta").tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PolicyFileError(f"{source}: corrupt metadata ({exc})") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise PolicyFileError(f"{source}: not a {FORMAT} file")
    if meta.get("version") != VERSION:
        raise PolicyFileError(
            f"{source}: format version {meta.get('version')!r}, this program reads {VERSION}"
        )
    sums = meta.get("checksums", {})
    if set(sums) != set(arrays):
        raise PolicyFileError(f"{source}: corrupt (members {sorted(arrays)} vs {sorted(sums)})")
    for name, a in arrays.items():
        if _digest(a) != sums[name]:
            raise PolicyFileError(f"{source}: corrupt (checksum of '{name}' does not match)")
    space = meta["state_space"]
    if space_hash(space) != meta.get("state_space_hash"):
        raise PolicyFileError(f"{source}: corrupt (state-space hash does not match its definition)")
    if expected_space is not None and space_hash(expected_space) != meta["state_space_hash"]:
        raise PolicyFileError(
            f"{source}: made for another state space ({space.get('name')!r}, "
            f"{space.get('n_states')} states; hash {meta['state_space_hash'][:12]}), expected "
            f"{expected_space.get('name')!r}, {expected_space.get('n_states')} states "
            f"(hash {space_hash(expected_space)[:12]})"
        )
    n_states = int(space["n_states"])
    memory = None
    if "memory" in arrays:
        try:
            memory = MemoryAugmentedStates.from_array(n_states, arrays["memory"])
        except ValueError as exc:
            raise PolicyFileError(f"{source}: bad memory table ({exc})") from exc
    transitions = None
    if "transition_keys" in arrays:
        transitions = TransitionModel.from_arrays(arrays)
    rows = memory.n_augmented if memory is not None else n_states
    q = arrays["q"]
    if q.shape != (rows, int(meta["n_actions"])):
        raise PolicyFileError(f"{source}: Q table shape {q.shape} does not fit its state space")
    return PolicyFile(
        q=q,
        visits=arrays["visits"],
        state_space=space,
        n_actions=int(meta["n_actions"]),
        memory=memory,
        config=meta.get("config", {}),
        training=meta.get("training", {}),
        learner_state=meta.get("learner"),
        transitions=transitions,
        extra=meta.get("extra", {}),
    )
