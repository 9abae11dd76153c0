"""The accuracy experiment (experiments/state_accuracy.py): a tiny run over two seeds pools them."""

from __future__ import annotations

import json
from pathlib import Path
from types import ModuleType

import pytest

from tests.experiment_scripts import load


def _bench() -> ModuleType:
    return load("state_accuracy")


def test_two_seeds_are_pooled_and_reported_each(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "accuracy.json"
    args = ["--episodes", "2", "--steps", "3", "--seed", "0", "1", "--json", str(out)]
    assert _bench().main(args) == 0
    r = json.loads(out.read_text())
    assert r["seeds"] == [0, 1] and r["episodes"] == 4
    seeds = r["per_seed"]
    assert set(seeds) == {"0", "1"}
    assert r["images"] == seeds["0"]["images"] + seeds["1"]["images"] > 0
    # Each image counts once in the pool: the pooled whole status lies between the seeds'.
    low, high = sorted(s["whole_status_pct"] for s in seeds.values())
    assert low <= r["whole_status_pct"] <= high
    printed = capsys.readouterr().out
    assert "seed 0:" in printed and "seed 1:" in printed


def test_one_seed_is_the_default_and_prints_no_per_seed_lines(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "accuracy.json"
    assert _bench().main(["--episodes", "1", "--steps", "2", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["seeds"] == [0] and list(r["per_seed"]) == ["0"]
    assert r["per_seed"]["0"]["images"] == r["images"]
    assert "seed 0:" not in capsys.readouterr().out
