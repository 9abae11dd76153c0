"""``experiments/seed_spread.py``: two groups of policies on the same held-out layouts, the
permutation test of their means, and clear errors for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stereo_sketch.actions import Wheel, action_of
from stereo_sketch.commands.evaluate import evaluate_policy
from stereo_sketch.experiments.evaluation import easy_starts, heldout_layouts
from stereo_sketch.learn.qlearner import QLearner
from stereo_sketch.states import N_STATES
from tests.experiment_scripts import load
from tests.hand_policies import write_stereo_policy

seed_spread = load("seed_spread")


def test_the_permutation_p_counts_the_splits_as_extreme_as_the_observed_one() -> None:
    # Fully apart: of the C(6, 3) = 20 splits only the observed one and its mirror are as far.
    assert seed_spread.permutation_p([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]) == pytest.approx(2 / 20)
    # The same values in both groups: every split is at least as far as 0.
    assert seed_spread.permutation_p([0.5, 0.7], [0.7, 0.5]) == 1.0
    # Groups of one and three: every singleton of 0.9, 0.1, 0.1, 0.9 is as far from the rest.
    p = seed_spread.permutation_p([0.9], [0.1, 0.1, 0.9])
    assert p == pytest.approx(1.0)
    # Only the 0.9 on its own is as far as the observed split (0.8 against 0.27).
    p = seed_spread.permutation_p([0.9], [0.1, 0.1, 0.1])
    assert p == pytest.approx(1 / 4)
    with pytest.raises(ValueError, match="at least one"):
        seed_spread.permutation_p([], [0.1])


def test_within_counts_the_values_inside_the_reference_range() -> None:
    assert seed_spread.within([0.80, 0.83, 0.92, 0.93], [0.83, 0.88, 0.92]) == 2


def _policy(path: Path, action: int) -> Path:
    learner = QLearner(N_STATES, 9)
    learner.q[:, action] = 1.0
    return write_stereo_policy(path, learner, 20)


@pytest.mark.slow
def test_two_groups_side_by_side_on_the_same_layouts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ahead = _policy(tmp_path / "ahead.npz", action_of(Wheel.FORWARD, Wheel.FORWARD))
    spin = _policy(tmp_path / "spin.npz", action_of(Wheel.FORWARD, Wheel.BACKWARD))
    out = tmp_path / "spread.json"
    argv = ["--group", "a", str(ahead), str(spin), "--group", "b", str(spin)]
    cache = tmp_path / "cache"
    assert seed_spread.main([*argv, "--count", "3", "--json", str(out), "--cache", str(cache)]) == 0
    data = json.loads(out.read_text())
    # One file a policy (spin is in both groups); a second run takes the same figures from it.
    assert len(list(cache.iterdir())) == 2
    again = tmp_path / "again.json"
    assert (
        seed_spread.main([*argv, "--count", "3", "--json", str(again), "--cache", str(cache)]) == 0
    )
    assert json.loads(again.read_text()) == data
    # Each row is what `evaluate` says of that file on the same layouts, own and easy starts.
    layouts = heldout_layouts("paper", 3)
    for row in data["policies"]:
        own, _, _ = evaluate_policy(row["path"], layouts, "paper", "oracle")
        easy, _, _ = evaluate_policy(row["path"], easy_starts(layouts), "paper", "oracle")
        assert row["own"] == own.success.value
        assert row["easy"] == easy.success.value
        assert row["both"] == pytest.approx((row["own"] + row["easy"]) / 2)
    a = [r for r in data["policies"] if r["group"] == "a"]
    assert data["groups"]["a"]["own"]["mean"] == pytest.approx(sum(r["own"] for r in a) / 2)
    assert data["against_first"]["b"]["easy"]["of"] == 1
    text = capsys.readouterr().out
    assert "| against a | figure |" in text and str(ahead) in text


def test_bad_input_is_refused_before_any_episode(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.npz"
    bad.write_text("not a policy")
    good = _policy(tmp_path / "good.npz", 0)
    assert seed_spread.main(["--group", "a", str(good), "--group", "b", str(bad)]) == 2
    assert "bad.npz" in capsys.readouterr().err
    json_dir = ["--group", "a", str(good), "--group", "b", str(good), "--json", str(tmp_path)]
    assert seed_spread.main(json_dir) == 2
    assert "--json" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        seed_spread.main(["--group", "a", str(good)])  # one group only
    with pytest.raises(SystemExit):
        seed_spread.main(["--group", "a", str(good), "--group", "a", str(good)])
    with pytest.raises(SystemExit):
        seed_spread.main(["--group", "a", "--group", "b", str(good)])  # a group without files
