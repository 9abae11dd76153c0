"""A target near the robot taken back where it shows, on rendered scenes (issue 14): the vision
episodes that ended touching the target had it in full view, 0.4-0.7 m ahead, while the vision
said lost or completely hidden, and the policy drove on. Each case replays the primitives of a
vision-driven episode of seed 1's final policy on 788da7a, or seed 2's on 1013f8e (`stereo-sketch
evaluate --policy P --obs-mode vision`, the layout's index as the reset seed), so it needs no
policy file."""

from __future__ import annotations

from stereo_sketch.experiments.evaluation import heldout_layouts
from stereo_sketch.sim.env import EnvConfig, StereoSketchEnv
from stereo_sketch.states import Appearance, StereoState


def replay(layout_index: int, runs: list[tuple[int, int]]) -> list[tuple[StereoState, StereoState]]:
    """(oracle, vision) states after every primitive of the run-length list ``runs`` (action,
    count) on the held-out paper layout ``layout_index``, reset as the benches reset it."""
    cfg = EnvConfig()
    layout = heldout_layouts("paper", layout_index + 1, cfg)[layout_index]
    env = StereoSketchEnv(obs_mode="vision", config=cfg)
    env.reset(seed=layout_index, options={"layout": layout})
    frames = []
    for action, count in runs:
        for _ in range(count):
            _, _, terminated, truncated, info = env.step(action)
            assert not (terminated or truncated), info["hit"]
            frames.append((info["state"], info["vision_state"]))
    return frames


def lost_in_view(
    frames: list[tuple[StereoState, StereoState]], side: str, first: int
) -> list[tuple[int, str, str]]:
    """Primitives (1-based) from ``first`` on where the oracle has the target in view in image
    ``side`` and the vision says lost."""
    return [
        (k, truth.short, seen.short)
        for k, (truth, seen) in enumerate(frames, start=1)
        if k >= first and getattr(truth, side).lost is None and getattr(seen, side).lost is not None
    ]


def test_a_target_seen_by_its_bottom_cells_at_the_edge_is_carried_at_its_own_height() -> None:
    # paper-48: after 126 primitives the left image showed only the target's bottom cell at
    # its right edge; the floor point made from that one-cell extent stood at the floor, so the
    # carried target projected below the image at its bottom's depth (46.7 px against 50.6 at
    # primitive 148), its cells failed the depth gate, and from primitive 152 the target, in
    # full view 0.6 m ahead, was lost in the left image until the robot touched it (on 788da7a:
    # 9 primitives carried hidden, then lost at 152-160). With the target's own top the point
    # stands where the target does and its cells are taken back.
    runs = [(0, 18), (3, 2), (8, 3), (3, 1), (8, 4), (3, 1), (6, 1), (0, 75), (2, 7), (5, 1)]
    runs += [(2, 1), (7, 1), (0, 12), (6, 1), (0, 11), (1, 1), (5, 1), (2, 2), (7, 2), (0, 7)]
    runs += [(1, 2), (0, 6)]
    frames = replay(48, runs)
    assert lost_in_view(frames, "left", 141) == []
    # Not carried hidden either: seen by its cells from primitive 145 on (NO, as the oracle).
    assert [seen.left.appearance for _, seen in frames[144:]] == [
        truth.left.appearance for truth, _ in frames[144:]
    ]


def test_a_target_chosen_behind_an_obstacle_is_taken_back_by_its_shape_and_depth() -> None:
    # paper-99: the target starts behind a box (36 % visible) and leaves both images in a spin
    # before it is ever seen in plain view; the grey learned from its first cells (48, the
    # box's texture along its edge) refused its take-back in the left image (74 there) for
    # every primitive from its re-entry at 93 to the touch at 129 (on 788da7a). A width and a
    # grey not learned in plain view do not count against a take-back.
    frames = replay(99, [(3, 1), (6, 1), (7, 3), (0, 79), (2, 10), (5, 2), (0, 4)])
    assert lost_in_view(frames, "left", 95) == []


def test_a_target_passed_and_turned_back_to_re_enters_where_its_axis_stands() -> None:
    # paper-72 (seed 2's policy, own start): the target left the right image at primitive 3,
    # 2.3 m away, and was carried on the floor while the robot drove 2.5 m on past it (its
    # bearing from -34 to -118 degrees) and turned back left. Carried rigidly, the point kept
    # the face and the silhouette's edges seen from the start: the edges came to lie nearly
    # along the ray (the projection 0.7 cells wide against the target's 2.9) and the old face,
    # 0.1 m off the axis, was its centre, so the projection lay left of the image while the
    # target stood in it (columns 5-47, 0.9 m ahead), and the target was refused from its
    # re-entry at primitive 95 on (on 1013f8e lost there for 45 primitives, then touched). It
    # is looked for where it shows from here, as a round target.
    frames = replay(72, [(5, 1), (1, 1), (2, 1), (0, 84), (6, 8), (0, 12)])
    assert frames[93][0].right.lost is not None  # primitive 94: out of the right image
    assert lost_in_view(frames, "right", 95) == []


def test_a_near_target_carried_at_the_edge_with_nothing_before_it_is_not_read_occluded() -> None:
    # paper-27 (R = -0.1's seed 0 policy, /work/runs10/cr01_one_s0, own start, on e591cc2): the
    # robot drove 24 primitives straight at the target, which came to stand 0.6 m ahead at the
    # left image's right edge, in plain view (the oracle's NO; the image's edge is no occluder).
    # There its stereo cells fail (not unique, left-right inconsistent: its disparity, 55-65 px,
    # is not one number across it) and from primitive 116 the target was carried without a cell;
    # the pixels, compared at the carried disparity, failed on part of it and named a side, with
    # no nearer cell in or next to its extent and no hidden cell: read LO, then, turning back and
    # forth between that and lost, for 380 primitives until the episode was cut. Carried from
    # plain view or from out of sight with nothing that could hide it, it is not occluded.
    runs = [(1, 1), (6, 1), (3, 3), (8, 2), (7, 1), (0, 75), (2, 6), (1, 2), (7, 1), (0, 24)]
    runs += [(7, 1), (0, 1)] + [(1, 1), (7, 1)] * 3
    frames = replay(27, runs)
    read = [
        (k, truth.left.appearance, seen.left.appearance)
        for k, (truth, seen) in enumerate(frames, start=1)
        if k >= 116 and truth.left.lost is None and seen.left.lost is None
    ]
    assert len(read) >= 5
    assert [(k, seen) for k, truth, seen in read if seen != truth] == []


def test_a_far_target_carried_back_into_view_behind_an_occluder_stays_occluded() -> None:
    # paper-64 (the default learner's seed 0 policy, /work/runs8/one_s0, own start): at primitive
    # 17 the target comes back into the right image at its right edge, 2.1 m away (18 px), its
    # left 16 % hidden by a box whose cells, in the band without stereo partners, fail as the
    # target's do: no nearer cell, no hidden cell, and the pixels name the side (LO, as the
    # oracle). The rule that reads a near target carried with nothing before it as not occluded
    # (above) holds only where the target's own disparities span more than the pixels' band,
    # nearer than about 1 m: without that bound this reads NO and the policy drives on into the
    # box (evaluate: a collision after 115 primitives; a goal on e591cc2).
    frames = replay(64, [(6, 1), (7, 4), (0, 11), (5, 1)])
    truth, seen = frames[16]
    assert truth.right.appearance == Appearance.LEFT_OCCLUDED
    assert seen.right.appearance == Appearance.LEFT_OCCLUDED


def test_a_target_taken_back_by_one_column_keeps_the_operators_width() -> None:
    # paper-13 (seed 1's policy, /work/runs8/one_s1, own start, on efa9382): the target starts
    # behind a box (24 % visible), so the operator's box (its whole unoccluded extent, 0.24 m
    # wide) matched no region and the target was carried hidden. At primitive 104 the right
    # image took it back by the one column of cells that matched at its left flank (the rest
    # not unique or left-right inconsistent across its faces), judged in plain view: that
    # one-cell box's width, 0.077 m, became the target's own. From then on the extent was
    # anchored to it, one cell wide, wherever the target's cells touched a hidden cell; driving
    # straight at the target (primitives 116-121) the gate dropped its front, the disparity
    # measured on its flank fell behind (43.4 against 49.3 px at 120), and carried with that
    # disparity the target's own front was read as its occluder (RO at 121, 44.3 against 51.3
    # px), and the episode ended touching the target. The operator's box's width and top stay
    # the target's own.
    runs = [(6, 1), (0, 12), (7, 3), (8, 2), (5, 1), (7, 1), (0, 77), (2, 7), (3, 1), (0, 1)]
    runs += [(1, 1), (7, 1), (0, 2), (8, 1), (2, 1), (1, 2), (7, 1), (0, 6)]
    frames = replay(13, runs)
    read = []
    for k in (119, 120, 121):
        truth, seen = frames[k - 1]
        assert truth.right.appearance == Appearance.NO_OCCLUSION
        read.append((k, seen.right.short))
    assert read == [(k, frames[k - 1][0].right.short) for k in (119, 120, 121)]
