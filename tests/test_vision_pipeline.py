"""The native VisualPipeline from Python: statuses on rendered scenes like the paper's Fig. 5,
the env's vision mode, bad input to the binding, and the visualisation outputs."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from PIL import Image

from stereo_sketch import StereoConfig, VisionError, VisualPipeline
from stereo_sketch.sim.env import StereoSketchEnv
from stereo_sketch.sim.layout import Layout, Pose, box, regular_prism
from stereo_sketch.sim.scenarios import load_heldout
from stereo_sketch.states import GOAL_ID, Appearance, StereoState
from stereo_sketch.vision import make_pipeline
from stereo_sketch.viz import RerunLogger, overlay_image, save_overlay_png

STOP = 4  # both wheels stop


def fig5_layout(offset: float, width: float = 0.4, height: float = 0.8) -> Layout:
    """A 0.6 m target 2.2 m ahead and an obstacle halfway, ``offset`` m to the robot's left."""
    target = regular_prism((3.2, 2.0), 0.3, 8, 1.4, 1)
    return Layout(
        Pose(1.0, 2.0, 0.0), target, (box((2.0, 2.0 + offset), (0.2, width), 0.0, height, 7),)
    )


def watch(layout: Layout, frames: int = 4) -> list[tuple[StereoState, StereoState]]:
    """(oracle, vision) states over a few frames of a standing robot."""
    env = StereoSketchEnv(obs_mode="vision")
    _, info = env.reset(seed=0, options={"layout": layout})
    seen = [(info["state"], info["vision_state"])]
    for _ in range(frames - 1):
        _, _, _, _, info = env.step(STOP)
        seen.append((info["state"], info["vision_state"]))
    return seen


@pytest.mark.parametrize(
    ("offset", "appearance"),
    [
        (0.22, Appearance.LEFT_OCCLUDED),
        (-0.22, Appearance.RIGHT_OCCLUDED),
        (1.2, Appearance.NO_OCCLUSION),
    ],
)
def test_occlusion_side_agrees_with_the_oracle(offset: float, appearance: Appearance) -> None:
    states = watch(fig5_layout(offset))
    # From the second frame on the motion matcher also counts (paper §3.2.2).
    for truth, seen in states[1:]:
        assert truth.left.appearance == truth.right.appearance == appearance
        for t, v in ((truth.left, seen.left), (truth.right, seen.right)):
            assert (v.appearance, v.disparity) == (t.appearance, t.disparity), (
                truth.short,
                seen.short,
            )
        if appearance is Appearance.NO_OCCLUSION:
            assert seen == truth, (truth.short, seen.short)
        else:
            # The vision places a half-hidden target by its visible columns, the oracle by its
            # whole projection: this 0.6 m target's centre is then ~15 px off, across the
            # centre band's edge in one image (a known bias; docs/matching.md).
            assert (
                sum(
                    v.position != t.position
                    for t, v in ((truth.left, seen.left), (truth.right, seen.right))
                )
                <= 1
            )


@pytest.mark.parametrize(
    ("target_y", "shift", "appearance"),
    [
        (2.5, 0.15, Appearance.LEFT_OCCLUDED),
        (2.5, -0.35, Appearance.RIGHT_OCCLUDED),
        (1.5, 0.35, Appearance.LEFT_OCCLUDED),
        (1.5, -0.15, Appearance.RIGHT_OCCLUDED),
    ],
)
def test_a_low_obstacle_hiding_the_bottom_names_the_side_it_extends_to(
    target_y: float, shift: float, appearance: Appearance
) -> None:
    # A pole left (right) of the image centre behind a 1 m wide, 0.45 m high box that hides
    # only its bottom, across the pole's whole width, the box shifted to the pole's left (+y)
    # or right: the side is the way the box reaches farther in the image (parallax moves the
    # nearer box outwards, hence the larger shift towards the image centre), wherever the pole
    # stands (by the hidden pixels' halves, the pole's lean towards the centre would decide).
    target = regular_prism((3.2, target_y), 0.2, 8, 1.4, 1)
    blocker = box((2.4, target_y + shift), (0.2, 1.0), 0.0, 0.45, 7)
    layout = Layout(Pose(1.0, 2.0, 0.0), target, (blocker,))
    for truth, seen in watch(layout):
        assert truth.left.appearance == truth.right.appearance == appearance
        assert seen == truth, (truth.short, seen.short)


def test_a_hidden_target_comes_nearer_as_the_robot_drives_on() -> None:
    # A wall hides the target 2.4 m ahead from the start; the robot drives straight at it. The
    # env passes the odometry, so the carried disparity grows with the oracle's and the
    # class turns from far to middle on the same frame.
    target = regular_prism((3.6, 2.0), 0.2, 8, 1.4, 1)
    layout = Layout(Pose(1.0, 2.0, 0.0), target, (box((2.8, 2.0), (0.2, 1.2), 0.0, 1.1, 7),))
    env = StereoSketchEnv(obs_mode="vision", images=True)
    _, info = env.reset(seed=0, options={"layout": layout})
    first = info["vision"].left.disparity_px
    classes = []
    for _ in range(13):
        _, _, terminated, truncated, info = env.step(0)  # both wheels forward
        assert not (terminated or truncated)
        assert info["vision"].left.track_state == "occluded"
        classes.append((info["state"].short, info["vision_state"].short))
    assert all(truth == seen for truth, seen in classes), classes
    assert classes[0][0] == "(CO,C,F) (CO,C,F)" and classes[-1][0] == "(CO,C,M) (CO,C,M)"
    truth = info["left"].measure.disparity_px
    assert info["vision"].left.disparity_px == pytest.approx(truth, rel=0.02)
    assert info["vision"].left.disparity_px > first * 1.15


def test_a_wide_tall_obstacle_hides_the_target_completely() -> None:
    for truth, seen in watch(fig5_layout(0.0, width=0.9, height=1.3)):
        assert truth.left.appearance == Appearance.COMPLETELY_OCCLUDED
        assert seen == truth, (truth.short, seen.short)


def test_vision_mode_env_passes_check_env_and_reports_both_states() -> None:
    check_env(StereoSketchEnv(obs_mode="vision"), skip_render_check=True)
    env = StereoSketchEnv(obs_mode="vision", images=True)
    obs, info = env.reset(seed=3, options={"layout": fig5_layout(1.2)})
    assert obs == info["vision_state"].id
    assert info["vision"].frame == 1
    _, _, _, _, info = env.step(STOP)
    assert info["vision"].frame == 2
    assert info["vision"].left.motion is not None
    assert set(info["vision"].times_ms) == {"stereo", "motion", "tracking", "total"}
    assert "oracle_goal" in info


def good_pair() -> tuple[np.ndarray, np.ndarray]:
    env = StereoSketchEnv(images=True)
    _, info = env.reset(seed=0, options={"layout": fig5_layout(0.22)})
    return info["frame"].left.image, info["frame"].right.image


def test_binding_rejects_bad_input_and_stays_usable() -> None:
    left, right = good_pair()
    p = make_pipeline()
    with pytest.raises(VisionError, match="reset"):
        p.step(left, right)
    with pytest.raises(VisionError, match="left = "):
        p.reset((10.0, 10.0, 5.0, 20.0))
    with pytest.raises(VisionError, match="without a left box"):
        p.reset(None, None, left_disparity_px=20.0)
    p.reset((100.0, 0.0, 170.0, 150.0), None, left_disparity_px=21.0)
    with pytest.raises(VisionError, match="dtype"):
        p.step(left.astype(np.float32), right)
    with pytest.raises(VisionError, match="shape mismatch"):
        p.step(left, right[:200])
    with pytest.raises(VisionError, match="contiguous"):
        p.step(left[:, ::2], right[:, ::2])
    with pytest.raises(VisionError, match="ego_shift_px"):
        p.step(left, right, ego_shift_px=float("nan"))
    with pytest.raises(VisionError, match="ego_step_m"):
        p.step(left, right, ego_step_m=(0.0, float("inf")))
    with pytest.raises(VisionError, match=r"ego_step_m = 0\.3"):
        p.step(left, right, ego_step_m=0.3)  # type: ignore[arg-type]
    assert p.frame == 0
    out = p.step(left, right, ego_shift_px=0.0)
    assert out.frame == 1 and out.state_id is not None
    with pytest.raises(VisionError, match=r"left is 256x200 .* is 256x240"):
        p.step(left[:200].copy(), right[:200].copy())
    assert p.step(left, right).frame == 2
    with pytest.raises(VisionError, match="left_max"):
        VisualPipeline(left_max=0.9)
    with pytest.raises(VisionError, match="max_occluded_frames"):
        VisualPipeline(max_occluded_frames=-1)
    with pytest.raises(VisionError, match="rig focal_px"):
        VisualPipeline(rig=(0.0, 0.17, 0.6, 10.0, 128.0, 120.0))
    with pytest.raises(VisionError, match="rig tilt"):
        VisualPipeline(rig=(221.7, 0.17, 0.6, 95.0, 128.0, 120.0))
    with pytest.raises(ValueError, match="rig"):
        VisualPipeline(rig=(1.0, 2.0))  # type: ignore[arg-type]


def test_overlay_png_and_rerun_recording(tmp_path: Path) -> None:
    left, right = good_pair()
    p = make_pipeline()
    p.reset()
    out = p.step(left, right)
    image = overlay_image(left, right, out, "caption")
    assert image.size == (2 * 2 * 256, 2 * 240 + 40)
    path = save_overlay_png(tmp_path / "frame.png", left, right, out, "caption")
    with Image.open(path) as saved:
        assert saved.size == image.size
    # The target box is drawn in green on the left panel.
    pixels = np.asarray(image)
    assert ((pixels[..., 1] == 220) & (pixels[..., 0] == 0)).any()
    recording = tmp_path / "run.rrd"
    logger = RerunLogger(recording)
    logger.log(0, left, right, out, action="F F")
    logger.log(1, left, right, p.step(left, right), action="S S")
    logger.close()
    assert recording.stat().st_size > 10_000


def test_the_goal_is_seen_0_4_m_from_the_target() -> None:
    """At the goal, 0.4 m ahead, the target's disparity (~110 px) is past the paper's coarse
    search (96 px): the pipeline's default searches wider, so the target's cells match and the
    vision sees the goal. With the paper's range no target cell matches; only the pixel
    evidence of the occlusion judgment (which looks at the images at the tracked disparity)
    still sees the pole there."""
    lay = dataclasses.replace(load_heldout("open")[0], obstacles=())
    tx, ty = lay.target.centre
    # The cameras sit 0.2 m ahead of the axle; put them 0.4 m from the target's centre.
    lay = dataclasses.replace(lay, robot=Pose(tx - 0.6, ty, 0.0))
    seen = {}
    matched = {}
    for name, stereo in (("default", None), ("paper", StereoConfig())):
        env = StereoSketchEnv(obs_mode="vision")
        env._pipeline = make_pipeline(env.config.status, stereo=stereo)  # the one difference
        env.reset(seed=0, options={"layout": lay})
        for _ in range(2):
            _, _, _, _, info = env.step(STOP)
        assert info["state"].id == GOAL_ID
        seen[name] = info["vision_state"]
        out = env.last_vision
        assert out is not None
        matched[name] = [
            int((getattr(out, side).judgement == 1).sum()) for side in ("left", "right")
        ]
    assert seen["default"] is not None and seen["default"].id == GOAL_ID
    assert min(matched["default"]) > 0, matched
    assert matched["paper"] == [0, 0], matched


def test_the_pipeline_default_is_one_named_stereo_config() -> None:
    """``VisualPipeline(stereo=None)`` is ``VisualPipeline(StereoConfig.pipeline_default())``,
    frame for frame; ``StereoConfig()`` is the paper's matcher, which differs in the coarse
    search (the goal test above shows what that costs at the goal) and in the matching rules
    (the pipeline keeps plain SAD and the earlier ones; docs/matching.md, "On real images")."""
    named = StereoConfig.pipeline_default()
    paper = StereoConfig()
    assert named.coarse_search_w == 96 and paper.coarse_search_w == 64
    assert named == StereoConfig(
        coarse_search_w=96,
        prefilter="none",
        uniqueness_span="dxdy",
        lr_rule="centre",
        reject_cut_edge=False,
        low_texture_uniqueness=0.0,
        max_dy_from_median=0.0,
        rematch=False,
    )
    left, right = good_pair()
    outs = []
    for p in (VisualPipeline(None), VisualPipeline(named)):
        p.reset()  # the nearest target in each image
        p.step(left, right)
        outs.append(p.step(left, right))
    for side in ("left", "right"):
        a, b = (getattr(o, side) for o in outs)
        np.testing.assert_array_equal(a.disparity, b.disparity)
        np.testing.assert_array_equal(a.judgement, b.judgement)
    assert outs[0].state_id == outs[1].state_id
