"""A target seen only in part over an occluder, on rendered scenes: its top above a box, the
cells there all fail at the box's edge (two depths in one cell), so no target cell is found;
the judgment's pixels still see it, and the tracker keeps it (not lost after
``max_occluded_frames`` hidden frames)."""

from __future__ import annotations

from stereo_sketch.sim.env import StereoSketchEnv
from stereo_sketch.sim.layout import Layout, Pose, box, regular_prism

STOP = 4
MAX_OCCLUDED_FRAMES = 15
"""The tracker's default (``TrackerConfig::max_occluded_frames``)."""


def test_a_pole_over_a_box_stays_in_view_while_the_robot_stands() -> None:
    # The robot faces +x; a 0.78 m box 1.65 m ahead hides all but the top of a 1.2 m pole
    # 2.6 m ahead (the cameras at 0.6 m see its top over the box), as on held-out paper-13.
    layout = Layout(
        Pose(2.0, 4.0, 0.0),
        regular_prism((4.6, 4.06), 0.12, 8, 1.2, 1),
        (box((3.65, 4.0), (0.32, 0.43), 0.0, 0.78, 2),),
    )
    env = StereoSketchEnv(obs_mode="vision")
    _, info = env.reset(seed=0, options={"layout": layout})
    frames = [(info, env.last_vision)]
    for _ in range(2 * MAX_OCCLUDED_FRAMES + 10):
        _, _, terminated, truncated, info = env.step(STOP)
        assert not (terminated or truncated)
        frames.append((info, env.last_vision))
    for camera in ("left", "right"):
        truth = [getattr(f["state"], camera) for f, _ in frames]
        seen = [getattr(f["vision_state"], camera) for f, _ in frames]
        tracks = [getattr(v, camera).track_state for _, v in frames]
        # The case: in view and partly hidden, with no target cell found (carried) throughout.
        assert all(t.lost is None and t.appearance not in (None, 0, 3) for t in truth), truth
        # (A run longer than the old limit, which lost the target after it.)
        assert "occluded," * (MAX_OCCLUDED_FRAMES + 1) in ",".join(tracks) + ",", tracks
        # Kept in view, seen in part.
        assert all(s.lost is None for s in seen), [s.short for s in seen]
        agree = sum(s.appearance == t.appearance for s, t in zip(seen, truth, strict=True))
        assert agree > len(truth) // 2, [s.short for s in seen]
