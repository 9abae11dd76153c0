"""experiments/backup_values.py: a table that always backs up and one that never does, on two
held-out layouts (the counts and ratios follow from the tables, whatever the layouts)."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from stereo_sketch.actions import N_ACTIONS
from stereo_sketch.learn.policy_file import PolicyFile, stereo_state_space, write_policy
from tests.experiment_scripts import load


def _script() -> ModuleType:
    return load("backup_values")


def _table(tmp_path: Path, name: str, back: float, other: float) -> Path:
    space = stereo_state_space()
    q = np.full((space["n_states"], N_ACTIONS), other)
    q[:, 8] = back
    visits = np.ones(q.shape, dtype=np.int64)
    visits[:, 8] = 2
    policy = PolicyFile(q, visits, space, N_ACTIONS, config={"max_repeats": 10})
    return write_policy(tmp_path / name, policy)


def test_a_table_that_always_backs_up_and_one_that_never_does(tmp_path: Path) -> None:
    s = _script()
    always = s.analyse(_table(tmp_path, "always.npz", back=0.5, other=0.1), count=2)
    never = s.analyse(_table(tmp_path, "never.npz", back=0.0, other=0.5), count=2)
    for r in (always, never):
        assert sum(r["episodes"].values()) == 2
        # The ceiling's holds are the same in both: they depend on the layouts alone.
        assert r["back_up_holds"] == always["back_up_holds"]
    assert always["back_up_holds"] > 0, "no layout where back-up backs up: a void test"
    assert all(k.endswith("learner backs first: True") for k in always["episodes"])
    assert all(k.endswith("learner backs first: False") for k in never["episodes"])
    assert always["greedy_is_back"] == always["back_up_holds"] and never["greedy_is_back"] == 0
    assert always["medians"]["q_back_over_best"] == pytest.approx(1.0)
    assert never["medians"]["q_back_over_best"] == 0.0
    assert always["medians"]["back_visits"] == 2 and always["medians"]["row_visits"] == 10
    # A hold's target is γ^k · the next row's best (≤ the best) unless it reaches the goal.
    assert 0.0 <= always["medians"]["target_over_best"] <= 1.0


def test_bad_count_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        _script().main([str(tmp_path / "x.npz"), "--count", "0"])
