"""The state space: encoding, the goal of Table 1, geometric consistency, and the class cuts."""

from __future__ import annotations

import pytest

from stereo_sketch import _native
from stereo_sketch.states import (
    GOAL_ID,
    GOAL_STATE,
    N_IMAGE_STATUSES,
    N_SEEN,
    N_STATES,
    Appearance,
    Disparity,
    ImageStatus,
    Position,
    Side,
    StereoState,
    consistent_state_ids,
    is_consistent,
)
from stereo_sketch.status_config import StatusConfig


def test_sizes_follow_the_paper_triplet_and_two_lost_statuses() -> None:
    assert N_SEEN == 4 * 3 * 3
    assert N_IMAGE_STATUSES == 38
    assert N_STATES == 38 * 38 == 1444


def test_every_image_status_index_round_trips_and_is_distinct() -> None:
    statuses = [ImageStatus.from_index(i) for i in range(N_IMAGE_STATUSES)]
    assert [s.index for s in statuses] == list(range(N_IMAGE_STATUSES))
    assert len(set(statuses)) == N_IMAGE_STATUSES
    assert statuses[36] == ImageStatus.lost_into(Side.LEFT)
    assert statuses[37] == ImageStatus.lost_into(Side.RIGHT)
    assert statuses[0] == ImageStatus.seen(Appearance.NO_OCCLUSION, Position.LEFT, Disparity.FAR)


def test_every_state_id_round_trips() -> None:
    for state_id in range(N_STATES):
        state = StereoState.from_id(state_id)
        assert state.id == state_id
        assert state.left.index * 38 + state.right.index == state_id


def test_goal_is_table_1() -> None:
    assert GOAL_STATE.left == ImageStatus.seen(
        Appearance.NO_OCCLUSION, Position.RIGHT, Disparity.NEAR
    )
    assert GOAL_STATE.right == ImageStatus.seen(
        Appearance.NO_OCCLUSION, Position.LEFT, Disparity.NEAR
    )
    assert GOAL_STATE.short == "(NO,R,N) (NO,L,N)"
    assert StereoState.from_id(GOAL_ID) == GOAL_STATE


def test_consistency_rules_remove_73_pairs() -> None:
    ids = consistent_state_ids()
    assert len(ids) == 1444 - 73 == 1371
    lost_l, lost_r = ImageStatus.lost_into(Side.LEFT), ImageStatus.lost_into(Side.RIGHT)
    seen = ImageStatus.seen(Appearance.NO_OCCLUSION, Position.CENTRE, Disparity.FAR)
    assert not is_consistent(StereoState(lost_l, seen))  # lost left in L, seen in R
    assert not is_consistent(StereoState(seen, lost_r))  # seen in L, lost right in R
    assert not is_consistent(StereoState(lost_l, lost_r))
    assert is_consistent(StereoState(lost_l, lost_l))
    assert is_consistent(StereoState(seen, lost_l))  # the right camera loses it first
    assert is_consistent(StereoState(lost_r, lost_l))  # behind the robot
    assert is_consistent(GOAL_STATE)


def test_image_status_rejects_mixed_forms() -> None:
    with pytest.raises(ValueError):
        ImageStatus(appearance=Appearance.NO_OCCLUSION)
    with pytest.raises(ValueError):
        ImageStatus(
            appearance=Appearance.NO_OCCLUSION,
            position=Position.LEFT,
            disparity=Disparity.FAR,
            lost=Side.LEFT,
        )
    with pytest.raises(ValueError):
        StereoState.from_id(N_STATES)
    with pytest.raises(ValueError):
        ImageStatus.from_index(-1)


def test_status_config_cut_points() -> None:
    cfg = StatusConfig()
    assert cfg.appearance(1.0, 0, 0) is Appearance.NO_OCCLUSION
    assert cfg.appearance(0.95, 3, 0) is Appearance.NO_OCCLUSION
    assert cfg.appearance(0.6, 10, 2) is Appearance.LEFT_OCCLUDED
    assert cfg.appearance(0.6, 2, 10) is Appearance.RIGHT_OCCLUDED
    assert cfg.appearance(0.6, 5, 5) is Appearance.LEFT_OCCLUDED  # a tie counts as left
    assert cfg.appearance(0.05, 5, 9) is Appearance.COMPLETELY_OCCLUDED
    assert cfg.position(0.0, 256) is Position.LEFT
    assert cfg.position(102.0, 256) is Position.LEFT
    assert cfg.position(103.0, 256) is Position.CENTRE
    assert cfg.position(153.0, 256) is Position.CENTRE
    assert cfg.position(154.0, 256) is Position.RIGHT
    assert cfg.disparity(19.9) is Disparity.FAR
    assert cfg.disparity(20.0) is Disparity.MIDDLE
    assert cfg.disparity(59.9) is Disparity.MIDDLE
    assert cfg.disparity(60.0) is Disparity.NEAR
    with pytest.raises(ValueError):
        StatusConfig(far_max_px=50.0, near_min_px=40.0)
    with pytest.raises(ValueError):
        StatusConfig(complete_max_visible=0.9, no_occlusion_min_visible=0.5)


def test_python_statuses_are_the_native_encoding_for_every_state() -> None:
    """One definition: each Python status names the native table's row at its index."""
    table = _native.status_table()
    assert len(table) == N_IMAGE_STATUSES == 38
    for index, (appearance, position, disparity, lost) in enumerate(table):
        status = ImageStatus.from_index(index)
        assert status.index == index
        if lost is None:
            assert (status.appearance, status.position, status.disparity) == (
                appearance,
                position,
                disparity,
            )
            assert status.lost is None
        else:
            assert status.lost == lost and status.appearance is None
    for state_id in range(N_STATES):
        left, right = _native.pair_statuses(state_id)
        state = StereoState.from_id(state_id)
        assert (state.left.index, state.right.index) == (left, right)
        assert _native.pair_state_id(left, right) == state_id == state.id
