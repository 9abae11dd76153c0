"""The hand-written policies of experiments/state_policies.py: their rules, and a tiny run."""

from __future__ import annotations

import json
from pathlib import Path
from types import ModuleType

import pytest

from stereo_sketch.actions import HOLD_CAP
from stereo_sketch.states import Appearance, Disparity, ImageStatus, Position, Side, StereoState
from tests.experiment_scripts import load


def _bench() -> ModuleType:
    return load("state_policies")


def _seen(
    appearance: Appearance, position: Position, disparity: Disparity = Disparity.MIDDLE
) -> ImageStatus:
    return ImageStatus.seen(appearance, position, disparity)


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


COMPLETELY_MIDDLE = StereoState(
    _seen(Appearance.COMPLETELY_OCCLUDED, Position.RIGHT),
    _seen(Appearance.COMPLETELY_OCCLUDED, Position.CENTRE),
).id
OCCLUDED_FAR = StereoState(
    _seen(Appearance.RIGHT_OCCLUDED, Position.CENTRE, Disparity.FAR),
    _seen(Appearance.RIGHT_OCCLUDED, Position.CENTRE, Disparity.FAR),
).id


def test_the_back_up_policy_backs_up_while_occluded_at_a_middle_distance_then_goes_round() -> None:
    b = _bench()
    policy = b.BackUp()
    assert [policy(COMPLETELY_MIDDLE) for _ in range(2)] == [b.BACK, b.BACK]
    assert policy(OCCLUDED) == b.BACK
    # Far now: the detour of ``phases`` (pass on the left of a right-reaching occluder) ...
    assert policy(OCCLUDED_FAR) == b.SPIN_LEFT
    # ... and no more backing up in this episode, even at a middle distance again.
    assert policy(OCCLUDED) == b.SPIN_LEFT
    assert [policy(LOST_RIGHT) for _ in range(2)] == [b.AHEAD, b.SPIN_RIGHT]


def test_the_back_up_policy_does_not_back_up_from_a_clear_or_near_view() -> None:
    b = _bench()
    assert b.BackUp()(CLEAR_AT_RIGHT) == b.TURN_RIGHT
    near = StereoState(
        _seen(Appearance.RIGHT_OCCLUDED, Position.CENTRE, Disparity.NEAR),
        _seen(Appearance.RIGHT_OCCLUDED, Position.CENTRE, Disparity.NEAR),
    ).id
    assert b.BackUp()(near) == b.SPIN_LEFT


@pytest.mark.slow
def test_a_tiny_run_reports_every_policy_and_its_failures_by_cause(tmp_path: Path) -> None:
    out = tmp_path / "policies.json"
    assert _bench().main(["--count", "2", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["layouts"] == 2 and r["hold_cap"] == HOLD_CAP
    assert set(r["policies"]) == {"reactive", "blind-drive", "phases", "back-up"}
    for v in r["policies"].values():
        s, c = v["success_rate"]["value"], v["collision_rate"]["value"]
        assert 0.0 <= s + c <= 1.0
        assert set(v["failures"]) == {"wall", "obstacle", "target", "truncation", "other"}
        assert sum(v["failures"].values()) == round(2 * (1 - s))
        assert v["failures"]["wall"] + v["failures"]["obstacle"] + v["failures"]["target"] == round(
            2 * c
        )
        assert 0 <= v["successes_backed_up_first"] <= round(2 * s)
