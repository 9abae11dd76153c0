"""The transition model and the hidden-state detector: exact on an env with known aliasing,
silent on its Markov twin (same observations, same multi-peaked marginals), and the statistics
behind it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stereo_sketch.learn.qlearner import QConfig, QLearner
from stereo_sketch.learn.stats import chi2_sf, g_test, mean_interval, wilson
from stereo_sketch.learn.transitions import DetectionConfig, TransitionModel
from tests.learn_envs import ALIASED_LONGER, ALIASED_ONE_STEP, AliasEnv, X, Y, Z

RANDOM = QConfig(epsilon_start=1.0, epsilon_end=1.0)


def collect(markov: bool, episodes: int = 4000, seed: int = 0) -> TransitionModel:
    env = AliasEnv(markov=markov)
    model = TransitionModel(12, 2)
    QLearner(12, 2, RANDOM, seed=seed).fit(env, episodes=episodes, transitions=model)
    return model


@pytest.mark.parametrize("criterion", ["both", "mdl", "bonferroni"])
def test_finds_exactly_the_aliased_states(criterion: str) -> None:
    report = collect(markov=False).detect(DetectionConfig(criterion=criterion))  # type: ignore[arg-type]
    assert report.candidates == sorted([ALIASED_ONE_STEP, ALIASED_LONGER])
    assert report.confirmed == [ALIASED_ONE_STEP]
    strongest = report.evidence[0]
    assert strongest.state == ALIASED_ONE_STEP and strongest.test.p < 1e-12
    assert strongest.test.gain_bits > 100
    assert report.contexts[ALIASED_ONE_STEP] == [0, 1]  # entered from S1 and S2


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_silent_on_the_markov_version(seed: int) -> None:
    model = collect(markov=True, seed=seed)
    # The Markov X has two likely successors: multiple peaks alone are no evidence.
    p = model.probabilities(X, 0)
    assert set(p) == {Y + 12, Z + 12} and min(p.values()) > 0.4
    report = model.detect()
    assert report.tests >= 4
    assert report.candidates == [] and report.confirmed == []


def test_mle_and_terminal_outcomes() -> None:
    model = TransitionModel(3, 1)
    for _ in range(3):
        model.record(-1, -1, 0, 0, 1, False, 0.0)
    model.record(-1, -1, 0, 0, 2, True, 1.0)
    assert model.probabilities(0, 0) == {1: 0.75, 2 + 3: 0.25}
    mle, n = model.mle()
    assert n == 3 and mle[(0, 0)] == [(1, 0.75, 0.0), (5, 0.25, 1.0)]
    assert model.total == 4
    again = TransitionModel.from_arrays(model.to_arrays())
    assert again.counts == model.counts and again.reward_sums == model.reward_sums


def test_report_outputs() -> None:
    report = collect(markov=False, episodes=1500).detect()
    text = report.to_markdown()
    assert "confirmed" in text and "| 2 |" in text
    png = report.plot(report.evidence[0])
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    data = report.to_json()
    assert data["confirmed"] == [ALIASED_ONE_STEP]


def test_chi2_tail_and_g_test() -> None:
    # Table values of the chi-square law.
    assert chi2_sf(3.841458820694124, 1) == pytest.approx(0.05, abs=1e-9)
    assert chi2_sf(18.307038053275146, 10) == pytest.approx(0.05, abs=1e-9)
    assert chi2_sf(2.0, 2) == pytest.approx(math.exp(-1.0), abs=1e-12)
    assert chi2_sf(0.0, 3) == 1.0 and chi2_sf(5.0, 0) == 1.0
    independent = g_test(np.array([[50, 50], [100, 100]]))
    assert independent.g == pytest.approx(0.0, abs=1e-9) and independent.p == pytest.approx(1.0)
    assert independent.gain_bits < 0
    dependent = g_test(np.array([[90, 10], [10, 90]]))
    assert dependent.p < 1e-20 and dependent.gain_bits > 0 and dependent.df == 1
    assert g_test(np.array([[5, 0], [7, 0]])).df == 0  # one outcome only: nothing to test


def test_intervals() -> None:
    iv = wilson(0, 10)
    assert iv.value == 0.0 and iv.low == 0.0 and 0.25 < iv.high < 0.35
    iv = wilson(85, 100)
    assert iv.low < 0.85 < iv.high and iv.high - iv.low < 0.15
    rng = np.random.default_rng(0)
    m = mean_interval([1.0, 2.0, 3.0, 4.0], rng)
    assert m.low < 2.5 < m.high
    assert math.isnan(mean_interval([], rng).value)
