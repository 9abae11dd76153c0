"""``stereo-sketch sweep``: seeds as Ray tasks, and a table that the same sweep gives again."""

from __future__ import annotations

import argparse
import json
import math
import socket
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stereo_sketch.cli import main
from stereo_sketch.commands.sweep import (
    INSTALL_HINT,
    SweepTask,
    check_address,
    parse_seeds,
    run_task,
)
from stereo_sketch.commands.train import TrainConfig
from stereo_sketch.experiments.sweep_table import FIGURES, build_table, spread, table_text
from stereo_sketch.learn.policy_file import read_policy

TINY = ["--seeds", "0-1", "--episodes", "30", "--memory-episodes", "10", "--count", "2"]


def test_seeds_parse_ranges_and_lists() -> None:
    assert parse_seeds("0-9") == list(range(10))
    assert parse_seeds("4") == [4]
    assert parse_seeds("0,3,5-7,3") == [0, 3, 5, 6, 7]
    for bad in ("", "a", "3-1", "-1", "1-", "0,,2"):
        with pytest.raises(argparse.ArgumentTypeError, match="expected seeds"):
            parse_seeds(bad)


def test_spread_skips_missing_values() -> None:
    s = spread([0.5, float("nan"), 1.0, 0.0])
    assert s["n"] == 3 and s["mean"] == 0.5 and s["min"] == 0.0 and s["max"] == 1.0
    assert s["std"] == pytest.approx(0.5)
    assert math.isnan(spread([0.25])["std"])
    assert all(math.isnan(float(v)) for k, v in spread([float("nan")]).items() if k != "n")


def test_table_groups_by_config_and_keeps_every_seed() -> None:
    figures = {key: 0.0 for key, _, _ in FIGURES}
    rows = [
        {"config": "oracle", "seed": 3, "figures": {**figures, "success": 1.0}},
        {"config": "vision", "seed": 3, "figures": figures},
        {"config": "oracle", "seed": 1, "figures": {**figures, "success": 0.5}},
    ]
    table = build_table(rows, {"scenario": "paper", "layouts": 2})
    oracle = table["configs"]["oracle"]
    assert oracle["seeds"] == [3, 1]
    assert oracle["figures"]["success"]["per_seed"] == [1.0, 0.5]
    assert oracle["figures"]["success"]["mean"] == 0.75
    assert list(table["configs"]) == ["oracle", "vision"]
    assert "oracle (2 seeds: 3, 1)" in table_text(table)


def test_without_ray_the_command_says_how_to_install_it(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    assert main(["sweep", *TINY, "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("stereo-sketch sweep: ") and INSTALL_HINT in err
    assert not (tmp_path / "s").exists()


def test_bad_seeds_are_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--seeds", "5-2"])
    assert exc.value.code == 2
    assert "expected seeds" in capsys.readouterr().err


def test_a_local_ray_sweep_twice_gives_the_same_table(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="the dev extra installs Ray")
    texts = []
    for k in (1, 2):
        out = tmp_path / f"sweep{k}"
        assert main(["sweep", *TINY, "--cpus", "2", "--out", str(out)]) == 0
        texts.append((out / "sweep.json").read_text())
        assert (out / "sweep.png").read_bytes().startswith(b"\x89PNG")
        assert (out / "sweep.txt").read_text().startswith("sweep: scenario paper")
    assert texts[0] == texts[1]
    table = json.loads(texts[0])
    block = table["configs"]["oracle"]
    # 30 plain episodes, and the 10 memory ones where the plain phase found a hidden state.
    hidden = block["figures"]["hidden_states"]["per_seed"]
    assert table["runs"] == [
        {"config": "oracle", "seed": s, "episodes": 30 + 10 * (h > 0)}
        for s, h in zip((0, 1), hidden, strict=True)
    ]
    assert block["seeds"] == [0, 1]
    assert set(block["figures"]) == {key for key, _, _ in FIGURES}
    # The seeds' runs differ, and the policies came back from the workers.
    q = [
        read_policy(tmp_path / "sweep1" / "policies" / "oracle" / f"seed{s}.npz").q for s in (0, 1)
    ]
    assert not np.array_equal(q[0], q[1])
    # A Ray task gives what the same run gives in this process.
    task = SweepTask(TrainConfig(seed=1, episodes=30, memory_episodes=10, checkpoint_every=40), 2)
    here = run_task(task)["figures"]
    for key, _, _ in FIGURES:
        value = block["figures"][key]["per_seed"][1]
        assert (value is None and math.isnan(here[key])) or value == here[key]
    # A second sweep into a folder that holds one is refused before any work.
    assert main(["sweep", *TINY, "--out", str(tmp_path / "sweep1")]) == 2


def _port_nothing_listens_on() -> int:
    """A local TCP port that was free a moment ago (bound, then closed, never listened on)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
    return port


@pytest.mark.slow
def test_a_wrong_address_fails_within_the_connect_timeout(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("ray", reason="the dev extra installs Ray")
    address = f"127.0.0.1:{_port_nothing_listens_on()}"
    start = time.monotonic()
    args = ["sweep", *TINY, "--address", address, "--connect-timeout", "3"]
    assert main([*args, "--out", str(tmp_path / "s")]) == 2
    # Ray alone retries such an address for minutes; the handshake gives up at 3 s.
    assert time.monotonic() - start < 30
    err = capsys.readouterr().err
    assert err.startswith("stereo-sketch sweep: --address ")
    assert address in err and "3 s" in err and "--connect-timeout" in err
    assert not (tmp_path / "s" / "sweep.json").exists()


def test_the_connect_timeout_must_be_positive(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--address", "auto", "--connect-timeout", "0"])
    assert exc.value.code == 2
    assert "--connect-timeout" in capsys.readouterr().err


@pytest.mark.slow
def test_the_handshake_joins_a_live_cluster() -> None:
    ray = pytest.importorskip("ray", reason="the dev extra installs Ray")
    assert not ray.is_initialized()
    ray.init(address="local", num_cpus=1, include_dashboard=False)
    try:
        address = ray.get_runtime_context().gcs_address
        check_address(address, 120.0)  # no error: a driver in a child process joined it
    finally:
        ray.shutdown()
