"""``stereo-sketch finetune``: a trained policy goes on learning in vision mode, keeps its
memory table and configuration, and a bad policy file or argument fails with a clear message."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stereo_sketch.actions import Wheel, action_of
from stereo_sketch.cli import main
from stereo_sketch.commands.common import load_policy
from stereo_sketch.commands.finetune import ALPHA, EPSILON, SomeEasyStarts, finetune
from stereo_sketch.experiments.curriculum import EasyStarts
from stereo_sketch.learn.memory import MemoryAugmentedStates
from stereo_sketch.learn.policy_file import PolicyFile, stereo_state_space, write_policy
from stereo_sketch.learn.qlearner import QLearner
from stereo_sketch.states import N_STATES


@pytest.fixture()
def policy_path(tmp_path: Path) -> Path:
    """A hand-made policy with one hidden state's memory: drive ahead, short holds."""
    memory = MemoryAugmentedStates(N_STATES, {5: [7, 9]})
    learner = QLearner(memory.n_augmented, 9)
    learner.q[:, action_of(Wheel.FORWARD, Wheel.FORWARD)] = 0.5
    path = tmp_path / "policy.npz"
    write_policy(
        path,
        PolicyFile.from_learner(
            learner,
            state_space=stereo_state_space(),
            memory=memory,
            config={"max_repeats": 10},
            training={"episodes": 123},
            checkpoint=False,
        ),
    )
    return path


def test_finetune_in_vision_mode_keeps_memory_and_learns(policy_path: Path, tmp_path: Path) -> None:
    out = tmp_path / "ft"
    result = finetune(policy_path, out, episodes=2, epsilon=0.5, seed=3, progress=False)
    assert len(result.history) == 2 and result.history[0].primitives > 0
    tuned = load_policy(result.policy)
    before = load_policy(policy_path)
    assert tuned.memory is not None and tuned.memory.to_array().tolist() == (
        before.memory.to_array().tolist()  # type: ignore[union-attr]
    )
    assert tuned.config == before.config
    assert tuned.training["episodes"] == 123
    meta = tuned.training["finetune"]
    assert meta["obs_mode"] == "vision" and meta["episodes"] == 2 and meta["epsilon"] == 0.5
    # Every step it took was counted, and the table moved where it learned.
    steps = sum(h.actions for h in result.history)
    assert int(tuned.visits.sum() - before.visits.sum()) == steps
    assert not np.array_equal(tuned.q, before.q)
    assert json.loads((out / "finetune.json").read_text())["episodes"] == 2
    assert (out / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_finetune_command_and_its_errors(
    policy_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "cli"
    args = ["finetune", "--policy", str(policy_path), "--out", str(out), "--quiet"]
    assert main([*args, "--obs-mode", "oracle", "--episodes", "2"]) == 0
    assert "fine-tuned 2 episodes" in capsys.readouterr().out
    meta = load_policy(out / "policy.npz").training["finetune"]
    assert meta["obs_mode"] == "oracle"
    assert (meta["alpha"], meta["epsilon"]) == (ALPHA, EPSILON)  # the measured defaults

    broken = tmp_path / "broken.npz"
    broken.write_bytes(policy_path.read_bytes()[:200])
    assert main(["finetune", "--policy", str(broken), "--out", str(out), "--quiet"]) == 2
    assert "truncated or corrupt" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:  # the parser refuses it, before any work
        main([*args, "--episodes", "0"])
    assert stop.value.code == 2
    assert "argument --episodes: must be a positive integer" in capsys.readouterr().err
    assert main([*args, "--epsilon", "1.5"]) == 2
    assert "epsilon" in capsys.readouterr().err


def test_finetune_from_easy_starts(policy_path: Path, tmp_path: Path) -> None:
    options = EasyStarts("paper")
    for episode in range(5):
        layout = options(episode, np.random.default_rng(episode))["layout"]
        tx, ty = layout.target.centre
        assert 1.2 <= float(np.hypot(layout.robot.x - tx, layout.robot.y - ty)) <= 1.5
    result = finetune(
        policy_path,
        tmp_path / "ft",
        obs_mode="oracle",
        episodes=2,
        easy_starts=True,
        progress=False,
    )
    assert load_policy(result.policy).training["finetune"]["easy_starts"] is True


def test_finetune_is_reproducible_for_a_seed(policy_path: Path, tmp_path: Path) -> None:
    """Same policy, seed and budget: the same episodes and the same table (vision mode, whose
    sensor noise is seeded by the episode); another seed: other layouts, another table."""
    runs = [
        finetune(policy_path, tmp_path / name, episodes=2, epsilon=0.5, seed=seed, progress=False)
        for name, seed in (("a", 4), ("b", 4), ("c", 5))
    ]
    a, b, c = (load_policy(r.policy) for r in runs)
    assert [h.primitives for h in runs[0].history] == [h.primitives for h in runs[1].history]
    assert np.array_equal(a.q, b.q) and np.array_equal(a.visits, b.visits)
    assert not np.array_equal(a.q, c.q)
    meta = a.training["finetune"]
    assert meta["seed"] == 4 and meta["cpu_seconds"] > 0.0 and "before" not in meta


def test_finetuning_a_finetuned_policy_keeps_the_first_record(
    policy_path: Path, tmp_path: Path
) -> None:
    first = finetune(policy_path, tmp_path / "one", "oracle", episodes=1, seed=2, progress=False)
    second = finetune(first.policy, tmp_path / "two", "oracle", episodes=1, seed=3, progress=False)
    meta = load_policy(second.policy).training["finetune"]
    assert meta["seed"] == 3 and meta["before"]["seed"] == 2
    assert meta["before"]["from"] == str(policy_path)


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--alpha", "0"], "alpha must be in (0, 1], got 0.0"),
        (["--alpha", "1.5"], "alpha must be in (0, 1], got 1.5"),
        (["--epsilon", "-0.1"], "epsilon must be in [0, 1], got -0.1"),
        (["--easy-share", "1.5"], "easy_share must be in [0, 1], got 1.5"),
        (["--easy-starts", "--easy-share", "0.5"], "give easy_starts or easy_share, not both"),
    ],
)
def test_finetune_refuses_bad_settings_before_any_episode(
    policy_path: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    flags: list[str],
    message: str,
) -> None:
    out = tmp_path / "out"
    argv = ["finetune", "--policy", str(policy_path), "--out", str(out), "--quiet", *flags]
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (out / "policy.npz").exists()


def test_finetune_refuses_a_missing_policy(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "nowhere.npz"
    assert (
        main(["finetune", "--policy", str(missing), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    )
    assert "nowhere.npz" in capsys.readouterr().err


def test_a_share_of_easy_starts_moves_that_share_of_the_starts() -> None:
    def moved(share: float) -> list[bool]:
        options = SomeEasyStarts("paper", share)
        out = []
        for episode in range(40):
            layout = options(episode, np.random.default_rng(episode))["layout"]
            tx, ty = layout.target.centre
            out.append(1.2 <= float(np.hypot(layout.robot.x - tx, layout.robot.y - ty)) <= 1.5)
        return out

    assert 10 <= sum(moved(0.5)) <= 30  # about half moved (a generated start is rarely that near)
    assert sum(moved(1.0)) == 40 and sum(moved(0.0)) == 0
