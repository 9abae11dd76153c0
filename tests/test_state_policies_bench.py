"""The hand-written policies of benches/state_policies.py: their rules, and a tiny run."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

from stereo_sketch.states import Appearance, Disparity, ImageStatus, Position, Side, StereoState

BENCH = Path(__file__).resolve().parent.parent / "benches" / "state_policies.py"


def _bench() -> ModuleType:
    spec = importlib.util.spec_from_file_location("state_policies", BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _seen(appearance: Appearance, position: Position) -> ImageStatus:
    return ImageStatus.seen(appearance, position, Disparity.MIDDLE)


LOST_RIGHT = StereoState(ImageStatus.lost_into(Side.RIGHT), ImageStatus.lost_into(Side.RIGHT)).id
# Right side occluded in both images: the occluder reaches right, so pass it on the left.
OCCLUDED = StereoState(
    _seen(Appearance.RIGHT_OCCLUDED, Position.CENTRE),
    _seen(Appearance.RIGHT_OCCLUDED, Position.CENTRE),
).id
CLEAR_AT_RIGHT = StereoState(
    _seen(Appearance.NO_OCCLUSION, Position.RIGHT),
    _seen(Appearance.NO_OCCLUSION, Position.RIGHT),
).id


def test_the_reactive_policy_spins_away_from_the_reach_and_back_to_a_lost_target() -> None:
    b = _bench()
    policy = b.Reactive()
    assert policy(OCCLUDED) == b.SPIN_LEFT
    assert policy(CLEAR_AT_RIGHT) == b.TURN_RIGHT
    assert policy(LOST_RIGHT) == policy(LOST_RIGHT) == b.SPIN_RIGHT


def test_the_blind_drive_goes_on_once_after_losing_the_target_then_turns_back() -> None:
    b = _bench()
    policy = b.Reactive(blind_drive=True)
    assert policy(OCCLUDED) == b.SPIN_LEFT
    assert [policy(LOST_RIGHT) for _ in range(3)] == [b.AHEAD, b.SPIN_RIGHT, b.SPIN_RIGHT]
    # Seen again, then lost again: a new blind drive.
    assert policy(CLEAR_AT_RIGHT) == b.TURN_RIGHT
    assert policy(LOST_RIGHT) == b.AHEAD


def test_the_phases_policy_keeps_its_detour_through_a_clear_view() -> None:
    b = _bench()
    policy = b.Phases()
    assert policy(OCCLUDED) == b.SPIN_LEFT
    # Clear in between: the reactive policy would turn back (right) here; the detour goes on.
    assert policy(CLEAR_AT_RIGHT) == b.SPIN_LEFT
    assert [policy(LOST_RIGHT) for _ in range(2)] == [b.AHEAD, b.SPIN_RIGHT]
    # Seen clear after the blind drive: pursue it.
    assert policy(CLEAR_AT_RIGHT) == b.TURN_RIGHT


def test_a_tiny_run_reports_every_policy(tmp_path: Path) -> None:
    out = tmp_path / "policies.json"
    assert _bench().main(["--count", "2", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["layouts"] == 2 and set(r["policies"]) == {"reactive", "blind-drive", "phases"}
    for v in r["policies"].values():
        s, c = v["success_rate"]["value"], v["collision_rate"]["value"]
        assert 0.0 <= s + c <= 1.0
        assert sum(v["collisions_with"].values()) == round(2 * c)
