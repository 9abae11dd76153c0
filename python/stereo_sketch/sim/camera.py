"""A ray-casting renderer of 8-bit grey images with ground truth, for the rig of
:mod:`stereo_sketch.rig` (its geometry, camera frame and pixel convention).

(Over 700 lines: one renderer, whose numpy path is kept beside the native ray caster's as the
reference the tests compare it with; the two share every table built here.)

The scene is the floor plane, vertical convex prisms (obstacles and the target) and a plain
background. Everything but the floor is a vertical prism, so where a ray meets a prism depends
on the ray's azimuth alone, and its height at that point on the ray's elevation. The renderer
uses that: per pose it intersects a fine table of azimuths (``oversample`` entries per pixel
width) with every prism in the top view, and per pixel it only looks up its azimuth's entry and
checks the height. Because of the tilt a pixel's azimuth depends on both u and v; the per-pixel
azimuth, elevation slope and depth factor are computed once per rig.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from stereo_sketch._native import PrismProjector, RayCaster
from stereo_sketch.config_types import check_types
from stereo_sketch.rig import LEFT as LEFT  # re-exported: the renderer's callers index with it
from stereo_sketch.rig import RIGHT as RIGHT
from stereo_sketch.rig import CameraConfig as CameraConfig
from stereo_sketch.sim.layout import Layout, Pose, Prism
from stereo_sketch.sim.texture import TextureConfig, surface_texture

ID_BACKGROUND = 0
"""Id-buffer value of the background (no hit)."""
ID_FLOOR = 1
"""Id-buffer value of the floor."""
ID_TARGET = 2
"""Id-buffer value of the target."""
ID_FIRST_OBSTACLE = 3
"""Id-buffer value of ``layout.obstacles[0]``; obstacle ``i`` is ``3 + i``."""

_NEAR_PLANE = 0.01
"""Camera depth (m) below which a point counts as behind the camera for projections."""

Array = NDArray[np.float32]


@dataclass(frozen=True, slots=True)
class RenderConfig:
    """How the images look (everything but geometry).

    Attributes:
        floor_grey, background_grey: the plain floor and background (paper: no floor texture).
        noise_sigma: standard deviation of the Gaussian sensor noise (grey levels).
        gain, offset: per camera (left, right) ``out = gain * in + offset``; a difference
            between the two is what SAD has to tolerate on a real rig.
        light_patches: how many bright patches to put on the floor (paper §6, the fluorescent
            lamp failure case); 0 keeps the floor plain.
        patch_grey: the patches' peak brightness above the floor.
        patch_radius: their radius (m).
        ambient: the share of light that does not depend on a face's orientation; the rest
            comes from ``light_azimuth_deg`` in the top view.
        oversample: azimuth table entries per pixel width; 4 keeps silhouettes within 1/8 px.
        texture: surface textures of the prisms.
    """

    floor_grey: float = 90.0
    background_grey: float = 165.0
    noise_sigma: float = 2.0
    gain: tuple[float, float] = (1.0, 0.96)
    offset: tuple[float, float] = (0.0, 4.0)
    light_patches: int = 0
    patch_grey: float = 70.0
    patch_radius: float = 0.25
    ambient: float = 0.6
    light_azimuth_deg: float = 35.0
    oversample: int = 4
    texture: TextureConfig = field(default_factory=TextureConfig)

    def __post_init__(self) -> None:
        check_types(self)
        if self.noise_sigma < 0.0:
            raise ValueError("noise_sigma must be >= 0")
        if self.oversample < 1:
            raise ValueError("oversample must be >= 1")
        if self.light_patches < 0:
            raise ValueError("light_patches must be >= 0")


def _no_obstacles(index: int) -> tuple[float, float] | None:
    """The obstacle columns of a geometry built without a scene: none."""
    return None


def _no_target() -> tuple[float, float] | None:
    """The target's exact columns of a geometry built without a scene: none given."""
    return None


@dataclass(frozen=True, slots=True)
class Geometry:
    """Ground-truth buffers of one camera at some pixel sampling.

    Attributes:
        ids: object id per sample (``ID_*``), uint8.
        depth: camera-frame depth Z (m) of the nearest surface, inf for the background.
        target_depth: depth of the target's own surface ignoring everything in front of it,
            inf where the target's unoccluded projection does not reach: the target's mask.
        columns: the full-resolution pixel column of each sample column (for positions).
        target_x: the target centre's camera-frame x (m): negative when it is to the left.
        obstacle_columns: obstacle ``i`` (id ``ID_FIRST_OBSTACLE + i``) to the first and last
            full-resolution column (continuous px, within the image) it covers in this image,
            or None out of view (:meth:`SceneRenderer.obstacle_columns`, computed on demand):
            the oracle names the side of a partial occlusion by where its occluder reaches.
        target_columns: the first and last full-resolution column (continuous px) of the
            target's unoccluded projection (:meth:`SceneRenderer.target_columns`), or None out
            of view or not given: the oracle's position, exact at any sampling (computed on
            demand, as ``obstacle_columns``: a frame with the target out of view needs none).
    """

    ids: NDArray[np.uint8]
    depth: Array
    target_depth: Array
    columns: NDArray[np.float64]
    target_x: float
    obstacle_columns: Callable[[int], tuple[float, float] | None] = _no_obstacles
    target_columns: Callable[[], tuple[float, float] | None] = _no_target


@dataclass(frozen=True, slots=True)
class CameraImage:
    """One camera's rendered image with its full-resolution ground truth."""

    image: NDArray[np.uint8]
    geometry: Geometry


@dataclass(frozen=True, slots=True)
class StereoFrame:
    """A rendered stereo pair."""

    left: CameraImage
    right: CameraImage


def _clip_hull(
    pts: NDArray[np.float64], normal: NDArray[np.float64], offset: float
) -> NDArray[np.float64]:
    """Points whose convex hull is that of ``pts`` cut to the half-space ``normal·p >= offset``.

    The points inside, and where the segment between each inside and outside pair crosses the
    plane (every pair, not only the hull's edges: the extra points lie inside the cut hull).
    """
    side = pts @ normal - offset
    inside = side >= 0.0
    a, b = np.nonzero(inside[:, None] & ~inside[None, :])
    t = side[a] / (side[a] - side[b])
    cut = pts[a] + t[:, None] * (pts[b] - pts[a])
    return np.concatenate([pts[inside], cut])


def _ray_angles(
    cam: CameraConfig, stride: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Sample columns and, per (camera, row, column), azimuth, elevation slope, depth factor.

    Azimuth psi is positive to the right; the slope k = tan(elevation) is negative below the
    horizon; the depth factor turns a horizontal distance along the ray into camera depth Z.
    """
    f = cam.focal
    tilt = math.radians(cam.tilt_deg)
    first = stride // 2
    us = np.arange(first, cam.width, stride, dtype=np.float64)
    vs = np.arange(first, cam.height, stride, dtype=np.float64)
    shape = (2, len(vs), len(us))
    psi, k, inv_h = np.empty(shape), np.empty(shape), np.empty(shape)
    for c in (LEFT, RIGHT):
        cx, cy = cam.principal_point(c)
        a = ((us + 0.5 - cx) / f)[None, :]
        b = ((vs + 0.5 - cy) / f)[:, None]
        fwd = math.cos(tilt) - b * math.sin(tilt)
        up = -(math.sin(tilt) + b * math.cos(tilt))
        hn = np.hypot(fwd, a)
        psi[c] = np.arctan2(a, fwd)
        k[c] = up / hn
        inv_h[c] = 1.0 / hn
    return us, psi, k, inv_h


class _Rays:
    """Per-sample ray data of both cameras on one pixel grid, and its azimuth table grid.

    Everything here is pose independent and computed once per rig. ``az`` indexes the
    camera-major azimuth table (``camera * n_az + entry``).
    """

    def __init__(self, cam: CameraConfig, stride: int, oversample: int) -> None:
        us, psi, k, inv_h = _ray_angles(cam, stride)
        _, psi_all, _, _ = _ray_angles(cam, 1)
        self.dpsi = (1.0 / cam.focal) / oversample
        self.psi0 = float(psi_all.min()) - self.dpsi
        self.n_az = n_az = math.ceil((float(psi_all.max()) - self.psi0) / self.dpsi) + 2
        grid = self.psi0 + self.dpsi * np.arange(n_az)
        # float32 is ample for positions in the arena (8 m across by default) and halves the
        # table's memory traffic.
        self.cos_grid = np.cos(grid).astype(np.float32)
        self.sin_grid = np.sin(grid).astype(np.float32)
        self.columns = us
        self.shape = psi.shape
        cam_offset = (np.arange(2, dtype=np.intp) * n_az)[:, None, None]
        local = np.clip(np.rint((psi - self.psi0) / self.dpsi).astype(np.intp), 0, n_az - 1)
        self.az = local + cam_offset
        self.k = k.astype(np.float32)
        self.inv_h = inv_h.astype(np.float32)
        with np.errstate(divide="ignore"):
            s_floor = np.where(k < 0.0, cam.mount_height / -k, np.inf)
        self.s_floor = s_floor.astype(np.float32)
        self.base_ids = np.where(k < 0.0, ID_FLOOR, ID_BACKGROUND).astype(np.uint8)
        self.cos_psi = np.cos(psi).astype(np.float32)
        self.sin_psi = np.sin(psi).astype(np.float32)
        # Per-column azimuth-entry ranges and per-row elevation ranges, for bounding boxes.
        self.col_lo = local.min(axis=1)  # (2, w), nondecreasing in w
        self.col_hi = local.max(axis=1)
        self.row_k_min = self.k.min(axis=(0, 2))  # (h,), decreasing in v
        self.row_k_max = self.k.max(axis=(0, 2))
        # Row bounds cost a few small numpy calls; they pay off on full images only.
        self.big = self.k.size > 20000


@dataclass(frozen=True, slots=True)
class _Table:
    """One pose's azimuth table: per object (target first) and camera-major entry."""

    s_in: Array  # (n_obj, 2 * n_az) horizontal distance to the entry point, inf for a miss
    s_out: Array  # (n_obj, 2 * n_az) distance to the exit point
    tex_base: NDArray[np.intp] | None  # (n_obj, 2 * n_az) texture index of the entry column
    first: NDArray[np.intp]  # (n_obj, 2) first hit entry per camera, -1 for none
    last: NDArray[np.intp]  # (n_obj, 2)


class SceneRenderer:
    """Renders a fixed layout's stereo pair (images and ground truth) for any robot pose.

    Args:
        layout: the scene.
        camera: the rig geometry.
        render: the look of the images.
        oracle_stride: the sparse ground-truth grid (:meth:`geometry`) samples every
            ``oracle_stride``-th pixel in both directions; larger is faster and coarser.
        native: run the per-azimuth and per-pixel loops in the native ray caster
            (:class:`stereo_sketch._native.RayCaster`, crate ``sketch_render``), several times
            faster; False runs the numpy code, which the tests keep as the reference: both give
            byte-equal images and ground truth.
    """

    def __init__(
        self,
        layout: Layout,
        camera: CameraConfig | None = None,
        render: RenderConfig | None = None,
        oracle_stride: int = 4,
        native: bool = True,
    ) -> None:
        self.layout = layout
        self.camera = camera or CameraConfig()
        self.config = render or RenderConfig()
        if oracle_stride < 1:
            raise ValueError("oracle_stride must be >= 1")
        self.full = _rays(self.camera, 1, self.config.oversample)
        # One table entry per pixel width is plenty for counting the target's pixels.
        self.sparse = _rays(self.camera, oracle_stride, 1)
        self._build_scene(layout)
        self._caster = self._ray_caster() if native else None
        self._projector = self._prism_projector() if native else None
        self._noise: Array | None = None
        rc = self.config
        offset = np.asarray(rc.offset, dtype=np.float32) + np.float32(0.5)
        # The native render's scalars, as float32 values: the same every frame.
        self._paint_scalars = (
            float(np.float32(1.0 / rc.texture.texel)),
            (float(rc.gain[0]), float(rc.gain[1])),
            (float(offset[0]), float(offset[1])),
            float(np.float32(rc.noise_sigma)),
        )
        self._base_grey = np.where(
            self.full.base_ids == ID_FLOOR,
            np.float32(self.config.floor_grey),
            np.float32(self.config.background_grey),
        ).astype(np.float32)

    # ----------------------------------------------------------------- scene preparation
    def _build_scene(self, layout: Layout) -> None:
        """Edge arrays of every prism (target first), padded to the largest edge count."""
        tc = self.config.texture
        prisms: list[Prism] = [layout.target, *layout.obstacles]
        self.prisms = prisms
        # Footprint corners of the obstacles, padded by repeating a corner (which leaves their
        # hulls alone), and their heights: for :meth:`obstacle_columns`.
        m = max((len(p.vertices) for p in layout.obstacles), default=0)
        corners = np.zeros((len(layout.obstacles), m, 2))
        for j, p in enumerate(layout.obstacles):
            corners[j] = np.concatenate([p.array, np.repeat(p.array[:1], m - len(p.vertices), 0)])
        heights = np.array([p.height for p in layout.obstacles], dtype=np.float64)
        self._obstacle_corners = corners, heights
        n_obj = len(prisms)
        n_e = max(len(p.vertices) for p in prisms)
        # Padding edges have a zero normal and a positive offset: they never constrain a ray.
        normals = np.zeros((n_obj, n_e, 2))
        offsets = np.ones((n_obj, n_e))
        starts = np.zeros((n_obj, n_e, 2))
        tangents = np.zeros((n_obj, n_e, 2))
        perim0 = np.zeros((n_obj, n_e))
        self._perimeters: list[NDArray[np.float64]] = []
        for j, p in enumerate(prisms):
            v = p.array
            e = np.roll(v, -1, axis=0) - v
            length = np.linalg.norm(e, axis=1)
            t = e / length[:, None]
            n = np.stack([t[:, 1], -t[:, 0]], axis=1)
            m = len(v)
            normals[j, :m] = n
            offsets[j, :m] = np.sum(n * v, axis=1)
            starts[j, :m] = v
            tangents[j, :m] = t
            cum = np.concatenate([[0.0], np.cumsum(length)])
            perim0[j, :m] = cum[:-1]
            self._perimeters.append(cum)
        f32 = np.float32
        self._normals, self._offsets = normals.astype(f32), offsets.astype(f32)
        self._starts, self._tangents = starts.astype(f32), tangents.astype(f32)
        self._perim0 = perim0.astype(f32)
        self._heights = [p.height for p in prisms]
        self._target_verts = layout.target.array
        self._target_points = tuple((x, y) for x, y in self._target_verts.tolist())
        self._target_centre = layout.target.centre
        self._ncols = np.array(
            [max(8, round(c[-1] / tc.texel)) for c in self._perimeters], dtype=np.intp
        )
        self._texel_h = np.array([c[-1] for c in self._perimeters]) / self._ncols
        self._inv_texel_h = (1.0 / self._texel_h).astype(np.float32)
        self._tex_rows = [math.ceil(p.height / tc.texel) + 1 for p in prisms]
        self._tex_h = max(self._tex_rows)
        self._tex_w = int(self._ncols.max())
        self._level_stride = self._tex_h * self._tex_w
        self._obj_stride = tc.levels * self._level_stride
        # Beyond f * texel * 2**l metres a pixel spans more than 2**l texels: use blur level l+1.
        self._level_dist = self.camera.focal * tc.texel * 2.0 ** np.arange(tc.levels - 1)
        rng = np.random.default_rng([layout.target.texture_seed, 7919])
        w, h = layout.arena
        self._patches = rng.uniform((0.0, 0.0), (w, h), size=(self.config.light_patches, 2))
        self._tex_stack: Array | None = None

    def _ray_caster(self) -> RayCaster:
        """The native loops for this layout's prisms (the same arrays the numpy path reads)."""
        return RayCaster(
            self._normals,
            self._starts,
            self._tangents,
            self._perim0,
            np.asarray(self._heights, dtype=np.float32),
            self._inv_texel_h,
            self._ncols.astype(np.int64),
            np.ascontiguousarray(self._level_dist, dtype=np.float64),
            int(self._obj_stride),
            int(self._level_stride),
            float(np.float32(self.camera.mount_height)),
        )

    @property
    def _tex(self) -> Array:
        """All prisms' shaded texture levels, flat; built on the first image render only."""
        if self._tex_stack is None:
            rc = self.config
            tc = rc.texture
            light = math.radians(rc.light_azimuth_deg)
            to_light = np.array([math.cos(light), math.sin(light)])
            stack = np.zeros((len(self.prisms), tc.levels, self._tex_h, self._tex_w), np.float32)
            for j, p in enumerate(self.prisms):
                rows, cols = self._tex_rows[j], int(self._ncols[j])
                tex = _prism_texture(p.texture_seed, rows, cols, tc)
                grey = float(np.random.default_rng(p.texture_seed + 1).uniform(70.0, 170.0))
                # Faces lit from the light's side are brighter: bake that shading in per column.
                cum = self._perimeters[j]
                m = len(p.vertices)
                centres = (np.arange(cols) + 0.5) * self._texel_h[j]
                face = np.clip(np.searchsorted(cum, centres, side="right") - 1, 0, m - 1)
                shade = rc.ambient + (1.0 - rc.ambient) * np.maximum(
                    0.0, self._normals[j, face] @ to_light
                )
                stack[j, :, :rows, :cols] = (grey + tex) * shade[None, None, :]
                # Rows above a prism's top repeat its top row: top faces take that colour.
                stack[j, :, rows:, :cols] = stack[j, :, rows - 1 : rows, :cols]
            self._tex_stack = stack.reshape(-1)
        return self._tex_stack

    # ----------------------------------------------------------------- per pose
    def _pose_arrays(
        self, rays: _Rays, pose: Pose, lo: int, hi: int
    ) -> tuple[Array, Array, Array, Array]:
        """What both table paths start from: the cameras' positions (2, 2), the world
        direction (dx, dy) of azimuth entries lo..hi-1, and ``num = c - n·cam`` (2, n_obj, E),
        positive where the camera is inside an edge's half-plane."""
        cams = self.camera.centres(pose).astype(np.float32)  # (2, 2)
        ct, st = math.cos(pose.theta), math.sin(pose.theta)
        # World direction of azimuth psi (positive right): the heading turned clockwise by psi.
        cg, sg = rays.cos_grid[lo:hi], rays.sin_grid[lo:hi]
        dx = ct * cg + st * sg
        dy = st * cg - ct * sg
        n = self._normals
        n_obj, n_e = self._offsets.shape
        num = self._offsets[None] - (cams @ n.reshape(-1, 2).T).reshape(2, n_obj, n_e)
        return cams, dx, dy, num

    def _table(
        self, rays: _Rays, pose: Pose, texture: bool, entries: tuple[int, int] | None = None
    ) -> _Table:
        """Intersect every prism with the azimuths of ``rays``' grid, in the top view.

        ``entries`` limits the work to grid entries lo..hi-1; the others count as misses.
        """
        lo, hi = entries if entries is not None else (0, rays.n_az)
        cams, dx, dy, num = self._pose_arrays(rays, pose, lo, hi)
        n = self._normals
        n_obj = self._offsets.shape[0]
        den = n[:, :, 0, None] * dx + n[:, :, 1, None] * dy  # (n_obj, E, n_az)
        zero = den == 0.0
        t = num[..., None] / np.where(zero, np.float32(1e-30), den)[None]
        t_enter = np.where((den < 0.0)[None], t, -np.inf)
        t_in = t_enter.max(axis=2)  # (2, n_obj, n_az)
        t_out = np.where((den > 0.0)[None], t, np.inf).min(axis=2)
        hit = (t_in < t_out) & (t_out > 0.0)
        if zero.any():
            hit &= ~(zero[None] & (num[..., None] < 0.0)).any(axis=2)
        s_in = np.where(hit, np.maximum(t_in, 0.0), np.inf)
        s_out = np.where(hit, t_out, np.inf)
        tex_base = None
        if texture:
            # Perimeter coordinate of the entry point gives the texture column.
            e_in = np.argmax(t_enter, axis=2)  # (2, n_obj, n_az)
            obj = np.arange(n_obj)[None, :, None]
            start = self._starts[obj, e_in]
            tang = self._tangents[obj, e_in]
            s_fin = np.where(hit, s_in, 0.0)
            px = cams[:, 0, None, None] + s_fin * dx - start[..., 0]
            py = cams[:, 1, None, None] + s_fin * dy - start[..., 1]
            perim = self._perim0[obj, e_in] + px * tang[..., 0] + py * tang[..., 1]
            col = (perim * self._inv_texel_h[None, :, None]).astype(np.intp)
            np.clip(col, 0, (self._ncols - 1)[None, :, None], out=col)
            level = np.zeros(col.shape, dtype=np.intp)
            for d in self._level_dist:
                level += s_fin > d
            base = np.where(hit, obj * self._obj_stride + level * self._level_stride + col, 0)
            tex_base = np.ascontiguousarray(base.transpose(1, 0, 2).reshape(n_obj, -1))
        hit_any = hit.any(axis=2)  # (2, n_obj)
        first = np.where(hit_any, lo + np.argmax(hit, axis=2), -1)
        last = np.where(hit_any, hi - 1 - np.argmax(hit[:, :, ::-1], axis=2), -1)
        return _Table(
            s_in=self._widen(s_in, lo, rays.n_az, np.inf),
            s_out=self._widen(s_out, lo, rays.n_az, np.inf),
            tex_base=tex_base,
            first=first.T.copy(),
            last=last.T.copy(),
        )

    @staticmethod
    def _widen(a: Array, lo: int, n_az: int, fill: float) -> Array:
        """(2, n_obj, m) entries lo..lo+m-1 as (n_obj, 2 * n_az) float32, ``fill`` elsewhere."""
        n_obj = a.shape[1]
        out = np.full((n_obj, 2, n_az), fill, dtype=np.float32)
        out[:, :, lo : lo + a.shape[2]] = a.transpose(1, 0, 2)
        return out.reshape(n_obj, -1)

    def _bbox(self, rays: _Rays, table: _Table, j: int) -> tuple[slice, slice] | None:
        """Rows and columns of ``rays`` that object ``j`` can cover, or None when unseen."""
        firsts, lasts = table.first[j], table.last[j]
        if firsts[0] < 0 and firsts[1] < 0:
            return None
        c0, c1 = rays.shape[2], 0
        cams = [c for c in (LEFT, RIGHT) if firsts[c] >= 0]
        for c in cams:
            c0 = min(c0, int(np.searchsorted(rays.col_hi[c], firsts[c], side="left")))
            c1 = max(c1, int(np.searchsorted(rays.col_lo[c], lasts[c], side="right")))
        if c1 <= c0:
            return None
        if not rays.big:
            return slice(None), slice(c0, c1)
        s_min, s_far = math.inf, 0.0
        for c in cams:
            seg = slice(c * rays.n_az + int(firsts[c]), c * rays.n_az + int(lasts[c]) + 1)
            s_min = min(s_min, float(table.s_in[j, seg].min()))
            out = table.s_out[j, seg]
            s_far = max(s_far, float(out[np.isfinite(out)].max(initial=0.0)))
        h = self.camera.mount_height
        height = self._heights[j]
        if s_min <= 0.0:
            return slice(None), slice(c0, c1)
        k_lo = -h / s_min
        k_hi = (height - h) / s_min if height >= h else (height - h) / max(s_far, s_min)
        rows = np.nonzero((rays.row_k_max >= k_lo) & (rays.row_k_min <= k_hi))[0]
        if rows.size == 0:
            return None
        return slice(int(rows[0]), int(rows[-1]) + 1), slice(c0, c1)

    def _cast(
        self, rays: _Rays, table: _Table, image: Array | None
    ) -> tuple[Array, NDArray[np.uint8], Array]:
        """Nearest distance, ids and the target's own distance for every ray of ``rays``.

        With ``image`` (the plain floor and background, same shape), the texture of each
        prism is painted into it where the prism is the nearest so far.
        """
        h = np.float32(self.camera.mount_height)
        s_best = rays.s_floor.copy()
        ids = rays.base_ids.copy()
        s_target = np.full(rays.shape, np.inf, dtype=np.float32)
        inv_texel = np.float32(1.0 / self.config.texture.texel)
        with np.errstate(divide="ignore", invalid="ignore"):
            for j in range(len(self.prisms)):
                box = self._bbox(rays, table, j)
                if box is None:
                    continue
                sl = (slice(None), *box)
                az = rays.az[sl]
                s = table.s_in[j][az]
                k = rays.k[sl]
                z = h + s * k
                height = np.float32(self._heights[j])
                hit = (z >= 0.0) & (z <= height)
                if height < h:
                    # Rays that pass over the near wall may come down onto the top face.
                    s_top = (height - h) / k
                    top = (z > height) & (s_top >= s) & (s_top <= table.s_out[j][az])
                    if top.any():
                        s = np.where(top, s_top, s)
                        hit |= top
                if j == 0:
                    s_target[sl] = np.where(hit, s, np.float32(np.inf))
                cur = s_best[sl]
                nearer = hit & (s < cur)
                np.copyto(cur, s, where=nearer)
                np.copyto(ids[sl], np.uint8(ID_TARGET + j), where=nearer)
                if image is not None and table.tex_base is not None:
                    row = np.clip(z * inv_texel, 0.0, self._tex_h - 1).astype(np.intp)
                    row *= self._tex_w
                    row += table.tex_base[j][az]
                    np.copyto(image[sl], self._tex[row], where=nearer)
        return s_best, ids, s_target

    def _target_x(self, pose: Pose) -> tuple[float, float]:
        """Camera-frame x of the target centre in each camera (m, positive right)."""
        tx, ty = self._target_centre
        fx, fy = pose.forward
        # The rig centre's x, then half the baseline either way (the left camera sits left).
        cx = (tx - pose.x) * fy - (ty - pose.y) * fx
        half = self.camera.baseline / 2.0
        return cx + half, cx - half

    def _geometry(
        self, rays: _Rays, cast: tuple[Array, NDArray[np.uint8], Array], pose: Pose
    ) -> tuple[Geometry, Geometry]:
        """Both cameras' ground truth from a cast's distances (depth = distance x inv_h)."""
        s_best, ids, s_t = cast
        return self._geometry_of(rays, ids, s_best * rays.inv_h, s_t * rays.inv_h, pose)

    def _geometry_of(
        self, rays: _Rays, ids: NDArray[np.uint8], depth: Array, t_depth: Array, pose: Pose
    ) -> tuple[Geometry, Geometry]:
        """Both cameras' ground truth from per-ray ids and depths (camera-major)."""
        tx = self._target_x(pose)
        return (
            Geometry(
                ids[0],
                depth[0],
                t_depth[0],
                rays.columns,
                tx[0],
                functools.partial(self.obstacle_columns, pose, LEFT),
                functools.partial(self.target_columns, pose, LEFT),
            ),
            Geometry(
                ids[1],
                depth[1],
                t_depth[1],
                rays.columns,
                tx[1],
                functools.partial(self.obstacle_columns, pose, RIGHT),
                functools.partial(self.target_columns, pose, RIGHT),
            ),
        )

    def obstacle_columns(self, pose: Pose, camera: int, index: int) -> tuple[float, float] | None:
        """First and last column (continuous px) of obstacle ``index`` in one camera's image.

        The columns of the part of the prism that lies in front of the camera and between the
        image's top and bottom rows, clipped to the image's width: what the id buffer of a full
        render shows of it (other obstacles in front aside). None when it is out of view.
        """
        corners, heights = self._obstacle_corners
        return self._prism_columns(pose, camera, corners[index], float(heights[index]))

    def target_columns(self, pose: Pose, camera: int) -> tuple[float, float] | None:
        """The first and last column (continuous px) of the target's unoccluded projection in
        one camera's image, as :meth:`obstacle_columns` (exact, where the oracle's sparse grid
        places each edge only to within half its stride)."""
        return self._prism_columns(pose, camera, self._target_verts, self.prisms[0].height)

    def _prism_columns(
        self, pose: Pose, camera: int, corners: NDArray[np.float64], height: float
    ) -> tuple[float, float] | None:
        """The columns a vertical prism's in-image part spans (see :meth:`obstacle_columns`).

        Native (``PrismProjector``, crate ``sketch_render``) unless the renderer was built with
        ``native=False``; :meth:`_prism_columns_numpy` is the same cut in numpy, kept as the
        reference the tests hold the native result to.
        """
        if self._projector is None:
            return self._prism_columns_numpy(pose, camera, corners, height)
        origin = self.camera.centres(pose)[camera]
        return self._projector.columns(
            camera, corners, height, (float(origin[0]), float(origin[1])), pose.forward
        )

    def _prism_projector(self) -> PrismProjector:
        """The native span of a prism for this rig."""
        cam = self.camera
        return PrismProjector(
            cam.focal,
            (cam.principal_point(LEFT), cam.principal_point(RIGHT)),
            float(cam.width),
            float(cam.height),
            math.radians(cam.tilt_deg),
            cam.mount_height,
            _NEAR_PLANE,
        )

    def _prism_columns_numpy(
        self, pose: Pose, camera: int, corners: NDArray[np.float64], height: float
    ) -> tuple[float, float] | None:
        """The numpy reference of :meth:`_prism_columns`: the points' hull cut plane by plane."""
        cam = self.camera
        tilt = math.radians(cam.tilt_deg)
        fx, fy = pose.forward
        ox, oy = self.camera.centres(pose)[camera]
        rx, ry = corners[:, 0] - ox, corners[:, 1] - oy
        fwd = np.tile(rx * fx + ry * fy, 2)
        up = np.repeat([0.0, height], len(rx)) - cam.mount_height
        pts = np.stack(
            [
                np.tile(rx * fy - ry * fx, 2),
                -(math.sin(tilt) * fwd + math.cos(tilt) * up),
                math.cos(tilt) * fwd - math.sin(tilt) * up,
            ],
            axis=1,
        )
        u0, v0 = cam.principal_point(camera)
        # Half-spaces a·(x, y, z) >= b of the camera frame: in front of it, below the image's
        # top row, above its bottom row.
        normals = np.array(
            [[0.0, 0.0, 1.0], [0.0, cam.focal, v0], [0.0, -cam.focal, cam.height - v0]]
        )
        offsets = np.array([_NEAR_PLANE, 0.0, 0.0])
        if not (pts @ normals.T >= offsets).all():
            for normal, offset in zip(normals, offsets, strict=True):
                pts = _clip_hull(pts, normal, float(offset))
            if len(pts) == 0:
                return None
        u = u0 + cam.focal * pts[:, 0] / pts[:, 2]
        lo, hi = max(float(u.min()), 0.0), min(float(u.max()), float(cam.width))
        return (lo, hi) if lo < hi else None

    def geometry(self, pose: Pose) -> tuple[Geometry, Geometry]:
        """Left and right ground truth on the oracle's sparse pixel grid (cheap).

        Only the azimuths that the target spans are cast: ``target_depth`` is exact, and
        ``ids`` and ``depth`` are exact wherever the target's projection reaches, which is all
        the oracle reads; elsewhere they show the plain floor and background.
        """
        rays = self.sparse
        entries = self._target_entries(rays, pose)
        if entries is None:
            cast = (rays.s_floor, rays.base_ids, np.full(rays.shape, np.inf, np.float32))
            return self._geometry(rays, cast, pose)
        if self._caster is not None:
            lo, hi = entries
            cams, dx, dy, num = self._pose_arrays(rays, pose, lo, hi)
            flat = self._caster.cast(
                num,
                cams,
                dx,
                dy,
                lo,
                rays.n_az,
                rays.az,
                rays.k,
                rays.s_floor,
                rays.base_ids,
                rays.col_lo,
                rays.col_hi,
                rays.row_k_min,
                rays.row_k_max,
            )
            shape = rays.shape
            native = (flat[0].reshape(shape), flat[1].reshape(shape), flat[2].reshape(shape))
            return self._geometry(rays, native, pose)
        table = self._table(rays, pose, texture=False, entries=entries)
        return self._geometry(rays, self._cast(rays, table, None), pose)

    def _target_entries(self, rays: _Rays, pose: Pose) -> tuple[int, int] | None:
        """The azimuth grid entries the target spans in either camera; None when unseen."""
        # In Python floats: a few vertices, where numpy's per-call cost would dominate.
        fx, fy = pose.forward
        psi: list[float] = []
        for cx, cy in self.camera.centre_points(pose):
            rel = [(x - cx, y - cy) for x, y in self._target_points]
            fwd = [rx * fx + ry * fy for rx, ry in rel]
            behind = [f <= 0.0 for f in fwd]
            if all(behind):
                continue  # wholly behind: the field of view is far narrower than 180°
            if any(behind):
                return 0, rays.n_az  # straddles a camera's side line: cast everything
            psi.extend(
                math.atan2(rx * fy - ry * fx, f) for (rx, ry), f in zip(rel, fwd, strict=True)
            )
        if not psi:
            return None
        lo = max(math.floor((min(psi) - rays.psi0) / rays.dpsi) - 1, 0)
        hi = min(math.ceil((max(psi) - rays.psi0) / rays.dpsi) + 2, rays.n_az)
        if hi <= lo:
            return None
        return lo, hi

    def render(self, pose: Pose, rng: np.random.Generator) -> StereoFrame:
        """The full-resolution stereo pair at ``pose``; ``rng`` draws the sensor noise only."""
        if self._caster is not None:
            return self._render_native(pose, rng)
        rc = self.config
        rays = self.full
        table = self._table(rays, pose, texture=True)
        img = self._base_grey.copy()
        if rc.light_patches:
            img += self._patch_light(pose)
        cast = self._cast(rays, table, img)
        gain = np.asarray(rc.gain, dtype=np.float32)[:, None, None]
        offset = np.asarray(rc.offset, dtype=np.float32)[:, None, None] + np.float32(0.5)
        img *= gain
        img += offset
        if rc.noise_sigma > 0.0:
            img += np.float32(rc.noise_sigma) * self._noise_slice(rays.shape, rng)
        np.clip(img, 0.0, 255.0, out=img)
        out = img.astype(np.uint8)
        left, right = self._geometry(rays, cast, pose)
        return StereoFrame(CameraImage(out[0], left), CameraImage(out[1], right))

    def _render_native(self, pose: Pose, rng: np.random.Generator) -> StereoFrame:
        """:meth:`render` through the native ray caster: the same operations in the same
        order in float32, so the same bytes (the light patches stay in numpy)."""
        assert self._caster is not None
        rc = self.config
        rays = self.full
        cams, dx, dy, num = self._pose_arrays(rays, pose, 0, rays.n_az)
        grey = self._base_grey
        if rc.light_patches:
            grey = grey + self._patch_light(pose)
        inv_texel, gain, offset, sigma = self._paint_scalars
        noise = self._noise_slice(rays.shape, rng) if sigma > 0.0 else np.empty(0, np.float32)
        flat = self._caster.render(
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
            grey,
            self._tex,
            self._tex_h,
            self._tex_w,
            inv_texel,
            gain,
            offset,
            sigma,
            noise,
            rays.inv_h,
        )
        shape = rays.shape
        depth, ids, t_depth = flat[0].reshape(shape), flat[1].reshape(shape), flat[2].reshape(shape)
        pixels = flat[3].reshape(shape)
        left, right = self._geometry_of(rays, ids, depth, t_depth, pose)
        return StereoFrame(CameraImage(pixels[0], left), CameraImage(pixels[1], right))

    def _patch_light(self, pose: Pose) -> Array:
        """Brightness that the floor light patches add (soft discs on the floor)."""
        rc = self.config
        rays = self.full
        ct, st = np.float32(math.cos(pose.theta)), np.float32(math.sin(pose.theta))
        dx = ct * rays.cos_psi + st * rays.sin_psi
        dy = st * rays.cos_psi - ct * rays.sin_psi
        cams = self.camera.centres(pose).astype(np.float32)
        floor = rays.base_ids == ID_FLOOR
        s = np.where(floor, rays.s_floor, np.float32(0.0))
        px = cams[:, 0, None, None] + s * dx
        py = cams[:, 1, None, None] + s * dy
        out = np.zeros(rays.shape, dtype=np.float32)
        inv_r2 = np.float32(1.0 / rc.patch_radius**2)
        for x, y in self._patches.astype(np.float32):
            d2 = ((px - x) ** 2 + (py - y) ** 2) * inv_r2
            out += np.float32(rc.patch_grey) * np.exp(-(d2**2))
        out[~floor] = 0.0
        return out

    def _noise_slice(self, shape: tuple[int, ...], rng: np.random.Generator) -> Array:
        """Unit Gaussian noise for one frame: a random window of a bank drawn once.

        Drawing 120k normals per frame would cost more than the whole render.
        """
        size = math.prod(shape)
        if self._noise is None:
            bank_rng = np.random.default_rng([self.layout.target.texture_seed, 104729])
            self._noise = bank_rng.standard_normal(size * 4, dtype=np.float32)
        start = int(rng.integers(0, self._noise.size - size))
        return self._noise[start : start + size].reshape(shape)


@functools.lru_cache(maxsize=64)
def _prism_texture(seed: int, rows: int, cols: int, config: TextureConfig) -> Array:
    """A prism's zero-mean texture levels, cached: the held-out layouts come back often."""
    tex = surface_texture(seed, rows, cols, config)
    tex.flags.writeable = False
    return tex


_RAYS_CACHE: dict[tuple[CameraConfig, int, int], _Rays] = {}


def _rays(cam: CameraConfig, stride: int, oversample: int) -> _Rays:
    """The ray data of a rig and sampling, built once per process and shared by renderers."""
    key = (cam, stride, oversample)
    rays = _RAYS_CACHE.get(key)
    if rays is None:
        rays = _RAYS_CACHE[key] = _Rays(cam, stride, oversample)
    return rays
