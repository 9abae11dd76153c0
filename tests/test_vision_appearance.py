"""The vision's appearance near obstacles on rendered scenes (issue 14 item 4): each case is a
place where the vision's appearance disagreed with the oracle's on the closed-loop bench
(`experiments/closed_loop_accuracy.py`), replayed in the env's vision mode."""

from __future__ import annotations

from stereo_sketch.experiments.evaluation import heldout_layouts
from stereo_sketch.sim.env import EnvConfig, StereoSketchEnv
from stereo_sketch.states import Appearance, Side, StereoState


def statuses(layout_index: int, actions: list[int]) -> list[tuple[StereoState, StereoState]]:
    """(oracle, vision) statuses of every frame on the held-out paper layout ``layout_index``
    reset as the bench resets it (its index as the seed), driven by ``actions``."""
    cfg = EnvConfig()
    layout = heldout_layouts("paper", layout_index + 1, cfg)[layout_index]
    env = StereoSketchEnv(obs_mode="vision", config=cfg)
    _, info = env.reset(seed=layout_index, options={"layout": layout})
    frames = [(info["state"], info["vision_state"])]
    for a in actions:
        _, _, terminated, truncated, info = env.step(a)
        assert not (terminated or truncated), info["hit"]
        frames.append((info["state"], info["vision_state"]))
    return frames


def appearances(layout_index: int, actions: list[int]) -> list[tuple[str, Appearance, Appearance]]:
    """(image, oracle, vision) appearance of every frame where both see the target (see
    :func:`statuses`)."""
    out = []
    for truth_pair, seen_pair in statuses(layout_index, actions):
        for side in ("left", "right"):
            truth, seen = getattr(truth_pair, side), getattr(seen_pair, side)
            if truth.appearance is not None and seen.appearance is not None:
                out.append((side, truth.appearance, seen.appearance))
    return out


def test_a_low_box_in_front_of_a_far_thin_target_is_a_partial_occlusion() -> None:
    # paper-08 from its own start: a 0.4 m box 1.1 m ahead hides the lower fifth to third of the
    # target 2.3 m away and reaches 50 px past its left edge (the oracle: left-occluded). The
    # target is two cells wide, so every cell mixes it with the box and none matches; the
    # pixels see its upper part. The vision said "not occluded" after each even primitive
    # (a one-primitive limit cycle: the policy's two actions 7 and 1 for 500 primitives).
    frames = appearances(8, [6, 7, 1, 7, 1])
    assert len(frames) == 12
    assert {t for _, t, _ in frames[2:]} == {Appearance.LEFT_OCCLUDED}
    assert [(side, seen) for side, _, seen in frames] == [(side, t) for side, t, _ in frames]


def test_an_occluder_at_the_left_images_edge_takes_its_side_from_the_right_image() -> None:
    # paper-18 from its own start: after a turn the obstacle lies in the left image's first
    # columns, which have no partner in the right image, and hides all but the top tenth of the
    # target (the oracle: right-occluded, the obstacle reaching 68 px past its right edge). The
    # left image's cells all fail with no nearer cell seen, so only the pixels' means gave a
    # side (left); the right image measures the same obstacle reaching right. The vision said
    # left-occluded there (245 frames of a limit cycle between this and the frame before).
    frames = appearances(18, [0] * 7 + [5, 1, 2, 3])
    left = [(t, s) for side, t, s in frames if side == "left"]
    assert left[-3:] == [(Appearance.RIGHT_OCCLUDED, Appearance.RIGHT_OCCLUDED)] * 3


def test_a_target_back_in_the_band_without_stereo_partners_is_not_occluded() -> None:
    # paper-08 on the policy's own vision-driven trajectory: after a turn the target comes back
    # into the left image's first 25-50 columns at 23-49 px of disparity, which have no partner
    # in the right image (it does not see the target yet). No cell of it matches and no pixel
    # can be compared, so the cells said completely occluded for all ten frames, with nothing
    # in view that could hide it.
    actions = [6] + [7] * 31 + [3] * 27 + [1, 6, 0, 0, 0, 7] + [0] * 9 + [5] + [0] * 12
    frames = statuses(8, actions + [1, 1, 7] + [8] * 10)[-10:]
    for truth, seen in frames:
        assert (truth.left.appearance, truth.right.lost) == (Appearance.NO_OCCLUSION, Side.LEFT)
        assert seen.left.appearance == Appearance.NO_OCCLUSION


def test_a_target_partly_in_the_band_without_stereo_partners_is_not_occluded() -> None:
    # paper-02 on the policy's own vision-driven trajectory (truncated at 500 primitives on
    # 62f8678): the target stands at the left image's edge in plain view, over columns 0-57
    # at 44 px of disparity, so most of it lies in the band without stereo partners and the
    # rest is cut by that band's edge. The pixels of the band, compared only at the
    # disparities that still fit, failed and were counted hidden (left-occluded); without
    # them, the band's cut cells beyond its edge looked like an unresolved surface in front
    # (completely occluded). Their pixels match at the target's disparity: its own flank.
    # The state held the policy in a one-primitive limit cycle (lost / seen) for 380 frames.
    actions = [2] + [1] * 4 + [0] * 75 + [6] * 7 + [5, 0, 0, 0, 7, 5, 8, 7, 1] + [0] * 8
    actions += [7, 8, 8, 1, 6, 0, 2, 1, 7, 7] + [2, 6] * 5
    frames = statuses(2, actions)[114::2]
    assert len(frames) == 6
    for truth, seen in frames:
        assert truth.left.appearance == Appearance.NO_OCCLUSION
        assert seen.left.appearance == Appearance.NO_OCCLUSION


def test_a_near_occluder_in_the_band_without_stereo_partners_ends_where_its_texture_does() -> None:
    # First frames of held-out own starts: a box 0.4-0.6 m ahead (60-100 px) hides the target's
    # lower part and runs on into its no-partner band (a third of the image), ending there.
    # Taken to the image's edge it reached farther on the band's side than on the other, so
    # the side swapped (right images LO -> RO, left images RO -> LO: 17 of the 200 first
    # frames); its texture in the image itself ends where it does.
    cases = {6: "right", 10: "right", 43: "right", 53: "right", 52: "left", 64: "left"}
    for index, side in cases.items():
        truth, seen = statuses(index, [])[0]
        t, s = getattr(truth, side), getattr(seen, side)
        assert t.appearance in (Appearance.LEFT_OCCLUDED, Appearance.RIGHT_OCCLUDED), index
        assert s.appearance == t.appearance, (index, side, t.short, s.short)


def test_the_top_of_a_target_over_a_low_box_is_matched_at_its_own_disparity() -> None:
    # Own starts of held-out layouts, the first primitives of a policy's episodes (the
    # `--alpha-by-visits` table of seed 0): a box 0.7-1.1 m ahead hides all of the target but
    # its top, 8-22 % of it by the oracle (partly occluded; the side by the box's reach). With
    # the cameras tilted down an upright target's disparity grows towards its top (24.4 px at
    # its middle, 26 at its top here); compared at one disparity for every row, the top's
    # pixels failed, so the vision said completely occluded, and the policy turned away.
    cases = {85: [5, 5, 5], 51: [5, 5], 28: [1], 0: [1]}
    for index, actions in cases.items():
        truth, seen = statuses(index, actions)[-1]
        for side in ("left", "right"):
            t, s = getattr(truth, side), getattr(seen, side)
            assert t.appearance in (Appearance.LEFT_OCCLUDED, Appearance.RIGHT_OCCLUDED), index
            assert s.appearance == t.appearance, (index, side, t.short, s.short)


def test_a_partial_occlusion_the_pixels_find_takes_the_occluders_side() -> None:
    # paper-91 from its own start after two primitives of action 5: the cells see none of the
    # target in the right image (completely occluded) and the pixels see part of it; the box
    # in front reaches 0 px past its left edge and stops 28 px short of its right one (the
    # oracle: left-occluded). The side went to where the pixels that do not match lie (right),
    # because the two reaches summed below zero; the policy then drove into the target.
    truth, seen = statuses(91, [5, 5])[-1]
    assert truth.right.appearance == Appearance.LEFT_OCCLUDED
    assert seen.right.appearance == Appearance.LEFT_OCCLUDED
