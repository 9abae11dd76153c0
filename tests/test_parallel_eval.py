"""Parallel evaluation: any number of workers gives exactly the episodes of one process."""

from __future__ import annotations

import argparse
import json
import resource
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import pytest

from stereo_sketch.actions import Wheel, action_of
from stereo_sketch.cli import main
from stereo_sketch.commands.eval_sources import RandomSource
from stereo_sketch.commands.evaluate import evaluate_random
from stereo_sketch.experiments.evaluation import (
    EpisodeResult,
    easy_starts,
    heldout_layouts,
    make_env,
)
from stereo_sketch.experiments.parallel import PolicyFor, check_workers, run_episodes
from stereo_sketch.learn.qlearner import QLearner
from stereo_sketch.sim.env import EnvConfig
from stereo_sketch.states import N_STATES
from tests.hand_policies import write_stereo_policy


@pytest.fixture()
def policy_path(tmp_path: Path) -> Path:
    """A hand-made policy: back up with the right wheel in the first states, else drive ahead."""
    learner = QLearner(N_STATES, 9)
    learner.q[:, action_of(Wheel.FORWARD, Wheel.FORWARD)] = 0.5
    learner.q[:40, action_of(Wheel.STOP, Wheel.BACKWARD)] = 0.9
    return write_stereo_policy(tmp_path / "policy.npz", learner, 10)


@pytest.mark.slow
def test_cli_json_is_the_same_for_one_and_two_workers(policy_path: Path, tmp_path: Path) -> None:
    texts = []
    for workers in (1, 2):
        out = tmp_path / f"eval_{workers}.json"
        argv = ["evaluate", "--policy", str(policy_path), "--count", "4", "--json", str(out)]
        argv += ["--baseline", "random", "--baseline", "privileged", "--workers", str(workers)]
        assert main(argv) == 0
        texts.append(out.read_text())
    assert texts[0] == texts[1]
    data = json.loads(texts[0])
    for result in data["results"].values():
        assert [e["layout"] for e in result["episodes"]] == [f"paper-{i:02d}" for i in range(4)]
    # The episodes differ from each other: a mix-up of layouts or seeds would show.
    random_eps = data["results"]["random"]["episodes"]
    assert len({(e["primitives"], e["metres"]) for e in random_eps}) == 4


@pytest.mark.slow
def test_random_baseline_does_not_depend_on_the_episodes_before(tmp_path: Path) -> None:
    layouts = heldout_layouts("paper", 3)
    _, all_three = evaluate_random(layouts, "paper", "oracle", seed=5, workers=1)
    # Episode 2 alone, in a fresh process-local env, with its own index: the same episode.
    alone = run_episodes(RandomSource("paper", "oracle", seed=5), layouts, seed=5)[2]
    assert alone == all_three[2]


@dataclass(frozen=True, slots=True)
class ShortVisionRandom:
    """Random held actions in vision mode with a short step limit (a quick test source)."""

    seed: int

    def __call__(self) -> tuple[gym.Env[int, int], PolicyFor]:
        env = make_env("paper", "vision", 8, EnvConfig(max_steps=40))
        source = RandomSource("paper", "vision", self.seed, 8)
        _, policy_for = source()
        return env, policy_for


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


@pytest.mark.slow
def test_vision_mode_episodes_are_the_same_in_two_workers() -> None:
    # Starts near the target, so that the vision sees it and the pipeline carries state.
    layouts = easy_starts(heldout_layouts("paper", 4))
    one = run_episodes(ShortVisionRandom(3), layouts, seed=3, workers=1)
    before = _children_cpu()
    two = run_episodes(ShortVisionRandom(3), layouts, seed=3, workers=2)
    assert _children_cpu() > before  # the episodes ran in worker processes
    assert one == two
    assert all(isinstance(r, EpisodeResult) for r in one) and len(one) == 4


@pytest.mark.slow
def test_progress_counts_every_episode() -> None:
    seen: list[tuple[int, int]] = []
    layouts = heldout_layouts("paper", 3)
    run_episodes(
        RandomSource("paper", "oracle"),
        layouts,
        workers=2,
        progress=lambda done, total: seen.append((done, total)),
    )
    assert seen == [(1, 3), (2, 3), (3, 3)]


def test_bad_workers_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="workers"):
            check_workers(bad)  # type: ignore[arg-type]
    for command in (["evaluate", "--baseline", "random"], ["demo"]):
        with pytest.raises(SystemExit):
            main([*command, "--workers", "0"])
        assert "--workers: must be an integer >= 1, got '0'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="workers"):
        run_episodes(RandomSource("paper", "oracle"), heldout_layouts("paper", 1), workers=0)


def test_an_error_in_a_worker_reaches_the_caller() -> None:
    with pytest.raises(ValueError, match="obs_mode"):
        run_episodes(RandomSource("paper", "sonar"), heldout_layouts("paper", 2), workers=2)


def test_workers_default_is_every_core() -> None:
    from stereo_sketch.cli import build_parser
    from stereo_sketch.experiments.parallel import default_workers

    args = build_parser().parse_args(["evaluate", "--baseline", "random"])
    assert isinstance(args, argparse.Namespace) and args.workers == default_workers() >= 1
