"""Checkpoint selection (``train --select-every``): the kept table is the best-scoring one, the
learning itself is untouched, the validation layouts are the run seed's own (never held-out
nor training episodes'), the score is what evaluation gives, and a resume keeps the choice."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from stereo_sketch.cli import main
from stereo_sketch.commands.common import policy_env
from stereo_sketch.commands.train import TrainConfig, trainer_for
from stereo_sketch.commands.train_config import parse_train_config
from stereo_sketch.experiments.curriculum import CurriculumConfig
from stereo_sketch.experiments.evaluation import evaluate, heldout_layouts
from stereo_sketch.experiments.selection import validation_layouts
from stereo_sketch.learn.episode import episode_seed
from stereo_sketch.learn.memory import MemoryAugmentedStates
from stereo_sketch.learn.policy_file import read_policy
from stereo_sketch.learn.transitions import DetectionConfig
from stereo_sketch.sim.layout import Layout
from stereo_sketch.sim.scenarios import generate

SHORT = ["--episodes", "80", "--memory-episodes", "30", "--checkpoint-every", "20", "--quiet"]
SHORT += ["--detect-min-samples", "12", "--detect-min-context", "4", "--curriculum-advance", "2"]
SHORT += ["--max-repeats", "10"]
SELECT = ["--select-every", "10", "--select-layouts", "2"]


def _shape(lay: Layout) -> Layout:
    return dataclasses.replace(lay, name="")


def test_the_validation_layouts_are_the_seeds_own_and_no_one_elses() -> None:
    own, easy = validation_layouts("paper", 0, 6)
    again, _ = validation_layouts("paper", 0, 6)
    other, _ = validation_layouts("paper", 1, 6)
    assert [_shape(a) for a in own] == [_shape(b) for b in again]
    assert not {repr(_shape(a)) for a in own} & {repr(_shape(b)) for b in other}
    # The easy starts are the same layouts with the robot moved, and nearer the target.
    for a, b in zip(own, easy, strict=True):
        assert a.obstacles == b.obstacles and a.target == b.target
        d = [
            np.hypot(x.robot.x - x.target.centre[0], x.robot.y - x.target.centre[1]) for x in (a, b)
        ]
        assert d[1] <= d[0]
    # Never a held-out layout, never a training episode's layout.
    held = {repr(_shape(lay)) for lay in heldout_layouts("paper", 20)}
    trained = {
        repr(_shape(generate("paper", np.random.default_rng(episode_seed(0, i)))))
        for i in range(40)
    }
    assert not {repr(_shape(a)) for a in own} & (held | trained)


class Scripted:
    """A selector with fixed scores; it keeps every table it was shown."""

    def __init__(self, scores: list[float]) -> None:
        self.scores = scores
        self.tables: list[NDArray[np.float64]] = []

    def score(
        self, q: NDArray[np.float64], memory: MemoryAugmentedStates | None, renews: bool
    ) -> dict[str, Any]:
        self.tables.append(q.copy())
        return {"score": self.scores[len(self.tables) - 1]}


def _config() -> TrainConfig:
    """SHORT's run with selection every 10 memory-phase episodes."""
    return TrainConfig(
        episodes=80,
        memory_episodes=30,
        checkpoint_every=20,
        max_repeats=10,
        select_every=10,
        detection=DetectionConfig(min_samples=12, min_context=4),
        curriculum_config=CurriculumConfig(advance_at=2.0),
    )


@pytest.mark.slow
@pytest.mark.parametrize(("scores", "chosen"), [([1.0, 3.0, 2.0], 1), ([1.0, 3.0, 3.0], 2)])
def test_the_kept_table_is_the_best_scoring_one(
    tmp_path: Path, scores: list[float], chosen: int
) -> None:
    out = tmp_path / "run"
    out.mkdir()
    trainer = trainer_for(_config(), out, progress=False)
    trainer.selector = selector = Scripted(scores)
    trainer.run()
    # Scored at memory-phase episodes 10, 20 and 30 (the end), not once more at the end.
    assert [e["episode"] for e in trainer.selection] == [10, 20, 30]
    kept, last = read_policy(out / "policy.npz"), read_policy(out / "policy_last.npz")
    np.testing.assert_array_equal(kept.q, selector.tables[chosen])
    np.testing.assert_array_equal(last.q, selector.tables[-1])
    if chosen != 2:
        assert not np.array_equal(kept.q, last.q), "the tables did not change: a void test"
    assert kept.memory is not None and kept.memory.table == last.memory.table  # type: ignore[union-attr]
    assert kept.training["selection"]["chosen"]["episode"] == 10 * (chosen + 1)
    summary = json.loads((out / "train.json").read_text())
    assert summary["selection"]["chosen"]["episode"] == 10 * (chosen + 1)


@pytest.fixture(scope="module")
def plain_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("plain")
    assert main(["train", *SHORT, "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def selected_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("selected")
    assert main(["train", *SHORT, *SELECT, "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_selection_leaves_the_learning_alone_and_scores_as_evaluation_does(
    plain_run: Path, selected_run: Path
) -> None:
    plain = read_policy(plain_run / "policy.npz")
    last = read_policy(selected_run / "policy_last.npz")
    assert plain.memory is not None, "the short run found no hidden state"
    np.testing.assert_array_equal(plain.q, last.q)
    np.testing.assert_array_equal(plain.visits, last.visits)
    assert not (plain_run / "policy_last.npz").exists()
    summary = json.loads((selected_run / "train.json").read_text())
    log = summary["selection"]["log"]
    assert [e["episode"] for e in log] == [10, 20, 30]
    # The final table's validation score is what `evaluate` gives it on those layouts.
    own, easy = validation_layouts("paper", 0, 2)
    env = policy_env(last, "paper", "oracle")
    for kind, layouts in (("own", own), ("easy", easy)):
        result, _ = evaluate(env, last.player(), layouts)  # as the file says to play it
        assert log[-1][kind] == round(result.success.value * 2)
    kept = read_policy(selected_run / "policy.npz")
    assert kept.config["select_every"] == 10 and kept.config["select_layouts"] == 2
    best = max(e["score"] for e in log)
    assert kept.training["selection"]["chosen"]["score"] == best
    # `--force` removes the last table too.
    assert main(["train", *SHORT, "--out", str(selected_run), "--force"]) == 0
    assert not (selected_run / "policy_last.npz").exists()


@pytest.mark.slow
def test_a_resumed_run_keeps_the_choice(tmp_path: Path) -> None:
    whole, split = tmp_path / "whole", tmp_path / "split"
    scores = [2.0, 1.0, 1.5]
    # Interrupted 5 episodes after the memory phase's checkpoint at its episode 20, which holds
    # the scores of 10 and 20; the best so far (10) is not the final table.
    runs = []
    for out, stop in ((whole, None), (split, 105)):
        out.mkdir()
        trainer = trainer_for(_config(), out, progress=False, interrupt_after=stop)
        trainer.selector = Scripted(scores)
        runs.append(trainer.run())
    assert runs[1].interrupted
    trainer = trainer_for(_config(), split, progress=False)
    trainer.resume()
    assert [e["episode"] for e in trainer.selection] == [10, 20]
    trainer.selector = Scripted(scores[2:])
    trainer.run()
    a, b = read_policy(whole / "policy.npz"), read_policy(split / "policy.npz")
    np.testing.assert_array_equal(a.q, b.q)
    assert a.training["selection"] == b.training["selection"]
    assert a.training["selection"]["chosen"]["episode"] == 10


def test_the_selection_options_are_checked() -> None:
    assert TrainConfig().select_every == 0  # off by default: policy.npz is the final table
    with pytest.raises(ValueError, match="select_every"):
        TrainConfig(select_every=-1)
    with pytest.raises(ValueError, match="select_layouts"):
        TrainConfig(select_layouts=0)
    cfg = parse_train_config("select_every = 500\nselect_layouts = 30\n")
    assert (cfg.select_every, cfg.select_layouts) == (500, 30)
