"""The native ray caster gives the numpy renderer's bytes: images, ids and depths, full and sparse.

The numpy path (``SceneRenderer(native=False)``) is the reference; every layout and pose here
must give byte-equal buffers from both.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from stereo_sketch._native import RayCaster, VisionError
from stereo_sketch.experiments.evaluation import easy_starts
from stereo_sketch.rig import CameraConfig
from stereo_sketch.sim.camera import CameraImage, Geometry, RenderConfig, SceneRenderer
from stereo_sketch.sim.layout import Layout, Pose
from stereo_sketch.sim.scenarios import generate, load_heldout


def _same_geometry(a: Geometry, b: Geometry) -> None:
    assert np.array_equal(a.ids, b.ids)
    assert np.array_equal(a.depth, b.depth)  # inf == inf counts as equal
    assert np.array_equal(a.target_depth, b.target_depth)
    assert a.target_x == b.target_x


def _same_image(a: CameraImage, b: CameraImage) -> None:
    assert a.image.dtype == b.image.dtype == np.uint8
    assert np.array_equal(a.image, b.image)
    _same_geometry(a.geometry, b.geometry)


def _poses(layout: Layout, rng: np.random.Generator, n: int) -> list[Pose]:
    """Poses near the start, some turned well away (the target at the edge or behind)."""
    s = layout.robot
    out = [s]
    for i in range(n - 1):
        spin = 0.3 if i % 2 else 1.5
        out.append(
            Pose(
                s.x + float(rng.normal(0.0, 0.3)),
                s.y + float(rng.normal(0.0, 0.3)),
                s.theta + float(rng.normal(0.0, spin)),
            )
        )
    return out


LAYOUTS = [
    *load_heldout("paper")[:2],
    *easy_starts(load_heldout("paper")[2:4]),
    load_heldout("open")[0],
    *load_heldout("cluttered")[:2],
]


@pytest.mark.parametrize("layout", LAYOUTS, ids=[lay.name for lay in LAYOUTS])
def test_native_render_and_geometry_are_byte_equal_to_numpy(layout: Layout) -> None:
    ref = SceneRenderer(layout, native=False)
    fast = SceneRenderer(layout)
    rng = np.random.default_rng(7)
    for i, pose in enumerate(_poses(layout, rng, 6)):
        a = ref.render(pose, np.random.default_rng(i))
        b = fast.render(pose, np.random.default_rng(i))
        _same_image(a.left, b.left)
        _same_image(a.right, b.right)
        for ga, gb in zip(ref.geometry(pose), fast.geometry(pose), strict=True):
            _same_geometry(ga, gb)


def test_byte_equal_with_light_patches_no_noise_and_another_rig() -> None:
    render = RenderConfig(light_patches=4, noise_sigma=0.0, gain=(1.1, 0.9), offset=(-3.0, 6.0))
    camera = CameraConfig(right_vertical_offset_px=1.5, tilt_deg=14.0)
    rng = np.random.default_rng(3)
    for _ in range(3):
        layout = generate("paper", rng)
        ref = SceneRenderer(layout, camera, render, oracle_stride=3, native=False)
        fast = SceneRenderer(layout, camera, render, oracle_stride=3)
        for pose in _poses(layout, rng, 4):
            a, b = ref.render(pose, rng), fast.render(pose, rng)
            _same_image(a.left, b.left)
            _same_image(a.right, b.right)
            for ga, gb in zip(ref.geometry(pose), fast.geometry(pose), strict=True):
                _same_geometry(ga, gb)


def test_the_native_images_show_the_target() -> None:
    # Not only equal: a pose facing the target sees it in both images (ids and texture).
    layout = easy_starts(load_heldout("paper")[:1])[0]
    tx, ty = layout.target.centre
    s = layout.robot
    pose = Pose(s.x, s.y, math.atan2(ty - s.y, tx - s.x))
    frame = SceneRenderer(layout).render(pose, np.random.default_rng(0))
    for cam in (frame.left, frame.right):
        target = cam.geometry.ids == 2
        assert target.sum() > 500
        assert cam.image[target].std() > 3.0  # textured, not flat


def _caster_args() -> dict[str, object]:
    f32 = np.float32
    return {
        "normals": np.zeros((1, 4, 2), f32),
        "starts": np.zeros((1, 4, 2), f32),
        "tangents": np.zeros((1, 4, 2), f32),
        "perim0": np.zeros((1, 4), f32),
        "heights": np.ones(1, f32),
        "inv_texel_h": np.ones(1, f32),
        "ncols": np.full(1, 8, np.int64),
        "level_dist": np.ones(2),
        "obj_stride": 10,
        "level_stride": 5,
        "mount_height": 0.6,
    }


def test_bad_input_to_the_caster_names_the_argument() -> None:
    RayCaster(**_caster_args())  # type: ignore[arg-type]
    for name, bad, message in (
        ("normals", np.zeros((1, 4, 2)), "normals: expected dtype float32"),
        ("normals", np.zeros((1, 4, 3), np.float32), "normals: expected shape"),
        ("perim0", np.zeros((1, 3), np.float32), "perim0: expected 4 values"),
        ("heights", np.ones(2, np.float32), "heights: expected 1 values"),
        ("ncols", np.ones(1, np.int32), "ncols: expected dtype int64"),
        ("starts", np.zeros((1, 4, 4), np.float32)[:, :, ::2], "starts: array is not C-contiguous"),
        ("mount_height", -1.0, "mount_height"),
        ("tangents", [0.0] * 8, "tangents: expected a numpy.ndarray"),
    ):
        args = {**_caster_args(), name: bad}
        with pytest.raises(VisionError, match=message):
            RayCaster(**args)  # type: ignore[arg-type]


def test_bad_per_pose_input_is_an_error_not_a_crash() -> None:
    layout = load_heldout("paper")[0]
    fast = SceneRenderer(layout)
    assert fast._caster is not None
    rays = fast.sparse
    cams, dx, dy, num = fast._pose_arrays(rays, layout.robot, 0, rays.n_az)
    base = (num, cams, dx, dy, 0, rays.n_az, rays.az, rays.k, rays.s_floor, rays.base_ids)
    rows = (rays.row_k_min, rays.row_k_max)
    good = fast._caster.cast(*base, rays.col_lo, rays.col_hi, *rows)
    assert good[0].size == rays.k.size
    with pytest.raises(VisionError, match="num: expected"):
        fast._caster.cast(num[:1], *base[1:], rays.col_lo, rays.col_hi, *rows)
    with pytest.raises(VisionError, match="fit in n_az"):
        fast._caster.cast(*base[:5], 10, *base[6:], rays.col_lo, rays.col_hi, *rows)
    bad_az = rays.az + rays.n_az * 2
    with pytest.raises(VisionError, match="az: index"):
        fast._caster.cast(*base[:6], bad_az, *base[7:], rays.col_lo, rays.col_hi, *rows)
    with pytest.raises(VisionError, match="col_lo: expected"):
        fast._caster.cast(*base, rays.col_lo[:1], rays.col_hi, *rows)
    with pytest.raises(VisionError, match="row_k_min: expected"):
        fast._caster.cast(*base, rays.col_lo, rays.col_hi, rays.row_k_min[:-1], rays.row_k_max)
    with pytest.raises(VisionError, match="row_k_max: expected dtype float32"):
        fast._caster.cast(
            *base, rays.col_lo, rays.col_hi, rays.row_k_min, rays.row_k_max.astype(np.float64)
        )
    # Row bounds that hold, however loose, give the same cast: they only skip work.
    loose = (np.full_like(rays.row_k_min, -np.inf), np.full_like(rays.row_k_max, np.inf))
    same = fast._caster.cast(*base, rays.col_lo, rays.col_hi, *loose)
    for a, b in zip(good, same, strict=True):
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes()


def test_a_render_with_the_wrong_depth_scale_is_an_error() -> None:
    layout = load_heldout("paper")[0]
    fast = SceneRenderer(layout)
    assert fast._caster is not None
    rays = fast.full
    cams, dx, dy, num = fast._pose_arrays(rays, layout.robot, 0, rays.n_az)
    caster = fast._caster

    def render(inv_h: Any) -> Any:
        return caster.render(
            num,
            cams,
            dx,
            dy,
            rays.az,
            rays.k,
            rays.s_floor,
            rays.base_ids,
            rays.col_lo,
            rays.col_hi,
            rays.row_k_min,
            rays.row_k_max,
            fast._base_grey,
            fast._tex,
            fast._tex_h,
            fast._tex_w,
            10.0,
            (1.0, 1.0),
            (0.5, 0.5),
            0.0,
            np.empty(0, np.float32),
            inv_h,
        )

    assert render(rays.inv_h)[0].size == rays.k.size
    with pytest.raises(VisionError, match="inv_h: expected"):
        render(rays.inv_h.reshape(-1)[:-1])
    with pytest.raises(VisionError, match="inv_h: expected dtype float32"):
        render(rays.inv_h.astype(np.float64))
