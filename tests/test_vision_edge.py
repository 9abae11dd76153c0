"""A carried target at the image's edge, on rendered scenes (issue 14): the vision says it is in
view while the projection of its point on the floor reaches into the image, as the oracle calls
a target lost only when no pixel of its projection is in the image."""

from __future__ import annotations

import pytest

from stereo_sketch.experiments.evaluation import heldout_layouts
from stereo_sketch.sim.env import EnvConfig, StereoSketchEnv
from stereo_sketch.states import Appearance, StereoState


def vision_env(layout_index: int) -> StereoSketchEnv:
    """A vision-mode env reset on the held-out paper layout ``layout_index`` as the benches
    reset it (its index as the seed)."""
    cfg = EnvConfig()
    layout = heldout_layouts("paper", layout_index + 1, cfg)[layout_index]
    env = StereoSketchEnv(obs_mode="vision", config=cfg)
    env.reset(seed=layout_index, options={"layout": layout})
    return env


def statuses(layout_index: int, actions: list[int]) -> list[tuple[StereoState, StereoState]]:
    """(oracle, vision) statuses after every primitive on the held-out paper layout
    ``layout_index`` (reset by ``vision_env``)."""
    env = vision_env(layout_index)
    frames = []
    for a in actions:
        _, _, terminated, truncated, info = env.step(a)
        assert not (terminated or truncated), info["hit"]
        frames.append((info["state"], info["vision_state"]))
    return frames


# A spin to the left until the target has left both images on the right, back to the right
# until it has left them on the left, and to the left again: it crosses each image's edge four
# times, hidden behind the box in front of it (the oracle: completely or partly occluded).
SPINS = [6] * 5 + [2] * 11 + [6] * 6


@pytest.mark.parametrize("layout_index", [0, 3, 6, 12, 17, 18])
def test_a_carried_target_is_in_view_while_its_projection_reaches_into_the_image(
    layout_index: int,
) -> None:
    # On e0773f3 these layouts had 1-5 frames each where the true projection reached into the
    # image and the vision said lost, or the reverse (paper-00 after 12 primitives: the right
    # image's target over columns -61..10, the carried box -55..1): the carried box was the
    # centre row's columns (the tilted cameras lean the outline: at the image's side its top
    # and bottom corners lie 5-7 px outside them) and counted in view only with a quarter of
    # its width inside. Paper-03 needs the floor point made from the judgment's measured
    # columns and the target's own width (the cell box there was 45 px of its 57, 5 px off):
    # with the box alone the left image said in view for a projection starting 1 px past the
    # image's edge.
    wrong = [
        (k, side, getattr(truth, side).short, getattr(seen, side).short)
        for k, (truth, seen) in enumerate(statuses(layout_index, SPINS))
        for side in ("left", "right")
        if (getattr(truth, side).lost is None) != (getattr(seen, side).lost is None)
    ]
    assert wrong == []


def test_a_target_carried_hidden_into_the_band_without_stereo_partners_stays_hidden() -> None:
    # paper-14 turning left while backing up, then right, then left again: after 29 primitives
    # the left image's target is behind the box in front of it (the oracle: completely
    # occluded) and its in-image part lies in the left image's first columns, which have no
    # partner in the right image. No cell and no pixel there can say anything, and the band's
    # rule (no evidence is no occlusion, for a target coming back into view there) called it
    # not occluded; carried hidden into the band, it stays hidden. The same read, at the right
    # image's edge, held paper-09 in a four-primitive limit cycle driven by the vision (on
    # 6a1e6c2, with seed 0's `--alpha-by-visits --warm-visits 1` policy).
    slow = [7] * 12 + [5] * 24 + [7] * 12
    truth, seen = statuses(14, slow)[28]
    assert truth.left.appearance == Appearance.COMPLETELY_OCCLUDED
    assert seen.left.appearance == Appearance.COMPLETELY_OCCLUDED


def test_a_visible_target_coming_into_view_at_the_edge_gets_its_own_width() -> None:
    # paper-10 spun as above: the target leaves the left image on the right, and when it comes
    # back it is taken back from the one cell it shows at the edge (16 px). On 07a114e the box
    # kept that width as the remembered one on every side it touched hidden cells, for every
    # frame after, while the target came into full view (16 px of a 49 px span, paper-10 after
    # 9 primitives). Now a hidden side takes the target's own width at its depth and bearing.
    env = vision_env(10)
    width = env.config.camera.width
    assert env._renderer is not None and env._world is not None
    narrow = []
    for k, a in enumerate(SPINS):
        env.step(a)
        out = env.last_vision
        assert out is not None
        for camera, side in enumerate(("left", "right")):
            seen = getattr(out, side)
            true = env._renderer.target_columns(env._world.pose, camera)
            box = seen.target_box
            if seen.track_state != "visible" or true is None or box is None:
                continue
            if true[0] <= 0.5 or true[1] >= width - 0.5:
                continue  # cut by the image's edge: its true width is not the span's
            if box[2] - box[0] < 0.75 * (true[1] - true[0]):
                narrow.append(
                    (k, side, round(box[0]), round(box[2]), round(true[0]), round(true[1]))
                )
    assert narrow == []
