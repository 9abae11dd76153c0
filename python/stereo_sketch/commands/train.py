"""``stereo-sketch train``: Q-learning, hidden-state detection, and Q-learning again with memory.

A thin command over :class:`~stereo_sketch.learn.trainer.Trainer` (paper §4.2):

1. **plain**: Q-learning over the 1444 states with held actions, recording the transition
   model with contexts; the easy-missions curriculum is on unless ``--no-curriculum``.
2. **detect**: the G-test / description-length test on the transition model; the confirmed
   hidden states get one memory each (:class:`MemoryAugmentedStates`).
3. **memory**: Q-learning again on the augmented space, warm-started from the plain Q.

The configuration is :class:`TrainConfig` (``commands/train_config.py``): its defaults, then a
``--config train.toml`` over them, then the flags given. ``--workers N`` runs episodes in N
actor processes for one learner (``learn/actors.py``).

Files in ``--out``: ``checkpoint.npz`` (every ``--checkpoint-every`` episodes, atomically; holds
the learner's Generator state, so ``--resume`` continues exactly), ``policy_plain.npz``,
``policy.npz`` (the final policy, with memory when any was found; with ``--select-every`` the
best-scoring table on the validation layouts, and ``policy_last.npz`` the final one),
``hidden_states.json`` and
``report.md``, ``fig4_*.png`` (successor distribution per context of the strongest hidden
states), ``curve.png`` (the learning curve) and ``train.json`` (summary).

An ``--out`` that already holds a run (a checkpoint or a policy) is refused before any work,
unless ``--resume`` continues that run or ``--force`` replaces it: a second ``train`` with the
default ``--out`` would otherwise overwrite the first one's policy.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym

from stereo_sketch.commands.args import positive_int
from stereo_sketch.commands.train_config import (
    MEMORY_FOR,
    TrainConfig,
    TrainConfigError,
    add_flags,
    config_from_args,
    load_train_config,
    phase_learner,
)
from stereo_sketch.experiments.curriculum import Curriculum
from stereo_sketch.experiments.evaluation import make_env
from stereo_sketch.experiments.selection import ValidationSet
from stereo_sketch.learn.policy_file import PolicyFileError
from stereo_sketch.learn.trainer import CHECKPOINT, Interrupted, Trainer, TrainResult
from stereo_sketch.paths import output_folder
from stereo_sketch.sim.env import EnvConfig
from stereo_sketch.status_config import POSITION_BAND, StatusConfig

__all__ = [
    "CHECKPOINT",
    "MEMORY_FOR",
    "RUN_FILES",
    "RUN_MARKERS",
    "Interrupted",
    "TrainConfig",
    "TrainConfigError",
    "TrainEnv",
    "TrainResult",
    "config_from_args",
    "load_train_config",
    "phase_learner",
    "prepare_out",
    "train",
]

#: The files whose presence means that a folder holds a run.
RUN_MARKERS = (CHECKPOINT, "policy.npz", "policy_plain.npz")
#: Every file a run writes (``--force`` removes them first, so no file of the old run is left
#: beside the new one's, and a later ``--resume`` cannot pick up the old checkpoint).
RUN_FILES = (
    *RUN_MARKERS,
    "policy_last.npz",
    "hidden_states.json",
    "report.md",
    "curve.png",
    "train.json",
)


@dataclasses.dataclass(frozen=True, slots=True)
class TrainEnv:
    """The training env's factory: picklable, so actor processes build the same env."""

    scenario: str
    obs_mode: str
    max_repeats: int
    episode_primitives: int | None = None
    position_band: float = POSITION_BAND

    def __call__(self) -> gym.Env[Any, Any]:
        """A new env; ``episode_primitives`` (None: the env's own) is its step limit, and
        ``position_band`` the hysteresis of its position class (oracle and vision)."""
        base = EnvConfig(status=StatusConfig(position_band=self.position_band))
        config = (
            base
            if self.episode_primitives is None
            else dataclasses.replace(base, max_steps=self.episode_primitives)
        )
        return make_env(self.scenario, self.obs_mode, self.max_repeats, config)


def prepare_out(out: Path, resume: bool = False, force: bool = False) -> None:
    """Check ``out`` before any work: a folder that can be written, and not one that holds a run
    unless ``resume`` (continue it) or ``force`` (replace it: its run files are removed now)."""
    if resume and force:
        raise ValueError("give --resume (continue the run in --out) or --force (replace it)")
    output_folder(out, "--out")
    if resume:
        if not (out / CHECKPOINT).exists():
            raise PolicyFileError(f"{out / CHECKPOINT}: no checkpoint to resume from")
        return
    found = [name for name in RUN_MARKERS if (out / name).exists()]
    if found and not force:
        raise ValueError(
            f"--out {out}: already holds a run ({', '.join(found)}); give --resume to continue "
            "it, --force to replace it, or another --out"
        )
    if force and out.is_dir():
        for old in [*(out / name for name in RUN_FILES), *out.glob("fig4_*.png")]:
            if old.is_file():
                old.unlink()


def trainer_for(
    cfg: TrainConfig,
    out: Path,
    progress: bool = True,
    interrupt_after: int | None = None,
) -> Trainer:
    """The :class:`Trainer` of a run: the simulator's env and, if on, the curriculum and the
    checkpoint selection's validation set."""
    factory = TrainEnv(
        cfg.scenario, cfg.obs_mode, cfg.max_repeats, cfg.episode_primitives, cfg.position_band
    )
    trainer = Trainer(cfg, factory, out, progress=progress, interrupt_after=interrupt_after)
    if cfg.curriculum:
        env_config = trainer.env.unwrapped.config  # type: ignore[attr-defined]
        trainer.curriculum = Curriculum(cfg.scenario, cfg.curriculum_config, env_config)
    if cfg.select_every > 0:
        trainer.selector = ValidationSet(
            cfg.scenario,
            cfg.seed,
            cfg.select_layouts,
            factory,
            trainer.env.unwrapped.config,  # type: ignore[attr-defined]
            cfg.cycle_repeats,
        )
    trainer.summary_extra = {"curriculum_levels": cfg.curriculum_config.levels}
    return trainer


def train(
    cfg: TrainConfig,
    out: Path,
    resume: bool = False,
    progress: bool = True,
    interrupt_after: int | None = None,
    force: bool = False,
) -> TrainResult:
    """Run (or resume) the three phases; see the module text for the files written.

    ``out`` must not hold a run already unless ``resume`` or ``force`` is set
    (:func:`prepare_out`)."""
    prepare_out(out, resume, force)
    out.mkdir(parents=True, exist_ok=True)
    trainer = trainer_for(cfg, out, progress, interrupt_after)
    if resume:
        trainer.resume()
    return trainer.run()


def run(args: argparse.Namespace) -> int:
    """The ``train`` subcommand."""
    result = train(
        config_from_args(args),
        Path(args.out),
        resume=args.resume,
        progress=not args.quiet,
        interrupt_after=args.interrupt_after,
        force=args.force,
    )
    if result.interrupted:
        print(f"interrupted; continue with --resume (checkpoint in {args.out})", file=sys.stderr)
        return 130
    print(
        f"trained {len(result.history)} episodes in {result.seconds:.1f} s; policy {result.policy}"
    )
    return 0


def register(subparsers: Any) -> None:
    """Adds the ``train`` subcommand."""
    p: argparse.ArgumentParser = subparsers.add_parser(
        "train", help="learn the target-reaching behaviour (Q-learning, hidden states, memory)"
    )
    add_flags(p)
    p.add_argument("--out", default="runs/train", help="output directory")
    again = p.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.npz")
    again.add_argument(
        "--force", action="store_true", help="replace the run OUT holds (its files are removed)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument("--interrupt-after", type=positive_int, help=argparse.SUPPRESS)
    p.set_defaults(run=run)
