"""The stereo camera rig and a ray-casting renderer of 8-bit grey images with ground truth.

Geometry (paper §5.2): two parallel cameras, baseline 0.17 m, 0.6 m above the floor, tilted 10°
down, 60° horizontal field of view at 256 × 240 px, so f = 128 / tan 30° ≈ 221.7 px and a point
at depth Z has disparity f·B/Z ≈ 37.7 px·m / Z. Camera frame: x right, y down, z along the
optical axis; pixel (u, v) covers [u, u+1) × [v, v+1) and its ray goes through its centre.

The scene is the floor plane, vertical convex prisms (obstacles and the target) and a plain
background. Everything but the floor is a vertical prism, so where a ray meets a prism depends
on the ray's azimuth alone, and its height at that point on the ray's elevation. The renderer
uses that: per pose it intersects a fine table of azimuths (``oversample`` entries per pixel
width) with every prism in the top view, and per pixel it only looks up its azimuth's entry and
checks the height. Because of the tilt a pixel's azimuth depends on both u and v; the per-pixel
azimuth, elevation slope and depth factor are computed once per rig.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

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

LEFT = 0
"""Camera index of the left camera."""
RIGHT = 1
"""Camera index of the right camera."""

Array = NDArray[np.float32]


@dataclass(frozen=True, slots=True)
class CameraConfig:
    """The rig's geometry.

    Attributes:
        width, height: image size (px).
        hfov_deg: horizontal field of view (degrees).
        baseline: distance between the two optical centres (m).
        mount_height: height of the optical centres above the floor (m).
        tilt_deg: downward tilt of both optical axes (degrees).
        mount_forward: how far ahead of the wheel axle the rig sits (m); at the footprint's
            front edge by default, so the robot sees a target right in front of it.
        right_vertical_offset_px: the right camera's principal point lies this many pixels
            lower (rough calibration); 0 is a perfectly rectified pair.
    """

    width: int = 256
    height: int = 240
    hfov_deg: float = 60.0
    baseline: float = 0.17
    mount_height: float = 0.6
    tilt_deg: float = 10.0
    mount_forward: float = 0.20
    right_vertical_offset_px: float = 0.0

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16:
            raise ValueError("image must be at least 16 x 16")
        if not 0.0 < self.hfov_deg < 170.0:
            raise ValueError(f"hfov_deg must be in (0, 170), got {self.hfov_deg}")
        if self.baseline <= 0.0 or self.mount_height <= 0.0:
            raise ValueError("baseline and mount_height must be positive")

    @property
    def focal(self) -> float:
        """Focal length in pixels: (width / 2) / tan(hfov / 2)."""
        return (self.width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    def principal_point(self, camera: int) -> tuple[float, float]:
        """(cx, cy) of a camera in continuous pixel coordinates."""
        dy = self.right_vertical_offset_px if camera == RIGHT else 0.0
        return self.width / 2.0, self.height / 2.0 + dy

    def disparity(self, depth: float) -> float:
        """The disparity f·B/Z (px) of a point at depth ``depth`` (m)."""
        return self.focal * self.baseline / depth

    def centres(self, pose: Pose) -> NDArray[np.float64]:
        """(2, 2): top-view positions of the left and right optical centres for a robot pose."""
        fx, fy = pose.forward
        lx, ly = pose.left
        mx, my = pose.x + self.mount_forward * fx, pose.y + self.mount_forward * fy
        half = self.baseline / 2.0
        return np.array([[mx + half * lx, my + half * ly], [mx - half * lx, my - half * ly]])

    def to_camera(
        self, pose: Pose, camera: int, point: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        """A world point (x, y, z) in a camera's frame (x right, y down, z optical axis)."""
        cx, cy = self.centres(pose)[camera]
        rx, ry, up = point[0] - cx, point[1] - cy, point[2] - self.mount_height
        fx, fy = pose.forward
        fwd = rx * fx + ry * fy
        right = rx * fy - ry * fx
        a = math.radians(self.tilt_deg)
        z_c = math.cos(a) * fwd - math.sin(a) * up
        y_c = -(math.sin(a) * fwd + math.cos(a) * up)
        return right, y_c, z_c

    def project(
        self, pose: Pose, camera: int, point: tuple[float, float, float]
    ) -> tuple[float, float]:
        """Continuous pixel coordinates (u, v) of a world point; it lies in pixel floor(u, v)."""
        x, y, z = self.to_camera(pose, camera, point)
        if z <= 0.0:
            raise ValueError("point is behind the camera")
        cx, cy = self.principal_point(camera)
        return cx + self.focal * x / z, cy + self.focal * y / z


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
        if self.noise_sigma < 0.0:
            raise ValueError("noise_sigma must be >= 0")
        if self.oversample < 1:
            raise ValueError("oversample must be >= 1")
        if self.light_patches < 0:
            raise ValueError("light_patches must be >= 0")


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
    """

    ids: NDArray[np.uint8]
    depth: Array
    target_depth: Array
    columns: NDArray[np.float64]
    target_x: float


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
    """Per-sample ray data of both cameras on one pixel grid (pose independent)."""

    def __init__(
        self, cam: CameraConfig, psi0: float, dpsi: float, n_az: int, stride: int
    ) -> None:
        us, psi, k, inv_h = _ray_angles(cam, stride)
        self.columns = us
        self.shape = psi.shape
        cam_offset = (np.arange(2, dtype=np.intp) * n_az)[:, None, None]
        local = np.clip(np.rint((psi - psi0) / dpsi).astype(np.intp), 0, n_az - 1)
        self.az = local + cam_offset
        self.k = k.astype(np.float32)
        self.inv_h = inv_h.astype(np.float32)
        with np.errstate(divide="ignore"):
            s_floor = np.where(k < 0.0, cam.mount_height / -k, np.inf)
        self.s_floor = s_floor.astype(np.float32)
        self.base_ids = np.where(k < 0.0, ID_FLOOR, ID_BACKGROUND).astype(np.uint8)
        self.cos_psi = np.cos(psi).astype(np.float32)
        self.sin_psi = np.sin(psi).astype(np.float32)
        # Per-column azimuth-index ranges and per-row elevation ranges, for bounding boxes.
        self.col_lo = local.min(axis=1)  # (2, w), nondecreasing in w
        self.col_hi = local.max(axis=1)
        self.row_k_min = self.k.min(axis=(0, 2))  # (h,), decreasing in v
        self.row_k_max = self.k.max(axis=(0, 2))
        self.big = self.k.size > 20000


@dataclass(frozen=True, slots=True)
class _Table:
    """One pose's azimuth table: per object (target first) and camera-major azimuth index."""

    s_in: Array  # (n_obj, 2 * n_az) horizontal distance to the entry point, inf for a miss
    s_out: Array  # (n_obj, 2 * n_az) distance to the exit point
    tex_base: NDArray[np.intp]  # (n_obj * 2 * n_az,) texture index of the entry column
    first: NDArray[np.intp]  # (n_obj, 2) first hit azimuth index per camera, -1 for none
    last: NDArray[np.intp]  # (n_obj, 2)


class SceneRenderer:
    """Renders a fixed layout's stereo pair (images and ground truth) for any robot pose."""

    def __init__(
        self,
        layout: Layout,
        camera: CameraConfig | None = None,
        render: RenderConfig | None = None,
        oracle_stride: int = 4,
    ) -> None:
        self.layout = layout
        self.camera = cam = camera or CameraConfig()
        self.config = rc = render or RenderConfig()
        self._dpsi = (1.0 / cam.focal) / rc.oversample
        # The table spans the azimuths of every pixel of both cameras.
        _, psi_all, _, _ = _ray_angles(cam, 1)
        self._psi0 = float(psi_all.min()) - self._dpsi
        self._n_az = int(math.ceil((float(psi_all.max()) - self._psi0) / self._dpsi)) + 2
        psi = self._psi0 + self._dpsi * np.arange(self._n_az)
        self._cos_psi = np.cos(psi)
        self._sin_psi = np.sin(psi)
        self.full = _Rays(cam, self._psi0, self._dpsi, self._n_az, 1)
        if oracle_stride < 1:
            raise ValueError("oracle_stride must be >= 1")
        self.oracle_rays = _Rays(cam, self._psi0, self._dpsi, self._n_az, oracle_stride)
        self._build_scene(layout)
        self._noise: Array | None = None

    # ----------------------------------------------------------------- scene preparation
    def _build_scene(self, layout: Layout) -> None:
        rc = self.config
        tc = rc.texture
        prisms: list[Prism] = [layout.target, *layout.obstacles]
        self.prisms = prisms
        n_obj = len(prisms)
        n_e = max(len(p.vertices) for p in prisms)
        normals = np.zeros((n_obj, n_e, 2))
        offsets = np.ones((n_obj, n_e))
        starts = np.zeros((n_obj, n_e, 2))
        tangents = np.zeros((n_obj, n_e, 2))
        perim0 = np.zeros((n_obj, n_e))
        heights = np.array([p.height for p in prisms])
        texel_h = np.zeros(n_obj)
        ncols = np.zeros(n_obj, dtype=np.intp)
        light = math.radians(rc.light_azimuth_deg)
        to_light = np.array([math.cos(light), math.sin(light)])
        textures = []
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
            cols = max(8, round(cum[-1] / tc.texel))
            rows = int(math.ceil(p.height / tc.texel)) + 1
            texel_h[j] = cum[-1] / cols
            ncols[j] = cols
            tex = surface_texture(p.texture_seed, rows, cols, tc)
            grey = float(np.random.default_rng(p.texture_seed + 1).uniform(70.0, 170.0))
            centres = (np.arange(cols) + 0.5) * texel_h[j]
            face = np.clip(np.searchsorted(cum, centres, side="right") - 1, 0, m - 1)
            shade = rc.ambient + (1.0 - rc.ambient) * np.maximum(0.0, n[face] @ to_light)
            textures.append(((grey + tex) * shade[None, None, :]).astype(np.float32))
        h_max = max(t.shape[1] for t in textures)
        w_max = max(t.shape[2] for t in textures)
        stack = np.zeros((n_obj, tc.levels, h_max, w_max), dtype=np.float32)
        for j, t in enumerate(textures):
            stack[j, :, : t.shape[1], : t.shape[2]] = t
            stack[j, :, t.shape[1] :, : t.shape[2]] = t[:, -1:, :]
        self._tex = stack.reshape(-1)
        self._tex_w = w_max
        self._tex_h = h_max
        self._level_stride = h_max * w_max
        self._obj_stride = tc.levels * h_max * w_max
        self._normals, self._offsets = normals, offsets
        self._starts, self._tangents, self._perim0 = starts, tangents, perim0
        self._heights = heights
        self._texel_h, self._ncols = texel_h, ncols
        # Distances beyond which a pixel spans more than 2**l texels: pick blur level l.
        f = self.camera.focal
        self._level_dist = f * tc.texel * 2.0 ** np.arange(tc.levels - 1)
        self._patches = self._light_patches(layout)

    def _light_patches(self, layout: Layout) -> NDArray[np.float64]:
        rc = self.config
        rng = np.random.default_rng([layout.target.texture_seed, 7919])
        w, h = layout.arena
        xy = rng.uniform((0.0, 0.0), (w, h), size=(rc.light_patches, 2))
        return xy

    # ----------------------------------------------------------------- per pose
    def _table(self, pose: Pose) -> _Table:
        cams = self.camera.centres(pose)  # (2, 2)
        ct, st = math.cos(pose.theta), math.sin(pose.theta)
        # World direction of azimuth psi (positive right): heading rotated clockwise by psi.
        dx = ct * self._cos_psi + st * self._sin_psi
        dy = st * self._cos_psi - ct * self._sin_psi
        n = self._normals
        den = n[:, :, 0, None] * dx + n[:, :, 1, None] * dy  # (n_obj, E, n_az)
        num = self._offsets[None] - np.einsum("oed,cd->ceo", n, cams).transpose(0, 2, 1)
        # num: (2, n_obj, E): c - n.cam; the camera is inside the half-plane when positive.
        zero = den == 0.0
        den_safe = np.where(zero, 1e-30, den)
        t = num[..., None] / den_safe[None]
        enter = den < 0.0
        t_enter = np.where(enter[None], t, -np.inf)
        e_in = np.argmax(t_enter, axis=2)  # (2, n_obj, n_az)
        t_in = np.take_along_axis(t_enter, e_in[:, :, None, :], axis=2)[:, :, 0, :]
        t_out = np.where((den > 0.0)[None], t, np.inf).min(axis=2)
        parallel_out = (zero[None] & (num[..., None] < 0.0)).any(axis=2)
        hit = (t_in < t_out) & (t_out > 0.0) & ~parallel_out
        s_in = np.where(hit, np.maximum(t_in, 0.0), np.inf)
        s_out = np.where(hit, t_out, np.inf)
        # Perimeter coordinate of the entry point, for the texture column.
        obj = np.arange(len(self.prisms))[None, :, None]
        start = self._starts[obj, e_in]  # (2, n_obj, n_az, 2)
        tang = self._tangents[obj, e_in]
        s_fin = np.where(hit, s_in, 0.0)
        px = cams[:, 0, None, None] + s_fin * dx - start[..., 0]
        py = cams[:, 1, None, None] + s_fin * dy - start[..., 1]
        perim = self._perim0[obj, e_in] + px * tang[..., 0] + py * tang[..., 1]
        col = np.floor(perim / self._texel_h[None, :, None]).astype(np.intp)
        np.clip(col, 0, (self._ncols - 1)[None, :, None], out=col)
        level = np.zeros(col.shape, dtype=np.intp)
        for d in self._level_dist:
            level += s_fin > d
        base = obj * self._obj_stride + level * self._level_stride + col
        base = np.where(hit, base, 0)
        hit_any = hit.any(axis=2)  # (2, n_obj)
        first = np.where(hit_any, np.argmax(hit, axis=2), -1)
        last = np.where(hit_any, self._n_az - 1 - np.argmax(hit[:, :, ::-1], axis=2), -1)
        n_obj = len(self.prisms)
        return _Table(
            s_in=np.ascontiguousarray(s_in.transpose(1, 0, 2).reshape(n_obj, -1), np.float32),
            s_out=np.ascontiguousarray(s_out.transpose(1, 0, 2).reshape(n_obj, -1), np.float32),
            tex_base=np.ascontiguousarray(base.transpose(1, 0, 2)).reshape(-1),
            first=first.T.copy(),
            last=last.T.copy(),
        )

    def _bbox(
        self, rays: _Rays, table: _Table, j: int
    ) -> tuple[slice, slice] | None:
        """Rows and columns of ``rays`` that object ``j`` can cover, or None when unseen."""
        firsts, lasts = table.first[j], table.last[j]
        if np.all(firsts < 0):
            return None
        if not rays.big:
            return slice(None), slice(None)
        c0, c1 = rays.shape[2], 0
        s_min, s_far = math.inf, 0.0
        n_az = self._n_az
        for c in (LEFT, RIGHT):
            a0, a1 = int(firsts[c]), int(lasts[c])
            if a0 < 0:
                continue
            c0 = min(c0, int(np.searchsorted(rays.col_hi[c], a0, side="left")))
            c1 = max(c1, int(np.searchsorted(rays.col_lo[c], a1, side="right")))
            seg = slice(c * n_az + a0, c * n_az + a1 + 1)
            s_min = min(s_min, float(table.s_in[j, seg].min()))
            s_far = max(s_far, float(np.nanmax(np.where(np.isfinite(table.s_out[j, seg]),
                                                        table.s_out[j, seg], 0.0))))
        if c1 <= c0:
            return None
        h = self.camera.mount_height
        height = float(self._heights[j])
        if s_min <= 0.0:
            k_lo, k_hi = -math.inf, math.inf
        else:
            k_lo = -h / s_min
            k_hi = (height - h) / s_min if height >= h else (height - h) / max(s_far, s_min)
        rows = np.nonzero((rays.row_k_max >= k_lo) & (rays.row_k_min <= k_hi))[0]
        if rows.size == 0:
            return None
        return slice(int(rows[0]), int(rows[-1]) + 1), slice(c0, c1)

    def _cast(
        self, rays: _Rays, table: _Table, pose: Pose
    ) -> tuple[Array, NDArray[np.uint8], Array]:
        """Nearest distance, ids and the target's own distance for every ray of ``rays``."""
        h = np.float32(self.camera.mount_height)
        s_best = rays.s_floor.copy()
        ids = rays.base_ids.copy()
        s_target = np.full(rays.shape, np.inf, dtype=np.float32)
        with np.errstate(divide="ignore", invalid="ignore"):
            for j in range(len(self.prisms)):
                box = self._bbox(rays, table, j)
                if box is None:
                    continue
                sl = (slice(None), *box)
                s = table.s_in[j][rays.az[sl]]
                k = rays.k[sl]
                z = h + s * k
                height = np.float32(self._heights[j])
                hit = (z >= 0.0) & (z <= height)
                if height < h:
                    # Rays that pass over the near wall may come down onto the top face.
                    s_top = (height - h) / k
                    top = (z > height) & (s_top >= s) & (s_top <= table.s_out[j][rays.az[sl]])
                    s = np.where(top, s_top, s)
                    hit |= top
                if j == 0:
                    s_target[sl] = np.where(hit, s, np.float32(np.inf))
                cur = s_best[sl]
                nearer = hit & (s < cur)
                np.copyto(cur, s, where=nearer)
                np.copyto(ids[sl], np.uint8(ID_TARGET + j), where=nearer)
        return s_best, ids, s_target

    def _target_x(self, pose: Pose) -> tuple[float, float]:
        tx, ty = self.layout.target.centre
        fx, fy = pose.forward
        out = []
        for cx, cy in self.camera.centres(pose):
            rx, ry = tx - cx, ty - cy
            out.append(rx * fy - ry * fx)
        return out[0], out[1]

    def _geometry(
        self, rays: _Rays, s_best: Array, ids: NDArray[np.uint8], s_t: Array, pose: Pose
    ) -> tuple[Geometry, Geometry]:
        depth = s_best * rays.inv_h
        t_depth = s_t * rays.inv_h
        tx = self._target_x(pose)
        return (
            Geometry(ids[0], depth[0], t_depth[0], rays.columns, tx[0]),
            Geometry(ids[1], depth[1], t_depth[1], rays.columns, tx[1]),
        )

    def geometry(self, pose: Pose) -> tuple[Geometry, Geometry]:
        """Left and right ground truth on the oracle's sparse pixel grid (cheap)."""
        table = self._table(pose)
        return self._geometry(self.oracle_rays, *self._cast(self.oracle_rays, table, pose), pose)

    def render(
        self, pose: Pose, rng: np.random.Generator
    ) -> tuple[StereoFrame, tuple[Geometry, Geometry]]:
        """The full stereo pair at ``pose``, and the oracle-grid ground truth of the same pose.

        ``rng`` draws the sensor noise only.
        """
        table = self._table(pose)
        rays = self.full
        s_best, ids, s_t = self._cast(rays, table, pose)
        image = self._shade(rays, table, pose, s_best, ids, rng)
        left, right = self._geometry(rays, s_best, ids, s_t, pose)
        sparse = self._geometry(self.oracle_rays, *self._cast(self.oracle_rays, table, pose), pose)
        frame = StereoFrame(CameraImage(image[0], left), CameraImage(image[1], right))
        return frame, sparse

    def _shade(
        self,
        rays: _Rays,
        table: _Table,
        pose: Pose,
        s_best: Array,
        ids: NDArray[np.uint8],
        rng: np.random.Generator,
    ) -> NDArray[np.uint8]:
        rc = self.config
        h = np.float32(self.camera.mount_height)
        obj = ids >= ID_TARGET
        img = np.where(ids == ID_FLOOR, np.float32(rc.floor_grey), np.float32(rc.background_grey))
        if rc.light_patches:
            img += self._patch_light(rays, pose, ids)
        flat = (ids.astype(np.intp) - ID_TARGET) * (2 * self._n_az) + rays.az
        np.copyto(flat, 0, where=~obj)
        z = h + np.where(obj, s_best, np.float32(0.0)) * rays.k
        row = np.clip(z * np.float32(1.0 / rc.texture.texel), 0.0, self._tex_h - 1).astype(np.intp)
        tex = self._tex[table.tex_base[flat] + row * self._tex_w]
        np.copyto(img, tex, where=obj)
        gain = np.asarray(rc.gain, dtype=np.float32)[:, None, None]
        offset = np.asarray(rc.offset, dtype=np.float32)[:, None, None]
        img = img * gain + (offset + np.float32(0.5))
        if rc.noise_sigma > 0.0:
            img += np.float32(rc.noise_sigma) * self._noise_slice(rays.shape, rng)
        np.clip(img, 0.0, 255.0, out=img)
        return img.astype(np.uint8)

    def _patch_light(self, rays: _Rays, pose: Pose, ids: NDArray[np.uint8]) -> Array:
        """Brightness added by the floor light patches (soft discs on the floor)."""
        rc = self.config
        ct, st = np.float32(math.cos(pose.theta)), np.float32(math.sin(pose.theta))
        dx = ct * rays.cos_psi + st * rays.sin_psi
        dy = st * rays.cos_psi - ct * rays.sin_psi
        cams = self.camera.centres(pose).astype(np.float32)
        s = np.where(ids == ID_FLOOR, rays.s_floor, np.float32(0.0))
        px = cams[:, 0, None, None] + s * dx
        py = cams[:, 1, None, None] + s * dy
        out = np.zeros(rays.shape, dtype=np.float32)
        inv_r2 = np.float32(1.0 / rc.patch_radius**2)
        for x, y in self._patches.astype(np.float32):
            d2 = ((px - x) ** 2 + (py - y) ** 2) * inv_r2
            out += np.float32(rc.patch_grey) * np.exp(-(d2**2))
        out[ids != ID_FLOOR] = 0.0
        return out

    def _noise_slice(self, shape: tuple[int, int, int], rng: np.random.Generator) -> Array:
        """Unit Gaussian noise for one frame: a random window of a bank drawn once.

        Drawing 120k normals per frame would cost more than the whole render.
        """
        size = shape[0] * shape[1] * shape[2]
        if self._noise is None:
            bank_rng = np.random.default_rng(self.layout.target.texture_seed + 17)
            self._noise = bank_rng.standard_normal(size * 4, dtype=np.float32)
        start = int(rng.integers(0, self._noise.size - size))
        return self._noise[start : start + size].reshape(shape)
