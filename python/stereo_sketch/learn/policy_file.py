"""The versioned policy file: Q table, state-space definition and hash, memory table, config,
training metadata; and, for checkpoints, the learner's full state and the transition counts.

The container is an uncompressed ``.npz`` (a zip of ``.npy`` arrays, read with
``allow_pickle=False``) whose ``meta`` member holds UTF-8 JSON. The JSON carries a SHA-256 of
every array, so a flipped byte is caught even where the zip's CRC is not checked. Files are
written to a temporary file in the same directory and renamed over the target, so a crash
leaves either the old file or the new one, never half of one.

A file that is not a policy, is truncated or corrupt (a member that claims compression
included), has another format version, was made for another state space or action set, or
holds a table or metadata this program cannot use (a Q table with NaN, a visits table of
another shape, a ``max_repeats`` that is not an integer ...) raises :class:`PolicyFileError`
(a ``ValueError``) naming the file and the problem: a crafted file is refused when it is read,
not when a step first touches the bad part.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stereo_sketch.actions import HOLD_CAP
from stereo_sketch.learn.cycle_breaker import CycleBreaker
from stereo_sketch.learn.memory import MemoryAugmentedStates
from stereo_sketch.learn.qlearner import QConfig, QLearner
from stereo_sketch.learn.transitions import TransitionModel
from stereo_sketch.paths import write_atomic
from stereo_sketch.status_config import POSITION_BAND, StatusConfig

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
    def position_band(self) -> float:
        """The position class's hysteresis the policy's states were defined with
        (``StatusConfig.position_band``; its default if unsaid)."""
        return float(self.config.get("position_band", POSITION_BAND))

    @property
    def cycle_repeats(self) -> int:
        """How the policy is played (``TrainConfig.cycle_repeats``, :mod:`cycle_breaker`): a
        cycle of holds that has run this many times is left; 0 (files from before the option):
        the plain greedy policy, as their checkpoints were selected."""
        return int(self.config.get("cycle_repeats", 0))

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

    def player(self, cycle_repeats: int | None = None) -> CycleBreaker:
        """The policy as it is played for one episode: greedy, leaving a cycle that has run
        ``cycle_repeats`` times (default: the file's :attr:`cycle_repeats`)."""
        repeats = self.cycle_repeats if cycle_repeats is None else cycle_repeats
        return CycleBreaker(self.q, repeats)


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
    return write_atomic(target, lambda fh: np.savez(fh, **arrays), durable=True)  # type: ignore[arg-type]


#: The members a policy file may hold (``.npy`` each): what each is, its dtype kind and
#: its number of dimensions.
_MEMBERS: dict[str, tuple[str, str, int]] = {
    "q": ("Q table", "f", 2),
    "visits": ("visits table", "i", 2),
    "memory": ("memory table", "i", 2),
    "transition_keys": ("transition counts", "i", 2),
    "transition_counts": ("transition counts", "i", 1),
    "reward_keys": ("reward sums", "i", 2),
    "reward_sums": ("reward sums", "f", 1),
    "transition_shape": ("transition counts", "i", 1),
    "meta": ("metadata", "u", 1),
}
_KINDS = {"f": "floats", "i": "integers", "u": "bytes"}
_TRANSITION_MEMBERS = ("transition_keys", "transition_counts", "reward_keys", "reward_sums")


def _is_int(value: Any) -> bool:
    """A JSON integer (JSON's ``true`` is a Python ``bool``, which ``isinstance(int)`` accepts)."""
    return isinstance(value, int) and not isinstance(value, bool)


def _unzip(source: Path, raw: bytes) -> dict[str, NDArray[Any]]:
    """The arrays of an ``.npz``, every member checked before it is read.

    ``write_policy`` stores its members uncompressed, so a member that claims compression is
    damage (one flipped bit of a zip header's method field) or a file from elsewhere; refusing
    it also means no member can inflate beyond the file's own size.
    """
    if raw[:2] != b"PK":
        raise PolicyFileError(f"{source}: not a policy file (not an .npz archive)")
    arrays: dict[str, NDArray[Any]] = {}
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as z:
            for info in z.infolist():
                name = info.filename.removesuffix(".npy")
                if name not in _MEMBERS or name in arrays or not info.filename.endswith(".npy"):
                    raise PolicyFileError(
                        f"{source}: not a policy file (unexpected member {info.filename!r})"
                    )
                if info.compress_type != zipfile.ZIP_STORED:
                    raise PolicyFileError(
                        f"{source}: corrupt (member {info.filename!r} claims compression "
                        f"method {info.compress_type}; policy files are stored uncompressed)"
                    )
                with z.open(info) as fh:
                    arrays[name] = np.lib.format.read_array(fh, allow_pickle=False)
    except PolicyFileError:
        raise
    except Exception as exc:
        raise PolicyFileError(
            f"{source}: truncated or corrupt ({type(exc).__name__}: {exc})"
        ) from exc
    for name, a in arrays.items():
        what, kind, ndim = _MEMBERS[name]
        if a.dtype.kind != kind or a.ndim != ndim:
            raise PolicyFileError(
                f"{source}: {what} ({name!r}) is a {a.ndim}-d {a.dtype} array, expected "
                f"{ndim}-d {_KINDS[kind]}"
            )
    return arrays


def _meta(source: Path, arrays: dict[str, NDArray[Any]]) -> dict[str, Any]:
    """The JSON metadata, with every key this program reads present and of its type."""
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

    def bad(key: str, what: str) -> PolicyFileError:
        return PolicyFileError(
            f"{source}: metadata {key!r} must be {what}, got {meta.get(key, '(missing)')!r}"
        )

    for key in ("state_space", "checksums"):
        if not isinstance(meta.get(key), dict):
            raise bad(key, "an object")
    for key in ("config", "training", "extra"):
        if not isinstance(meta.setdefault(key, {}), dict):
            raise bad(key, "an object")
    if meta.setdefault("learner", None) is not None and not isinstance(meta["learner"], dict):
        raise bad("learner", "an object or null")
    if not isinstance(meta.get("state_space_hash"), str):
        raise bad("state_space_hash", "a string")
    if not (_is_int(meta.get("n_actions")) and meta["n_actions"] >= 1):
        raise bad("n_actions", "an integer >= 1")
    if not all(isinstance(v, str) for v in meta["checksums"].values()):
        raise bad("checksums", "an object of strings")
    space = meta["state_space"]
    if not (_is_int(space.get("n_states")) and space["n_states"] >= 1):
        raise PolicyFileError(
            f"{source}: metadata state_space.n_states must be an integer >= 1, "
            f"got {space.get('n_states', '(missing)')!r}"
        )
    config = meta["config"]
    if "max_repeats" in config and not (
        _is_int(config["max_repeats"]) and config["max_repeats"] >= 1
    ):
        raise PolicyFileError(
            f"{source}: metadata config.max_repeats must be an integer >= 1, "
            f"got {config['max_repeats']!r}"
        )
    if "cycle_repeats" in config and not (
        _is_int(config["cycle_repeats"]) and config["cycle_repeats"] >= 0
    ):
        raise PolicyFileError(
            f"{source}: metadata config.cycle_repeats must be an integer >= 0, "
            f"got {config['cycle_repeats']!r}"
        )
    if "position_band" in config:
        band = config["position_band"]
        try:
            if isinstance(band, bool) or not isinstance(band, (int, float)):
                raise ValueError(f"need a number, got {band!r}")
            StatusConfig(position_band=float(band))
        except ValueError as exc:
            raise PolicyFileError(
                f"{source}: metadata config.position_band is invalid ({exc})"
            ) from exc
    for phase in ("q", "memory_q"):
        if phase in config:
            try:
                QConfig.from_json(config[phase])
            except (TypeError, ValueError) as exc:
                raise PolicyFileError(
                    f"{source}: metadata config.{phase} is invalid ({exc})"
                ) from exc
    return meta


def _check_tables(
    source: Path, q: NDArray[Any], visits: NDArray[Any], rows: int, n_actions: int
) -> None:
    """The Q table: (rows, n_actions) float64, finite; the visits: the same shape, int64, >= 0."""
    if q.shape != (rows, n_actions):
        raise PolicyFileError(
            f"{source}: Q table shape {q.shape} does not fit its state space "
            f"({rows} states x {n_actions} actions)"
        )
    if q.dtype != np.float64:
        raise PolicyFileError(f"{source}: Q table dtype {q.dtype}, expected float64")
    if not np.isfinite(q).all():
        bad = int(np.count_nonzero(~np.isfinite(q)))
        raise PolicyFileError(f"{source}: Q table has {bad} non-finite values (NaN or inf)")
    if visits.shape != q.shape or visits.dtype != np.int64:
        raise PolicyFileError(
            f"{source}: visits table is {visits.shape} {visits.dtype}, expected {q.shape} int64"
        )
    if (visits < 0).any():
        raise PolicyFileError(f"{source}: visits table has negative counts")


def _transitions(
    source: Path, arrays: dict[str, NDArray[Any]], n_states: int, n_actions: int
) -> TransitionModel | None:
    """The transition counts, when the file has them, checked against the spaces."""
    present = [name for name in (*_TRANSITION_MEMBERS, "transition_shape") if name in arrays]
    if not present:
        return None
    if len(present) != len(_TRANSITION_MEMBERS) + 1:
        raise PolicyFileError(f"{source}: incomplete transition counts ({present})")
    keys, counts = arrays["transition_keys"], arrays["transition_counts"]
    rkeys, rsums = arrays["reward_keys"], arrays["reward_sums"]
    shape = arrays["transition_shape"].tolist()
    if shape != [n_states, n_actions]:
        raise PolicyFileError(f"{source}: transition counts for {shape} states x actions")
    if keys.shape[1:] != (5,) or counts.shape != (len(keys),) or (counts < 0).any():
        raise PolicyFileError(f"{source}: transition counts of shape {keys.shape}/{counts.shape}")
    if rkeys.shape[1:] != (3,) or rsums.shape != (len(rkeys),) or not np.isfinite(rsums).all():
        raise PolicyFileError(f"{source}: reward sums of shape {rkeys.shape}/{rsums.shape}")
    return TransitionModel.from_arrays(arrays)


def read_policy(
    path: str | os.PathLike[str],
    expected_space: dict[str, Any] | None = None,
    expected_actions: int | None = None,
) -> PolicyFile:
    """Read and check a policy file in full; :class:`PolicyFileError` names the file and the
    problem.

    ``expected_space`` must match its state space if given; ``expected_actions`` its action
    count (for this program's state space, :func:`stereo_state_space`, the 9 wheel primitives
    of :mod:`stereo_sketch.actions` whether given or not). Checked besides: the archive
    (members, no compression), every array's checksum, dtype and shape, the Q table's values
    (finite), the visits (same shape, not negative), the memory table, the transition counts,
    the metadata's keys and types, and a checkpoint's learner state.
    """
    source = Path(path)
    try:
        raw = source.read_bytes()
    except FileNotFoundError:
        raise PolicyFileError(f"{source}: no such policy file") from None
    except OSError as exc:
        raise PolicyFileError(f"{source}: cannot read the policy file ({exc})") from exc
    arrays = _unzip(source, raw)
    meta = _meta(source, arrays)
    sums = meta["checksums"]
    if set(sums) != set(arrays):
        raise PolicyFileError(f"{source}: corrupt (members {sorted(arrays)} vs {sorted(sums)})")
    for name, a in arrays.items():
        if _digest(a) != sums[name]:
            raise PolicyFileError(f"{source}: corrupt (checksum of '{name}' does not match)")
    space = meta["state_space"]
    if space_hash(space) != meta["state_space_hash"]:
        raise PolicyFileError(f"{source}: corrupt (state-space hash does not match its definition)")
    if expected_space is not None and space_hash(expected_space) != meta["state_space_hash"]:
        raise PolicyFileError(
            f"{source}: made for another state space ({space.get('name')!r}, "
            f"{space.get('n_states')} states; hash {meta['state_space_hash'][:12]}), expected "
            f"{expected_space.get('name')!r}, {expected_space.get('n_states')} states "
            f"(hash {space_hash(expected_space)[:12]})"
        )
    n_actions: int = meta["n_actions"]
    if expected_actions is None and space_hash(space) == space_hash(stereo_state_space()):
        from stereo_sketch.actions import N_ACTIONS

        expected_actions = N_ACTIONS
    if expected_actions is not None and n_actions != expected_actions:
        raise PolicyFileError(
            f"{source}: made for {n_actions} actions, expected {expected_actions}"
        )
    for name in ("q", "visits"):
        if name not in arrays:
            raise PolicyFileError(f"{source}: not a policy file (no {name!r} member)")
    n_states = int(space["n_states"])
    memory = None
    if "memory" in arrays:
        table = arrays["memory"]
        if table.shape[1:] != (3,):
            raise PolicyFileError(f"{source}: bad memory table (shape {table.shape})")
        if ((table[:, 1] < 0) | (table[:, 1] >= n_states)).any():
            raise PolicyFileError(f"{source}: bad memory table (a context outside the states)")
        try:
            memory = MemoryAugmentedStates.from_array(n_states, table.astype(np.int64))
        except ValueError as exc:
            raise PolicyFileError(f"{source}: bad memory table ({exc})") from exc
    rows = memory.n_augmented if memory is not None else n_states
    q, visits = arrays["q"], arrays["visits"]
    _check_tables(source, q, visits, rows, n_actions)
    transitions = _transitions(source, arrays, n_states, n_actions)
    learner_state = meta["learner"]
    if learner_state is not None:
        try:
            QLearner.from_state(q, visits, learner_state)
        except (KeyError, TypeError, ValueError) as exc:
            raise PolicyFileError(
                f"{source}: bad learner state ({type(exc).__name__}: {exc})"
            ) from exc
    return PolicyFile(
        q=q,
        visits=visits,
        state_space=space,
        n_actions=n_actions,
        memory=memory,
        config=meta["config"],
        training=meta["training"],
        learner_state=learner_state,
        transitions=transitions,
        extra=meta["extra"],
    )
