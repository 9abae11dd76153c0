"""Training as a library: the three phases of paper §4.2 over any env factory, with checkpoints.

1. :meth:`Trainer.plain`: Q-learning over the plain states, recording the transition model
   with contexts.
2. :meth:`Trainer.detect`: the hidden-state test on that model; the chosen states get one
   memory each (:class:`~stereo_sketch.learn.memory.MemoryAugmentedStates`).
3. :meth:`Trainer.with_memory`: Q-learning again on the augmented space, warm-started from the
   plain Q.

:meth:`Trainer.run` runs them in order and writes the files; :meth:`Trainer.checkpoint` and
:meth:`Trainer.resume` make a run split at any checkpoint equal the uninterrupted one. The
trainer never imports the simulator: the caller hands it an env factory and, optionally, the
curriculum (any :class:`ResetSchedule`).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from stereo_sketch.learn.episode import EpisodeStats
from stereo_sketch.learn.memory import MemoryAugmentedStates
from stereo_sketch.learn.policy_file import (
    PolicyFile,
    PolicyFileError,
    read_policy,
    stereo_state_space,
    write_policy,
)
from stereo_sketch.learn.progress import ProgressLine, learning_curve_png
from stereo_sketch.learn.qconfig import QConfig
from stereo_sketch.learn.qlearner import QLearner
from stereo_sketch.learn.transitions import (
    DetectionConfig,
    HiddenStateReport,
    TransitionModel,
    terminal_label,
)
from stereo_sketch.paths import write_bytes_atomic
from stereo_sketch.states import N_STATES, StereoState

CHECKPOINT = "checkpoint.npz"
PHASES = ("plain", "memory")

EnvFactory = Callable[[], gym.Env[Any, Any]]
"""Builds the training env (picklable when actors in other processes build it too)."""


class TrainPlan(Protocol):
    """What the trainer reads of a run's configuration (``commands.train.TrainConfig``)."""

    @property
    def seed(self) -> int: ...
    @property
    def episodes(self) -> int | None: ...
    @property
    def steps(self) -> int | None: ...
    @property
    def memory_episodes(self) -> int: ...
    @property
    def checkpoint_every(self) -> int: ...
    @property
    def max_minutes(self) -> float | None: ...
    @property
    def memory_share(self) -> float: ...
    @property
    def q(self) -> QConfig: ...
    @property
    def memory_q(self) -> QConfig: ...
    @property
    def detection(self) -> DetectionConfig: ...
    @property
    def memory_for(self) -> str: ...
    @property
    def workers(self) -> int: ...
    @property
    def sync_every(self) -> int: ...
    @property
    def select_every(self) -> int: ...
    def to_json(self) -> dict[str, Any]: ...


class ResetSchedule(Protocol):
    """A curriculum: reset options per episode, adapted to the outcomes seen in order."""

    @property
    def level(self) -> int: ...
    def __call__(self, episode: int, rng: np.random.Generator) -> dict[str, Any] | None: ...
    def observe(self, success: bool) -> None: ...


class Selector(Protocol):
    """Checkpoint selection: scores a greedy policy on validation episodes (the caller's, e.g.
    ``experiments.selection.ValidationSet``); the trainer keeps the best-scoring table."""

    def score(
        self,
        q: NDArray[np.float64],
        memory: MemoryAugmentedStates | None,
        cap_renews_context: bool,
    ) -> dict[str, Any]:
        """JSON-ready facts of the validation, with ``score`` (larger is better)."""
        ...


@dataclass(slots=True)
class TrainResult:
    """What a run produced."""

    policy: Path
    plain_policy: Path
    report: dict[str, Any] | None
    history: list[EpisodeStats]
    seconds: float
    interrupted: bool = False


class Interrupted(Exception):
    """Raised by ``interrupt_after`` to stop a run the way a crash would (for tests)."""


def _label(code: int) -> str:
    return StereoState.from_id(code).short if 0 <= code < N_STATES else str(code)


class Trainer:
    """One run of the three phases into the folder ``out`` (checked by the caller).

    Args:
        plan: the run's configuration; ``plan.to_json()`` is stored in every file.
        env_factory: builds the env (plain observations; the trainer adds the memory).
        out: the run's folder.
        curriculum: reset options per episode, or None for the env's own draws.
        selector: with ``plan.select_every`` > 0, scores the greedy policy every that many
            memory-phase episodes and at the phase's end; ``policy.npz`` is then the best
            scoring table (ties: the later one) and ``policy_last.npz`` the final one.
        progress: a progress line on stderr.
        interrupt_after: raise :class:`Interrupted` after that many episodes of this process.
    """

    def __init__(
        self,
        plan: TrainPlan,
        env_factory: EnvFactory,
        out: Path,
        *,
        curriculum: ResetSchedule | None = None,
        selector: Selector | None = None,
        progress: bool = True,
        interrupt_after: int | None = None,
    ) -> None:
        self.plan = plan
        self.env_factory = env_factory
        self.out = out
        self.curriculum = curriculum
        self.selector = selector
        #: The validation scores so far (memory-phase episode, the selector's facts).
        self.selection: list[dict[str, Any]] = []
        self._best_q: NDArray[np.float64] | None = None
        self.progress = progress
        self.interrupt_after = interrupt_after
        self.space = stereo_state_space()
        self.env = env_factory()
        self.n_actions = int(self.env.action_space.n)  # type: ignore[attr-defined]
        self.phase = "plain"
        self.transitions = TransitionModel(N_STATES, self.n_actions)
        self.memory: MemoryAugmentedStates | None = None
        self.report: dict[str, Any] | None = None
        self.plain_history: list[EpisodeStats] = []
        self.learner = QLearner(N_STATES, self.n_actions, plan.q, plan.seed)
        self._seconds_before = 0.0
        self._cpu_start = time.process_time()
        self._wall_start = time.perf_counter()
        self._done_here = 0
        self._actor_seconds = 0.0
        #: More entries for ``train.json`` (the caller's, e.g. the curriculum's levels).
        self.summary_extra: dict[str, Any] = {}

    @property
    def checkpoint_path(self) -> Path:
        """Where :meth:`checkpoint` writes."""
        return self.out / CHECKPOINT

    def elapsed(self) -> float:
        """CPU seconds of the run so far (earlier processes, this one and its actors)."""
        return self._seconds_before + time.process_time() - self._cpu_start + self._actor_seconds

    # ------------------------------------------------------------------ checkpoints
    def checkpoint(self) -> None:
        """Write the whole state (tables, Generator, history, phase) atomically."""
        write_policy(
            self.checkpoint_path,
            PolicyFile.from_learner(
                self.learner,
                state_space=self.space,
                memory=self.memory,
                config=self.plan.to_json(),
                training={"seconds": self.elapsed()},
                transitions=self.transitions,
                extra={
                    "phase": self.phase,
                    "report": self.report,
                    "plain_history": [asdict(h) for h in self.plain_history],
                    "selection": self.selection,
                    # JSON floats round-trip exactly, so a resume keeps the very table.
                    "selected_q": None if self._best_q is None else self._best_q.tolist(),
                },
            ),
        )

    def resume(self) -> None:
        """Continue from :meth:`checkpoint`'s file; a checkpoint of another configuration or a
        damaged one is a :class:`PolicyFileError`."""
        path = self.checkpoint_path
        ck = read_policy(path, expected_space=self.space)
        if ck.config != self.plan.to_json():
            raise PolicyFileError(
                f"{path}: made with another configuration; resume with the same arguments"
            )
        try:
            phase = str(ck.extra["phase"])
            if phase not in PHASES:
                raise ValueError(f"phase {phase!r}")
            seconds = float(ck.training.get("seconds", 0.0))
            report = ck.extra.get("report")
            plain_history = [EpisodeStats(**h) for h in ck.extra.get("plain_history", [])]
            selection = [dict(e) for e in ck.extra.get("selection", [])]
            selected = ck.extra.get("selected_q")
            best_q = None if selected is None else np.array(selected, dtype=np.float64)
        except (KeyError, TypeError, ValueError) as exc:
            raise PolicyFileError(f"{path}: not a usable checkpoint ({exc!r})") from exc
        self.phase, self._seconds_before = phase, seconds
        self.report, self.plain_history = report, plain_history
        self.selection, self._best_q = selection, best_q
        self.learner = ck.to_learner()
        self.memory = ck.memory
        if ck.transitions is not None:
            self.transitions = ck.transitions
        self._cpu_start = time.process_time()

    def _replay_curriculum(self) -> None:
        # The curriculum's level is a function of the outcomes so far, in order.
        if self.curriculum is None:
            return
        replay = self.learner.history
        if self.phase == "memory":
            replay = self.plain_history + replay
        for h in replay:
            self.curriculum.observe(h.success)

    # ------------------------------------------------------------------ phases
    def plain(self) -> None:
        """The plain phase, to its budget (episodes or learner steps) or its time share."""
        plan = self.plan
        budget = {"episodes": plan.episodes} if plan.episodes is not None else {}
        if plan.steps is not None:
            budget = {"steps": plan.steps}
        self._run_phase(budget, record=True)
        self.plain_history = list(self.learner.history)
        write_policy(
            self.out / "policy_plain.npz",
            PolicyFile.from_learner(
                self.learner,
                state_space=self.space,
                config=plan.to_json(),
                training=self._training_meta(),
                checkpoint=False,
            ),
        )

    def detect(self) -> HiddenStateReport:
        """Test the transition model for hidden states, give the chosen ones a memory, and
        start the memory-phase learner warm from the plain Q."""
        plan = self.plan
        report = self.transitions.detect(plan.detection)
        self.report = report.to_json()
        self._write_report(report)
        contexts = report.contexts
        if plan.memory_for == "candidates":
            contexts = {
                s: self.transitions.contexts_of(s, plan.detection.min_context)
                for s in report.candidates
            }
        self.memory = MemoryAugmentedStates(N_STATES, contexts)
        plain = self.learner
        learner = QLearner(self.memory.n_augmented, plain.n_actions, plan.memory_q, plan.seed)
        learner.q = self.memory.warm_start(plain.q)
        learner.episodes_done = learner.schedule_start = plain.episodes_done
        learner.steps_done = plain.steps_done
        self.learner = learner
        self.phase = "memory"
        self.checkpoint()
        return report

    def with_memory(self) -> None:
        """The memory phase (skipped with no memory or no budget)."""
        if self.memory is None or not self.memory.hidden_states or self.plan.memory_episodes == 0:
            return
        self._run_phase({"episodes": self.plan.memory_episodes}, record=False)
        done = self.learner.episodes_done - self.learner.schedule_start
        if self._selecting and (not self.selection or self.selection[-1]["episode"] != done):
            self._select(done)  # the phase's end (a time box may stop between the points)

    @property
    def _selecting(self) -> bool:
        return self.selector is not None and self.plan.select_every > 0

    def _select(self, episode: int) -> None:
        """Score the current greedy policy; keep its table when it is the best so far."""
        assert self.selector is not None
        learner = self.learner
        facts = self.selector.score(learner.q, self.memory, learner.config.cap_renews_context)
        entry = {"episode": episode, **facts}
        best = max((e["score"] for e in self.selection), default=None)
        self.selection.append(entry)
        if best is None or entry["score"] >= best:
            self._best_q = learner.q.copy()

    @property
    def selected(self) -> dict[str, Any] | None:
        """The validation entry of the table kept (the last of the best scores)."""
        if not self.selection:
            return None
        best = max(e["score"] for e in self.selection)
        return [e for e in self.selection if e["score"] == best][-1]

    def run(self) -> TrainResult:
        """The phases not done yet, then the final files; see ``commands.train``."""
        self._replay_curriculum()
        try:
            if self.phase == "plain":
                self.plain()
                self.detect()
            self.with_memory()
        except Interrupted:
            return TrainResult(
                self.out / "policy.npz",
                self.out / "policy_plain.npz",
                None,
                self.learner.history,
                self.elapsed(),
                True,
            )
        return self._finish()

    # ------------------------------------------------------------------ the loop
    def _run_phase(self, budget: Mapping[str, int | None], record: bool) -> None:
        learner, label = self.learner, self.phase
        phase_start = learner.schedule_start
        total = budget.get("episodes")
        bar = ProgressLine(label, total, stream=sys.stderr) if self.progress else None

        parallel = self.plan.workers > 1
        due = False

        def on_episode(stats: EpisodeStats) -> None:
            nonlocal due
            self._done_here += 1
            if self.curriculum is not None:
                self.curriculum.observe(stats.success)
            if bar is not None:
                bar(stats, learner.episodes_done - phase_start)
            done = learner.episodes_done - phase_start
            if not record and self._selecting and done % self.plan.select_every == 0:
                self._select(done)  # before the checkpoint, which then holds it
            if done % self.plan.checkpoint_every == 0:
                # Actors' runs resume exactly only from a round's end.
                due = parallel
                if not parallel:
                    self.checkpoint()
            if self.interrupt_after is not None and self._done_here >= self.interrupt_after:
                raise Interrupted(f"stopped after {self._done_here} episodes (--interrupt-after)")

        def on_round() -> None:
            nonlocal due
            if due:
                self.checkpoint()
                due = False

        episodes = budget.get("episodes")
        steps = budget.get("steps")
        if episodes is not None:
            episodes = max(episodes - (learner.episodes_done - phase_start), 0)
        if steps is not None:
            steps = max(steps - learner.steps_done, 0)
        transitions = self.transitions if record else None
        memory = None if record else self.memory
        try:
            if (episodes is None or episodes > 0) and (steps is None or steps > 0):
                if parallel:
                    from stereo_sketch.learn.actors import run_parallel

                    self._actor_seconds += run_parallel(
                        learner,
                        self.env_factory,
                        memory,
                        workers=self.plan.workers,
                        sync_every=self.plan.sync_every,
                        episodes=episodes,
                        steps=steps,
                        reset_options=self.curriculum,
                        transitions=transitions,
                        on_episode=on_episode,
                        on_round=on_round,
                        max_seconds=self._time_left(),
                    )
                else:
                    env = (
                        self.env
                        if memory is None
                        else memory.wrap(self.env, learner.config.cap_renews_context)
                    )
                    learner.fit(
                        env,
                        episodes=episodes,
                        steps=steps,
                        reset_options=self.curriculum,
                        transitions=transitions,
                        on_episode=on_episode,
                        max_seconds=self._time_left(),
                    )
        finally:
            if bar is not None:
                bar.close()

    def _time_left(self) -> float | None:
        """CPU seconds left to the current phase under the time box (None without one)."""
        plan = self.plan
        if plan.max_minutes is None:
            return None
        box = plan.max_minutes * 60.0
        share = plan.memory_share if plan.memory_episodes > 0 else 0.0
        end = box * (1.0 - share) if self.phase == "plain" else box
        return max(end - self.elapsed(), 0.0)

    # ------------------------------------------------------------------ files
    def _training_meta(self) -> dict[str, Any]:
        from stereo_sketch import __version__

        learner = self.learner
        return {
            "episodes": learner.episodes_done,
            "steps": learner.steps_done,
            "seconds": self.elapsed(),
            "seed": learner.seed,
            "package_version": __version__,
            "numpy_version": np.__version__,
        }

    def _write_report(self, report: HiddenStateReport) -> None:
        out = self.out
        write_bytes_atomic(
            out / "hidden_states.json", (json.dumps(report.to_json(), indent=1) + "\n").encode()
        )
        label = terminal_label(N_STATES, _label)
        lines = ["# Hidden states", "", report.to_markdown(label)]
        figures = []
        confirmed = [e for e in report.evidence if e.confirmed]
        for k, e in enumerate((confirmed or report.evidence)[:3]):
            name = f"fig4_{k}.png"
            write_bytes_atomic(out / name, report.plot(e, label))
            figures.append(f"![successors of {label(e.state)} under action {e.action}]({name})")
        lines += ["", *figures, ""]
        write_bytes_atomic(out / "report.md", "\n".join(lines).encode())

    def _finish(self) -> TrainResult:
        out, learner, memory = self.out, self.learner, self.memory
        plain_n = len(self.plain_history)
        history = self.plain_history + [h for h in learner.history if h.episode >= plain_n]
        seconds = self.elapsed()
        with_memory = memory is not None and bool(memory.hidden_states)
        selected = self.selected if with_memory else None
        written = (
            PolicyFile.from_learner(
                learner,
                state_space=self.space,
                memory=memory if with_memory else None,
                config=self.plan.to_json(),
                training=self._training_meta(),
                checkpoint=False,
            )
            if with_memory
            else read_policy(out / "policy_plain.npz")
        )
        if selected is not None and self._best_q is not None:
            # The final table stays beside the chosen one, for comparison.
            write_policy(out / "policy_last.npz", written)
            chosen = PolicyFile.from_learner(
                learner,
                state_space=self.space,
                memory=memory,
                config=self.plan.to_json(),
                training={
                    **self._training_meta(),
                    "selection": {"chosen": selected, "log": self.selection},
                },
                checkpoint=False,
            )
            chosen.q = self._best_q
            written = chosen
        final = write_policy(out / "policy.npz", written)
        marks = [(plain_n, "memory")] if with_memory else []
        write_bytes_atomic(out / "curve.png", learning_curve_png(history, marks=marks))
        tail = history[-1000:]
        summary = {
            "config": self.plan.to_json(),
            "seconds": seconds,
            "wall_seconds_this_process": time.perf_counter() - self._wall_start,
            "episodes": len(history),
            "plain_episodes": plain_n,
            "hidden_states": memory.hidden_states if memory is not None else [],
            "augmented_states": memory.n_augmented if memory is not None else N_STATES,
            "curriculum_level": None if self.curriculum is None else self.curriculum.level,
            **self.summary_extra,
            "selection": None if selected is None else {"chosen": selected, "log": self.selection},
            "final_success_rate_last_1000": float(np.mean([h.success for h in tail]))
            if history
            else float("nan"),
            "final_collision_rate_last_1000": float(np.mean([h.collision for h in tail]))
            if history
            else float("nan"),
        }
        write_bytes_atomic(out / "train.json", (json.dumps(summary, indent=1) + "\n").encode())
        return TrainResult(final, out / "policy_plain.npz", self.report, history, seconds)
