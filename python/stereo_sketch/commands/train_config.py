"""The ``train`` run's configuration: the dataclass, its TOML file and its command-line flags.

Each default is written once, in the dataclasses (:class:`TrainConfig`, ``QConfig``,
``CurriculumConfig``, ``DetectionConfig``). A run's configuration is the defaults, then the
``--config`` file over them, then the flags given on the command line over that: the flags'
argparse defaults are None ("not given"), and ``--help`` shows the dataclass defaults.

The file is TOML, read as the robot's config is (``robot/config.py``): top-level keys for
:class:`TrainConfig`'s own fields, tables ``[q]``, ``[memory_q]``, ``[curriculum]`` and
``[detection]`` for the nested ones, each key a field name; an unknown key, a wrong type or a
value out of range is a :class:`TrainConfigError` naming the file, the table and the key.
"""

from __future__ import annotations

import argparse
import dataclasses
import tomllib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from stereo_sketch.actions import HOLD_CAP
from stereo_sketch.commands.args import (
    finite_float,
    non_negative_int,
    positive_float,
    positive_int,
)
from stereo_sketch.config_types import check_types
from stereo_sketch.experiments.curriculum import CurriculumConfig
from stereo_sketch.learn.cycle_breaker import CYCLE_REPEATS
from stereo_sketch.learn.qconfig import QConfig
from stereo_sketch.learn.transitions import DetectionConfig
from stereo_sketch.paths import read_config_text
from stereo_sketch.sim.scenarios import SCENARIOS
from stereo_sketch.status_config import POSITION_BAND, StatusConfig

MEMORY_FOR = ("confirmed", "candidates")
OBS_MODES = ("oracle", "vision")
#: The memory phase's ε starts at most here (a flag's ε start is capped for it).
MEMORY_EPSILON_START = 0.2


def phase_learner(epsilon_start: float, decay_episodes: int, prior_visits: int = 0) -> QConfig:
    """A phase's default learner: α 0.1 and γ 0.98 per primitive (semi-Markov), Sarsa(λ = 0.9)
    traces, and a capped hold renewing the context, in both phases, which differ only in how
    much and how long they explore.

    Why not the paper's one-step Q-learning: it never learned the far starts (0 of 100 held-out
    layouts, docs/learning.md); its greedy policy loops between aliased states, whose values
    bootstrap from situations where the same action does lead on. The traces back up what the
    episode really returned instead, and with the context renewed by a capped hold the memory
    tells "just lost the target" from "driven on blind for a hold", which getting round an
    obstacle needs. Steps by visits (``alpha_by_visits``): a rarely taken action, backing up
    above all, is valued at the mean of its returns rather than at a fraction of it; the memory
    phase passes ``prior_visits=1``, so its warm values count as one return instead of being
    replaced by the first (docs/learning.md). ``trace_lambda=0``, ``cap_renews_context=False``
    and ``alpha_by_visits=False`` give the paper's learner.
    """
    return QConfig(
        alpha=0.1,
        gamma=0.98,
        discount_per_primitive=True,
        epsilon_start=epsilon_start,
        epsilon_end=0.05,
        epsilon_decay_episodes=decay_episodes,
        temperature_decay_episodes=decay_episodes,
        trace_lambda=0.9,
        trace="sarsa",
        cap_renews_context=True,
        alpha_by_visits=True,
        prior_visits=prior_visits,
    )


@dataclass(frozen=True, slots=True)
class TrainConfig:
    """One training run.

    Attributes:
        scenario: the level the layouts are drawn from.
        obs_mode: ``oracle`` or ``vision``.
        seed: fixes every layout and every exploration draw.
        episodes, steps: the plain phase's budget (exactly one is set). The default, 2 500
            plain and 4 133 memory episodes, is the 6 633 episodes a 10-minute box (CPU time of
            one core of this project's machine, 0.6 of it for the plain phase) bought seed 0 in
            the 8 x 8 m room, moved towards the memory phase, where the far starts are learned:
            it took seed 0 from 0.80 to 0.88 success from the own starts and collisions from
            0.20 to 0.06, in 505 CPU s (docs/learning.md). ``episodes=3_792,
            memory_episodes=2_841`` is the earlier split.
        memory_episodes: the memory phase's length (0 skips it).
        max_repeats: the cap of the held action (primitives).
        episode_primitives: the training episodes' step limit (primitives before truncation;
            None: the env's own, 500, which evaluation always uses). A shorter limit ends the
            wandering episodes sooner, so a budget buys more episodes per CPU second; the
            truncation is bootstrapped, so it does not teach that wandering ends badly.
        position_band: the position class's hysteresis (``StatusConfig.position_band``) of the
            env's oracle, and of its vision in vision mode. Part of the state's definition, so the
            policy file records it (this config) and evaluating the policy uses the same
            (``commands/common.policy_env``).
        checkpoint_every: episodes between checkpoints.
        max_minutes: a time box for the whole run: each phase ends at the first episode
            boundary after its share of the run's CPU time (this process's and its actors'; so
            a busy machine changes the wall time, not what the box buys; a time-boxed run is
            still not reproducible, a budget in episodes or steps is). The budgets still bound
            it.
        memory_share: the memory phase's share of ``max_minutes``: 0.6, the share of CPU time
            the default budget's memory phase took (0.56, 0.60 and 0.61 in three seed-0 runs,
            docs/learning.md), so that a box of the default run's length splits as it does.
        curriculum: learn from easy missions first.
        q: the plain phase's learner.
        memory_q: the memory phase's learner (its schedule counts from the phase's start).
        curriculum_config: the easy-missions schedule.
        detection: the hidden-state thresholds.
        memory_for: which hidden states get a memory: ``"confirmed"`` (those whose context
            dependence one memory removes) or ``"candidates"`` (every state whose successor
            depends on the context, as the paper allocates "one memory to each candidate";
            a state needing a longer history then still gets the one).
        workers: actor processes (1: the online learner in this process, no actors;
            ``learn/actors.py`` says what more of them change).
        sync_every: with workers > 1, episodes each actor plays on one snapshot of the tables.
        select_every: checkpoint selection: every that many memory-phase episodes (and at its
            end) the greedy policy is scored on ``select_layouts`` validation layouts of the
            run's seed, own and easy starts (``experiments/selection.py``; never the held-out
            set), and ``policy.npz`` is the best one (``policy_last.npz`` the final table).
            0 (the default): no selection, ``policy.npz`` is the final table.
        select_layouts: the validation layouts of each kind (own starts, easy starts).
        cycle_repeats: how the greedy policy is played (``learn/cycle_breaker.py``): a cycle
            of holds that has run this many times is left by the next-best action (0: the
            plain greedy policy, the paper's). The checkpoint selection plays it so, and the
            policy file records it, so that evaluation, ``episode`` and the robot play the
            policy as it was selected.
    """

    scenario: str = "paper"
    obs_mode: str = "oracle"
    seed: int = 0
    episodes: int | None = 2_500
    steps: int | None = None
    memory_episodes: int = 4_133
    max_repeats: int = HOLD_CAP
    episode_primitives: int | None = None
    position_band: float = POSITION_BAND
    checkpoint_every: int = 1_000
    max_minutes: float | None = None
    memory_share: float = 0.6
    curriculum: bool = True
    # ε falls over 6 000 episodes: after the 2 500 plain episodes it is near 0.20, and the memory
    # phase starts its own schedule at 0.2 (a plain schedule of 15 000 episodes left 0.24 after
    # 3 792, and the greedy policy wandered; docs/learning.md).
    q: QConfig = field(default_factory=lambda: phase_learner(0.3, 6_000))
    memory_q: QConfig = field(
        default_factory=lambda: phase_learner(MEMORY_EPSILON_START, 3_000, prior_visits=1)
    )
    curriculum_config: CurriculumConfig = field(default_factory=CurriculumConfig)
    detection: DetectionConfig = field(default_factory=DetectionConfig)
    memory_for: str = "candidates"
    workers: int = 1
    sync_every: int = 10
    select_every: int = 0
    select_layouts: int = 40
    cycle_repeats: int = CYCLE_REPEATS

    def __post_init__(self) -> None:
        check_types(self)
        if (self.episodes is None) == (self.steps is None):
            raise ValueError("give exactly one of episodes and steps")
        if not 0.0 <= self.memory_share < 1.0:
            raise ValueError(f"memory_share must be in [0, 1), got {self.memory_share}")
        if self.memory_for not in MEMORY_FOR:
            raise ValueError(f"memory_for must be one of {MEMORY_FOR}, got {self.memory_for!r}")
        if self.obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {self.obs_mode!r}")
        for name in ("episodes", "steps", "episode_primitives"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        if self.select_every < 0:
            raise ValueError(
                f"select_every must be >= 0 (0: no selection), got {self.select_every}"
            )
        for name in ("max_repeats", "checkpoint_every", "workers", "sync_every", "select_layouts"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.cycle_repeats < 0:
            raise ValueError(f"cycle_repeats must be >= 0 (0: off), got {self.cycle_repeats}")
        if self.memory_episodes < 0:
            raise ValueError(f"memory_episodes must be >= 0, got {self.memory_episodes}")
        if self.max_minutes is not None and not 0.0 < self.max_minutes < float("inf"):
            raise ValueError(f"max_minutes must be a finite number > 0, got {self.max_minutes}")
        if self.scenario not in SCENARIOS:
            raise ValueError(f"scenario must be one of {SCENARIOS}")
        StatusConfig(position_band=self.position_band)  # its own range check

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (stored in every policy and checkpoint file)."""
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> TrainConfig:
        """The inverse of :meth:`to_json`."""
        d = dict(d)
        return cls(
            **{
                **d,
                "q": QConfig(**d["q"]),
                "memory_q": QConfig(**d["memory_q"]),
                "curriculum_config": CurriculumConfig(**d["curriculum_config"]),
                "detection": DetectionConfig(**d["detection"]),
            }
        )


class TrainConfigError(ValueError):
    """A ``--config`` file that cannot be used, with the file and the key at fault."""


#: The file's tables: table name → the TrainConfig field it sets.
TABLES = {
    "q": "q",
    "memory_q": "memory_q",
    "curriculum": "curriculum_config",
    "detection": "detection",
}


def parse_train_config(text: str, source: str = "<config>") -> TrainConfig:
    """A :class:`TrainConfig` from a TOML file's text (defaults for the keys it leaves out)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TrainConfigError(f"{source}: not valid TOML ({exc})") from None
    base = TrainConfig()
    own = {f.name for f in dataclasses.fields(TrainConfig)} - set(TABLES.values())
    top: dict[str, Any] = {}
    nested: dict[str, Any] = {}
    for key, value in data.items():
        if key in TABLES:
            if not isinstance(value, dict):
                raise TrainConfigError(f"{source}: {key} must be a table ([{key}])")
            sub = getattr(base, TABLES[key])
            known = {f.name for f in dataclasses.fields(sub)}
            for k in value:
                if k not in known:
                    raise TrainConfigError(
                        f"{source}: [{key}] unknown key {k!r} (known: {', '.join(sorted(known))})"
                    )
            try:
                nested[TABLES[key]] = dataclasses.replace(sub, **value)
            except (TypeError, ValueError) as exc:
                raise TrainConfigError(f"{source}: [{key}] {exc}") from None
        elif key in own:
            top[key] = value
        else:
            known_all = sorted(own | {f"[{t}]" for t in TABLES})
            raise TrainConfigError(f"{source}: unknown key {key!r} (known: {', '.join(known_all)})")
    if "steps" in top and "episodes" not in top:
        top["episodes"] = None
    try:
        return dataclasses.replace(base, **top, **nested)
    except (TypeError, ValueError) as exc:
        raise TrainConfigError(f"{source}: {exc}") from None


def load_train_config(path: str | Path) -> TrainConfig:
    """Read and check a ``--config`` file."""
    p = Path(path)
    text = read_config_text(p, TrainConfigError)
    return parse_train_config(text, str(p))


BOTH = ("q", "memory_q")


@dataclass(frozen=True, slots=True)
class Flag:
    """A command-line flag and the config fields it sets.

    ``fields`` are dotted paths into :class:`TrainConfig` (``"q.alpha"``); the first one's
    default is the flag's. ``kind``: an argparse type, ``bool`` for ``--x/--no-x``, or None for
    a string from ``choices``."""

    name: str
    fields: tuple[str, ...]
    help: str
    kind: Callable[[str], Any] | type[bool] | None = None
    choices: tuple[str, ...] | None = None


def _both(*names: str) -> tuple[str, ...]:
    return tuple(f"{table}.{n}" for n in names for table in BOTH)


FLAGS = (
    Flag("--scenario", ("scenario",), "the level the layouts are drawn from", choices=SCENARIOS),
    Flag("--memory-episodes", ("memory_episodes",), "episodes with memory", non_negative_int),
    Flag(
        "--memory-epsilon-decay",
        ("memory_q.epsilon_decay_episodes", "memory_q.temperature_decay_episodes"),
        "ε decay of the memory phase",
        non_negative_int,
    ),
    Flag("--obs-mode", ("obs_mode",), "what the learner sees", choices=OBS_MODES),
    Flag("--seed", ("seed",), "fixes every layout and exploration draw", int),
    Flag("--checkpoint-every", ("checkpoint_every",), "episodes per checkpoint", positive_int),
    Flag("--alpha", _both("alpha"), "learning rate (both phases)", finite_float),
    Flag(
        "--alpha-by-visits",
        _both("alpha_by_visits"),
        "a pair's n-th update steps max(alpha, 1/n): its first returns are averaged (both "
        "phases; the default); --no-alpha-by-visits steps alpha from the first update",
        bool,
    ),
    Flag(
        "--warm-visits",
        ("memory_q.prior_visits",),
        "with --alpha-by-visits, the memory phase's warm values count as this many returns: "
        "a pair's n-th update there steps max(alpha, 1/(n + K)) (default 1; 0: the first "
        "return replaces the warm value)",
        non_negative_int,
    ),
    Flag("--gamma", _both("gamma"), "discount (both phases)", finite_float),
    Flag(
        "--discount-per-primitive",
        _both("discount_per_primitive"),
        "discount gamma**k for a hold of k primitives (semi-Markov); "
        "--no-discount-per-primitive discounts once per action",
        bool,
    ),
    Flag(
        "--exploration",
        _both("exploration"),
        "how actions are drawn",
        choices=("epsilon", "boltzmann"),
    ),
    Flag(
        "--epsilon-start",
        ("q.epsilon_start",),
        f"ε of the first episode (the memory phase starts at most {MEMORY_EPSILON_START})",
        finite_float,
    ),
    Flag("--epsilon-end", _both("epsilon_end"), "ε after the decay", finite_float),
    Flag(
        "--memory-epsilon-end",
        ("memory_q.epsilon_end",),
        "ε after the memory phase's decay (over --epsilon-end for that phase)",
        finite_float,
    ),
    Flag(
        "--epsilon-decay",
        ("q.epsilon_decay_episodes", "q.temperature_decay_episodes"),
        "episodes of linear decay",
        non_negative_int,
    ),
    Flag(
        "--greedy-every",
        ("memory_q.greedy_every",),
        "every K-th memory-phase episode is played greedily and learned from, so a limit "
        "cycle that exploration escapes is unlearned (0: none)",
        non_negative_int,
    ),
    Flag("--curriculum", ("curriculum",), "learn from easy missions first", bool),
    Flag(
        "--curriculum-episodes",
        ("curriculum_config.episodes",),
        "its longest span",
        non_negative_int,
    ),
    Flag(
        "--curriculum-advance",
        ("curriculum_config.advance_at",),
        "success rate that moves a level on",
        finite_float,
    ),
    Flag(
        "--start-distance",
        ("curriculum_config.start_distance",),
        "nearest easy start (m)",
        positive_float,
    ),
    Flag(
        "--curriculum-bearing-jitter",
        ("curriculum_config.bearing_jitter_deg",),
        "how far (degrees, seen from the target) an easy start may lie off the original",
        finite_float,
    ),
    Flag(
        "--curriculum-after-share",
        ("curriculum_config.after_share",),
        "after the curriculum, the share of episodes that still start moved (0 to 1)",
        finite_float,
    ),
    Flag(
        "--collision-reward",
        _both("collision_reward"),
        "the learner's reward for a step that ends in a collision (both phases; 0, the "
        "paper's: no penalty; below 0 a collision costs more than the time it ends)",
        finite_float,
    ),
    Flag(
        "--idle-reward",
        _both("idle_reward"),
        "the learner's reward for a hold of standing still that ran to the cap (both phases; "
        "0, the paper's: only its discount; below 0 standing still costs at least that)",
        finite_float,
    ),
    Flag("--q-init", _both("q_init"), "initial Q (> 0 is optimistic)", finite_float),
    Flag(
        "--cap-is-failure",
        _both("cap_is_failure"),
        "learn a capped hold (no state change) as a dead end with no value",
        bool,
    ),
    Flag(
        "--trace-lambda",
        _both("trace_lambda"),
        "eligibility-trace lambda in [0, 1); 0 is one-step Q-learning",
        finite_float,
    ),
    Flag(
        "--trace",
        _both("trace"),
        "with --trace-lambda > 0: Watkins's Q(lambda) or Sarsa(lambda)",
        choices=("watkins", "sarsa"),
    ),
    Flag(
        "--cap-renews-context",
        _both("cap_renews_context"),
        "a capped hold makes the state its own context (the memory is the state of the "
        "previous decision); --no-cap-renews-context keeps the last different state",
        bool,
    ),
    Flag("--memory-for", ("memory_for",), "which hidden states get one memory", choices=MEMORY_FOR),
    Flag(
        "--memory-share",
        ("memory_share",),
        "the memory phase's share of --max-minutes",
        finite_float,
    ),
    Flag("--detect-min-samples", ("detection.min_samples",), "per (state, action)", positive_int),
    Flag("--detect-min-context", ("detection.min_context",), "per context row", positive_int),
    Flag(
        "--max-minutes",
        ("max_minutes",),
        "time box of the whole run (CPU minutes of this process and its actors)",
        positive_float,
    ),
    Flag("--max-repeats", ("max_repeats",), "cap of a held action", positive_int),
    Flag(
        "--episode-primitives",
        ("episode_primitives",),
        "training episodes' step limit (primitives; default: the env's 500)",
        positive_int,
    ),
    Flag(
        "--position-band",
        ("position_band",),
        "hysteresis of the position class, a fraction of the image width (0: none)",
        finite_float,
    ),
    Flag(
        "--workers",
        ("workers",),
        "actor processes (1: no actors, the online learner)",
        positive_int,
    ),
    Flag(
        "--sync-every",
        ("sync_every",),
        "with --workers > 1: episodes each actor plays on one snapshot of the Q table",
        positive_int,
    ),
    Flag(
        "--select-every",
        ("select_every",),
        "checkpoint selection: score the greedy policy on validation layouts every N "
        "memory-phase episodes and keep the best (0: the final table)",
        non_negative_int,
    ),
    Flag(
        "--select-layouts",
        ("select_layouts",),
        "with --select-every: validation layouts of each kind (own and easy starts)",
        positive_int,
    ),
    Flag(
        "--cycle-repeats",
        ("cycle_repeats",),
        "play the greedy policy leaving a cycle of holds that has run N times by the "
        "next-best action (0: the plain greedy policy, the paper's)",
        non_negative_int,
    ),
)


def _dest(flag: Flag) -> str:
    return flag.name.lstrip("-").replace("-", "_")


def _get(cfg: Any, path: str) -> Any:
    for part in path.split("."):
        cfg = getattr(cfg, part)
    return cfg


def _set(cfg: Any, path: str, value: Any) -> Any:
    head, _, rest = path.partition(".")
    if not rest:
        return dataclasses.replace(cfg, **{head: value})
    return dataclasses.replace(cfg, **{head: _set(getattr(cfg, head), rest, value)})


def add_flags(p: argparse.ArgumentParser) -> None:
    """Every :data:`FLAGS` entry, plus the budget pair and ``--config``; defaults are None."""
    defaults = TrainConfig()
    p.add_argument(
        "--config", metavar="TOML", help="a train.toml (flags given override its values)"
    )
    budget = p.add_mutually_exclusive_group()
    budget.add_argument(
        "--episodes",
        type=positive_int,
        help=f"plain-phase episodes (default {defaults.episodes})",
    )
    budget.add_argument(
        "--steps", type=positive_int, help="plain-phase learner steps instead of episodes"
    )
    for flag in FLAGS:
        default = _get(defaults, flag.fields[0])
        text = f"{flag.help} (default {default})"
        if flag.kind is bool:
            p.add_argument(flag.name, action=argparse.BooleanOptionalAction, help=text)
        else:
            kind = flag.kind if flag.kind is not None else str
            p.add_argument(flag.name, type=kind, choices=flag.choices, help=text)


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The defaults, then ``--config``'s file, then the flags given."""
    cfg = load_train_config(args.config) if args.config is not None else TrainConfig()
    if args.episodes is not None:
        cfg = dataclasses.replace(cfg, episodes=args.episodes, steps=None)
    if args.steps is not None:
        cfg = dataclasses.replace(cfg, episodes=None, steps=args.steps)
    for flag in FLAGS:
        value = getattr(args, _dest(flag))
        if value is None:
            continue
        for path in flag.fields:
            cfg = _set(cfg, path, value)
        if flag.name == "--epsilon-start":
            cfg = _set(cfg, "memory_q.epsilon_start", min(value, MEMORY_EPSILON_START))
    return cfg
