"""``train``'s configuration: each default once (in the dataclasses), a ``--config`` TOML file,
flags over the file, and a bad file's error naming the file and the key."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import pytest

from stereo_sketch.cli import main
from stereo_sketch.commands.train import (
    TrainConfig,
    TrainConfigError,
    config_from_args,
    load_train_config,
)
from stereo_sketch.commands.train_config import add_flags
from stereo_sketch.learn.cycle_breaker import CYCLE_REPEATS


def parse(argv: list[str]) -> TrainConfig:
    p = argparse.ArgumentParser()
    add_flags(p)
    return config_from_args(p.parse_args(argv))


def test_no_flags_give_the_dataclass_defaults() -> None:
    assert parse([]) == TrainConfig()


def test_flags_set_both_phases_as_before() -> None:
    cfg = parse(["--alpha", "0.3", "--epsilon-start", "0.5", "--epsilon-decay", "100"])
    assert cfg.q.alpha == cfg.memory_q.alpha == 0.3
    assert cfg.q.epsilon_start == 0.5 and cfg.memory_q.epsilon_start == 0.2
    assert cfg.q.epsilon_decay_episodes == cfg.q.temperature_decay_episodes == 100
    assert cfg.memory_q.epsilon_decay_episodes == TrainConfig().memory_q.epsilon_decay_episodes
    assert parse(["--no-curriculum"]).curriculum is False
    assert parse(["--steps", "50"]).episodes is None
    # Steps by visits with the memory phase's warm values counted as one return: the default.
    assert TrainConfig().q.alpha_by_visits and TrainConfig().memory_q.alpha_by_visits
    assert TrainConfig().q.prior_visits == 0 and TrainConfig().memory_q.prior_visits == 1
    assert parse([]) == TrainConfig()
    plain = parse(["--no-alpha-by-visits"])
    assert not plain.q.alpha_by_visits and not plain.memory_q.alpha_by_visits
    warm = parse(["--warm-visits", "2"])
    assert warm.memory_q.prior_visits == 2 and warm.q.prior_visits == 0
    assert parse(["--warm-visits", "0"]).memory_q.prior_visits == 0
    greedy_end = parse(["--epsilon-end", "0.1", "--memory-epsilon-end", "0"])
    assert greedy_end.q.epsilon_end == 0.1 and greedy_end.memory_q.epsilon_end == 0.0
    probes = parse(["--greedy-every", "10"])
    assert probes.memory_q.greedy_every == 10 and probes.q.greedy_every == 0
    risky = parse(["--collision-reward", "-0.5"])
    assert risky.q.collision_reward == -0.5 and risky.memory_q.collision_reward == -0.5
    assert parse([]).memory_q.collision_reward == 0.0  # the paper's: no penalty
    still = parse(["--idle-reward", "-0.2"])
    assert still.q.idle_reward == -0.2 and still.memory_q.idle_reward == -0.2
    assert parse([]).q.idle_reward == 0.0
    assert parse([]).cycle_repeats == CYCLE_REPEATS
    assert parse(["--cycle-repeats", "0"]).cycle_repeats == 0  # the paper's plain greedy


def test_a_file_sets_values_and_flags_override_it(tmp_path: Path) -> None:
    path = tmp_path / "train.toml"
    path.write_text(
        'seed = 3\nobs_mode = "vision"\nmemory_episodes = 7\n'
        '[q]\nalpha = 0.25\ntrace = "watkins"\n[detection]\nmin_samples = 11\n'
        "[curriculum]\nstart_distance = 0.9\n"
    )
    cfg = load_train_config(path)
    assert (cfg.seed, cfg.obs_mode, cfg.memory_episodes) == (3, "vision", 7)
    assert cfg.q.alpha == 0.25 and cfg.q.trace == "watkins"
    assert cfg.memory_q == TrainConfig().memory_q  # a table the file leaves out keeps defaults
    assert cfg.detection.min_samples == 11 and cfg.curriculum_config.start_distance == 0.9
    over = parse(["--config", str(path), "--seed", "5", "--alpha", "0.4"])
    assert over.seed == 5 and over.q.alpha == over.memory_q.alpha == 0.4
    assert over.memory_episodes == 7 and over.obs_mode == "vision"
    assert over == dataclasses.replace(
        cfg, seed=5, q=dataclasses.replace(cfg.q, alpha=0.4), memory_q=over.memory_q
    )


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("seed = ", "not valid TOML"),
        ("sede = 1", "unknown key 'sede'"),
        ("[q]\nalfa = 0.1", "[q] unknown key 'alfa'"),
        ("[q]\nalpha = 2.0", "alpha must be in (0, 1]"),
        ('[q]\nalpha = "x"', "alpha"),
        ("episodes = 0", "episodes must be >= 1"),
        ('memory_for = "all"', "memory_for must be one of"),
        ("q = 1", "q must be a table"),
    ],
)
def test_a_bad_file_is_an_error_naming_file_and_key(
    tmp_path: Path, text: str, words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(TrainConfigError, match=r"bad\.toml") as info:
        load_train_config(path)
    assert words in str(info.value)
    out = tmp_path / "run"
    assert main(["train", "--config", str(path), "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and words in err
    assert not out.exists() or not any(out.iterdir())


def test_a_missing_file_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(TrainConfigError, match="no such config file"):
        load_train_config(tmp_path / "none.toml")


def test_steps_in_a_file_replace_the_episode_budget(tmp_path: Path) -> None:
    path = tmp_path / "steps.toml"
    path.write_text("steps = 40\n")
    cfg = load_train_config(path)
    assert cfg.steps == 40 and cfg.episodes is None
    assert parse(["--config", str(path), "--episodes", "9"]).steps is None
