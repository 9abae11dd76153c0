"""``stereo-sketch train`` end to end on the simulated task: the files it writes, a short run
that beats the random policy by a wide margin, an interrupted run resumed to the same result,
and the errors of a resume without a checkpoint."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from stereo_sketch.cli import main
from stereo_sketch.commands.common import load_policy, policy_env
from stereo_sketch.commands.train import TrainConfig, TrainEnv, train
from stereo_sketch.experiments.curriculum import Curriculum, CurriculumConfig
from stereo_sketch.experiments.evaluation import evaluate, make_env
from stereo_sketch.learn.baselines import RandomPolicy
from stereo_sketch.learn.policy_file import read_policy, stereo_state_space
from stereo_sketch.learn.qlearner import QConfig
from stereo_sketch.sim.layout import Layout
from stereo_sketch.states import Position
from stereo_sketch.status_config import StatusConfig

SHORT = ["--episodes", "80", "--memory-episodes", "30", "--checkpoint-every", "20", "--quiet"]
SHORT += ["--detect-min-samples", "12", "--detect-min-context", "4", "--curriculum-advance", "2"]
SHORT += ["--max-repeats", "10"]


@pytest.fixture(scope="module")
def whole_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One uninterrupted short run, shared by the tests that read it."""
    out = tmp_path_factory.mktemp("whole")
    assert main(["train", *SHORT, "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_train_writes_policy_report_and_curve(whole_run: Path) -> None:
    out = whole_run
    for name in ["policy.npz", "policy_plain.npz", "checkpoint.npz", "curve.png", "train.json"]:
        assert (out / name).exists(), name
    assert (out / "report.md").read_text().startswith("# Hidden states")
    assert (out / "curve.png").read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((out / "train.json").read_text())
    assert summary["plain_episodes"] == 80
    policy = read_policy(out / "policy.npz", expected_space=stereo_state_space())
    assert policy.q.shape[0] == summary["augmented_states"]
    assert not list(out.glob("*.tmp"))


@pytest.mark.slow
def test_interrupted_and_resumed_equals_uninterrupted(whole_run: Path, tmp_path: Path) -> None:
    whole, split = whole_run, tmp_path / "split"
    # Stopped in the memory phase, 5 episodes after its last checkpoint (at episode 100).
    assert main(["train", *SHORT, "--out", str(split), "--interrupt-after", "105"]) == 130
    assert not (split / "policy.npz").exists()
    assert main(["train", *SHORT, "--out", str(split), "--resume"]) == 0
    a, b = read_policy(whole / "policy.npz"), read_policy(split / "policy.npz")
    assert a.memory is not None and b.memory is not None, "the short run found no hidden state"
    assert a.memory.table == b.memory.table
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.visits, b.visits)
    ja = json.loads((whole / "train.json").read_text())
    jb = json.loads((split / "train.json").read_text())
    for key in ("seconds", "wall_seconds_this_process"):
        ja.pop(key), jb.pop(key)
    assert ja == jb
    # A resume with other arguments is refused, not silently mixed.
    assert main(["train", *SHORT, "--out", str(split), "--resume", "--seed", "1"]) == 2


def easy_layouts(n: int) -> list[Layout]:
    """Easy-mission starts (near the target) from a stream training never uses."""
    cur = Curriculum("paper", CurriculumConfig(start_distance=0.7))
    rng = np.random.default_rng(np.random.SeedSequence([777, 1]))
    out = []
    for _ in range(n):
        layout = cur(0, rng)["layout"]
        out.append(cur.easy(layout, 0.0, rng))
    return out


@pytest.mark.slow
def test_short_training_beats_random_by_a_wide_margin(tmp_path: Path) -> None:
    cfg = TrainConfig(
        episodes=500,
        memory_episodes=0,
        checkpoint_every=500,
        q=QConfig(epsilon_start=0.3, epsilon_end=0.05, epsilon_decay_episodes=330),
        curriculum_config=CurriculumConfig(advance_at=2.0, easy_share=1.0),
    )
    result = train(cfg, tmp_path / "run", progress=False)
    policy = read_policy(result.policy)
    layouts = easy_layouts(30)
    env = make_env("paper")
    learned, _ = evaluate(env, policy.greedy, layouts)
    random, _ = evaluate(env, RandomPolicy(9, seed=0), layouts)
    assert learned.success.value >= random.success.value + 0.3, (learned, random)
    assert learned.success.low > random.success.high


def test_resume_without_a_checkpoint_and_a_steps_budget(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["train", "--quiet", "--out", str(tmp_path / "none"), "--resume"]) == 2
    assert "no checkpoint to resume from" in capsys.readouterr().err
    out = tmp_path / "steps"
    args = ["--steps", "60", "--memory-episodes", "0", "--no-curriculum", "--quiet"]
    assert main(["train", *args, "--out", str(out)]) == 0
    training = read_policy(out / "policy.npz").training
    assert training["steps"] >= 60


@pytest.mark.slow
def test_memory_for_the_candidates_with_the_cap_renewing_the_context(tmp_path: Path) -> None:
    out = tmp_path / "candidates"
    args = [*SHORT, "--memory-for", "candidates", "--cap-renews-context", "--trace-lambda", "0.5"]
    # A seed whose 80 episodes meet candidates (on this tree seed 0's meet none).
    args += ["--seed", "3"]
    assert main(["train", *args, "--out", str(out)]) == 0
    report = json.loads((out / "hidden_states.json").read_text())
    policy = read_policy(out / "policy.npz", expected_space=stereo_state_space())
    assert policy.memory is not None, "the short run found no candidate"
    # Every candidate has a memory, confirmed or not (a candidate has been tested, so it has
    # contexts seen often enough); in this short run they happen to be confirmed as well.
    assert set(policy.memory.hidden_states) == set(report["candidates"])
    assert policy.config["memory_for"] == "candidates"
    for phase in ("q", "memory_q"):
        assert policy.config[phase]["cap_renews_context"] is True
        assert policy.config[phase]["trace_lambda"] == 0.5
    with pytest.raises(ValueError, match="memory_for"):
        TrainConfig(memory_for="all")
    with pytest.raises(ValueError, match="memory_share"):
        TrainConfig(memory_share=1.0)


def test_the_training_step_limit_truncates_training_episodes_only(tmp_path: Path) -> None:
    cfg = TrainConfig(
        episodes=40,
        memory_episodes=0,
        max_repeats=10,
        episode_primitives=40,
        curriculum_config=CurriculumConfig(advance_at=2.0),
    )
    result = train(cfg, tmp_path / "limit", progress=False)
    assert all(h.primitives <= 40 for h in result.history)
    assert any(h.truncated and h.primitives == 40 for h in result.history)
    assert read_policy(result.policy).config["episode_primitives"] == 40
    # The default is the env's own limit, which evaluation keeps; below 1 is refused.
    assert TrainConfig().episode_primitives is None
    with pytest.raises(ValueError, match="episode_primitives"):
        TrainConfig(episode_primitives=0)
    with pytest.raises(SystemExit):
        main(["train", "--episode-primitives", "0", "--out", str(tmp_path / "bad")])


def test_after_the_curriculum_a_share_of_the_starts_stays_moved() -> None:
    """``after_share``: once the levels are done, that share of the episodes still starts moved
    (nearer the target, on the original start's side); 0 keeps every generated start."""

    def starts(after: float) -> list[tuple[float, float, float]]:
        cur = Curriculum("paper", CurriculumConfig(levels=1, level_window=1, after_share=after))
        cur.observe(True)  # the one level is done: the curriculum is over
        assert cur.progress(0) == 1.0
        out = []
        for episode in range(40):
            rng = np.random.default_rng(np.random.SeedSequence([5, episode]))
            lay = cur(episode, rng)["layout"]
            tx, ty = lay.target.centre
            out.append(
                (lay.robot.x, lay.robot.y, float(np.hypot(lay.robot.x - tx, lay.robot.y - ty)))
            )
        return out

    generated, half, moved = starts(0.0), starts(0.5), starts(1.0)
    # The same layouts (the share's draw comes after the layout's): only the starts differ.
    same = [g[:2] == h[:2] for g, h in zip(generated, half, strict=True)]
    assert 8 <= sum(same) <= 32, sum(same)
    assert sum(g[:2] == m[:2] for g, m in zip(generated, moved, strict=True)) <= 2
    assert np.mean([m[2] for m in moved]) < np.mean([g[2] for g in generated]) - 0.3
    with pytest.raises(ValueError, match="after_share"):
        CurriculumConfig(after_share=1.5)


def test_the_position_band_reaches_the_training_env_and_the_evaluation(tmp_path: Path) -> None:
    """``position_band`` defines the states: the training env's oracle (and vision) uses it, the
    policy file records it, and the env a policy is evaluated in uses the recorded band."""
    assert TrainConfig().position_band == StatusConfig().position_band
    cfg = TrainConfig(episodes=3, memory_episodes=0, max_repeats=10, position_band=0.0)
    result = train(cfg, tmp_path / "band0", progress=False)
    policy = load_policy(result.policy)
    assert policy.config["position_band"] == 0.0 and policy.position_band == 0.0
    for mode in ("oracle", "vision"):
        env = policy_env(policy, "paper", mode)
        assert env.unwrapped.config.status.position_band == 0.0  # type: ignore[attr-defined]
    # A default run's policy evaluates with the default band.
    default = train(dataclasses.replace(cfg, position_band=0.012), tmp_path / "band", False)
    env = policy_env(load_policy(default.policy), "paper", "oracle")
    assert env.unwrapped.config.status.position_band == 0.012  # type: ignore[attr-defined]
    # The band changes the states: the oracle's class of a centre just past a cut point.
    trained = TrainEnv("paper", "oracle", 10, None, 0.0)().unwrapped
    status = trained.config.status  # type: ignore[attr-defined]
    assert status.position(154.0, 256, previous=Position.CENTRE) is Position.RIGHT
    assert StatusConfig().position(154.0, 256, previous=Position.CENTRE) is Position.CENTRE
    with pytest.raises(ValueError, match="position_band"):
        TrainConfig(position_band=0.5)
    assert main(["train", "--position-band", "-0.1", "--out", str(tmp_path / "bad")]) == 2
    assert not (tmp_path / "bad" / "policy.npz").exists()
