"""The vision-only failure tool (experiments/own_failures.py): which layouts it takes from two
``evaluate --json`` outputs, and a call without layouts refused before any episode runs."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import pytest

EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments"


def _tool() -> ModuleType:
    if str(EXPERIMENTS) not in sys.path:
        sys.path.insert(0, str(EXPERIMENTS))  # it imports vision_divergence by name
    spec = importlib.util.spec_from_file_location("own_failures", EXPERIMENTS / "own_failures.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def _evaluation(path: Path, successes: dict[str, bool]) -> Path:
    episodes = [{"layout": name, "success": ok} for name, ok in successes.items()]
    path.write_text(json.dumps({"results": {"policy p": {"episodes": episodes}}}))
    return path


def test_the_layouts_the_oracle_succeeds_on_and_the_vision_fails(tmp_path: Path) -> None:
    vision = _evaluation(
        tmp_path / "v.json", {"paper-00": True, "paper-01": False, "paper-02": False}
    )
    oracle = _evaluation(
        tmp_path / "o.json", {"paper-00": True, "paper-01": True, "paper-02": False}
    )
    assert _tool().failing(vision, oracle) == ["paper-01"]


def test_the_class_of_a_cause_drops_its_note() -> None:
    cls = _tool().cls
    assert cls("seen-said-lost (near)") == "seen-said-lost"
    assert cls("plain-read-occluded (CO)") == "plain-read-occluded"
    assert cls(None) is None


def test_no_layouts_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as stop:
        _tool().main(["--policy", str(tmp_path / "none.npz")])
    assert stop.value.code == 2
