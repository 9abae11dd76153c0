"""The divergence tool (experiments/vision_divergence.py): how a vision status that differs
from the oracle's is classed, and a bad layout name refused before any episode runs."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from stereo_sketch.states import Appearance, Disparity, ImageStatus, Position, Side

TOOL = Path(__file__).resolve().parent.parent / "experiments" / "vision_divergence.py"


def _tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location("vision_divergence", TOOL)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


class _Measure:
    def __init__(self, disparity_px: float) -> None:
        self.disparity_px = disparity_px


def _seen(a: Appearance, p: Position = Position.CENTRE, d: Disparity = Disparity.MIDDLE) -> Any:
    return ImageStatus.seen(a, p, d)


def test_each_disagreement_gets_its_class() -> None:
    cause = _tool().image_cause
    no, lo, ro, co = (
        Appearance.NO_OCCLUSION,
        Appearance.LEFT_OCCLUDED,
        Appearance.RIGHT_OCCLUDED,
        Appearance.COMPLETELY_OCCLUDED,
    )
    lost_l, lost_r = ImageStatus.lost_into(Side.LEFT), ImageStatus.lost_into(Side.RIGHT)
    assert cause(_seen(lo), _seen(lo), None) is None
    assert cause(_seen(no), lost_l, _Measure(30.0)) == "seen-said-lost"
    assert cause(_seen(no), lost_l, _Measure(70.0)) == "seen-said-lost (near)"
    assert cause(lost_l, _seen(no), None) == "lost-said-seen"
    assert cause(lost_l, lost_r, None) == "lost-side"
    assert cause(_seen(no), _seen(co), None) == "plain-read-occluded (CO)"
    assert cause(_seen(ro), _seen(no), None) == "occluded-read-plain"
    assert cause(_seen(lo), _seen(ro), None) == "occlusion-side"
    assert cause(_seen(no), _seen(no, Position.LEFT), None) == "position"
    assert cause(_seen(no), _seen(no, d=Disparity.NEAR), None) == "disparity"


def test_an_unknown_layout_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as stop:
        _tool().main(["--policy", str(tmp_path / "none.npz"), "--layouts", "paper-x"])
    assert stop.value.code == 2


def test_a_missing_policy_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        _tool().main(["--policy", str(tmp_path / "none.npz"), "--layouts", "paper-03"])
    assert stop.value.code == 2
    assert "no such policy file" in capsys.readouterr().err


def test_first_frames_count_every_image_that_both_see() -> None:
    from stereo_sketch.experiments.evaluation import heldout_layouts

    agree, total, confusions = _tool().first_frames(heldout_layouts("paper", 3))
    assert 0 < total <= 6
    assert agree + sum(confusions.values()) == total
