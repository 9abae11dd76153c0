"""Type stubs of the native vision core (crates/sketch_py). See docs/matching.md."""

from typing import Final, Literal, Self, final

import numpy as np
from numpy.typing import NDArray

NO_SAD: Final[int]
REASON_VALID: Final[int]
REASON_OUT_OF_IMAGE: Final[int]
REASON_LOW_TEXTURE: Final[int]
REASON_NOT_UNIQUE: Final[int]
REASON_LR_INCONSISTENT: Final[int]
N_SEEN: Final[int]
N_IMAGE_STATUSES: Final[int]
N_STATES: Final[int]

class VisionError(ValueError):
    """Bad input to the vision core: wrong dtype, shape or size, a value of the wrong type, an
    argument out of its range, or an invalid config value; the message names the argument."""

__all__ = [
    "NO_SAD",
    "N_IMAGE_STATUSES",
    "N_SEEN",
    "N_STATES",
    "REASON_LOW_TEXTURE",
    "REASON_LR_INCONSISTENT",
    "REASON_NOT_UNIQUE",
    "REASON_OUT_OF_IMAGE",
    "REASON_VALID",
    "CameraOutput",
    "MotionConfig",
    "MotionMatcher",
    "MotionResult",
    "PipelineOutput",
    "PrismProjector",
    "RayCaster",
    "StereoConfig",
    "StereoMatcher",
    "StereoPairResult",
    "StereoResult",
    "VisionError",
    "VisualPipeline",
    "default_status_thresholds",
    "pair_state_id",
    "pair_statuses",
    "simd_available",
    "status_table",
]

def simd_available() -> bool: ...
def status_table() -> list[tuple[int | None, int | None, int | None, int | None]]:
    """The 38 image statuses in index order: (appearance, position, disparity, lost side)."""

def default_status_thresholds() -> dict[str, float]:
    """The native pipeline's default cut points, by the names of ``StatusConfig``'s fields."""

def pair_state_id(left: int, right: int) -> int: ...
def pair_statuses(state_id: int) -> tuple[int, int]: ...

@final
class StereoConfig:
    """Stereo settings; defaults are the paper's (docs/matching.md lists them)."""

    coarse_cols: int
    coarse_rows: int
    coarse_block: int
    coarse_search_w: int
    coarse_search_h: int
    fine_cols: int
    fine_rows: int
    fine_block: int
    fine_search_w: int
    fine_search_h: int
    min_texture: float
    uniqueness: float
    uniqueness_span: str
    reject_cut_edge: bool
    low_texture_uniqueness: float
    lr_tolerance: int
    lr_rule: str
    max_dy_from_median: float
    rematch: bool
    subpixel: bool
    subpixel_fit: str
    prefilter: str
    prefilter_cap: int
    parallel: bool
    kernel: str
    def __new__(
        cls,
        *,
        coarse_cols: int = ...,
        coarse_rows: int = ...,
        coarse_block: int = ...,
        coarse_search_w: int = ...,
        coarse_search_h: int = ...,
        fine_cols: int = ...,
        fine_rows: int = ...,
        fine_block: int = ...,
        fine_search_w: int = ...,
        fine_search_h: int = ...,
        min_texture: float = ...,
        uniqueness: float = ...,
        uniqueness_span: str = ...,
        reject_cut_edge: bool = ...,
        low_texture_uniqueness: float = ...,
        lr_tolerance: int = ...,
        lr_rule: str = ...,
        max_dy_from_median: float = ...,
        rematch: bool = ...,
        subpixel: bool = ...,
        subpixel_fit: str = ...,
        prefilter: str = ...,
        prefilter_cap: int = ...,
        parallel: bool = ...,
        kernel: str = ...,
    ) -> Self: ...
    @staticmethod
    def pipeline_default() -> StereoConfig:
        """The visual pipeline's named default (the paper's sizes, coarse search 96):
        ``VisualPipeline(stereo=None)`` uses exactly this; ``StereoConfig()`` is the paper's."""
    def __eq__(self, other: object, /) -> bool: ...

@final
class MotionConfig:
    """Motion settings; defaults are the paper's (docs/matching.md lists them)."""

    cols: int
    rows: int
    block: int
    search_w: int
    search_h: int
    min_texture: float
    uniqueness: float
    parallel: bool
    kernel: str
    def __new__(
        cls,
        *,
        cols: int = ...,
        rows: int = ...,
        block: int = ...,
        search_w: int = ...,
        search_h: int = ...,
        min_texture: float = ...,
        uniqueness: float = ...,
        parallel: bool = ...,
        kernel: str = ...,
    ) -> Self: ...
    def __eq__(self, other: object, /) -> bool: ...

@final
class StereoResult:
    @property
    def reference(self) -> Literal["left", "right"]: ...
    @property
    def coarse(self) -> StereoResult | None: ...
    @property
    def disparity(self) -> NDArray[np.float32]: ...
    @property
    def dx(self) -> NDArray[np.int32]: ...
    @property
    def dy(self) -> NDArray[np.int32]: ...
    @property
    def dx_subpixel(self) -> NDArray[np.float32]: ...
    @property
    def min_sad(self) -> NDArray[np.uint32]: ...
    @property
    def second_sad(self) -> NDArray[np.uint32]: ...
    @property
    def texture(self) -> NDArray[np.float32]: ...
    @property
    def reason(self) -> NDArray[np.uint8]: ...
    @property
    def valid(self) -> NDArray[np.bool_]: ...
    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def geometry(self) -> tuple[int, int, int]: ...

@final
class StereoPairResult:
    @property
    def left(self) -> StereoResult: ...
    @property
    def right(self) -> StereoResult: ...

@final
class MotionResult:
    @property
    def dx(self) -> NDArray[np.int32]: ...
    @property
    def dy(self) -> NDArray[np.int32]: ...
    @property
    def min_sad(self) -> NDArray[np.uint32]: ...
    @property
    def second_sad(self) -> NDArray[np.uint32]: ...
    @property
    def texture(self) -> NDArray[np.float32]: ...
    @property
    def reason(self) -> NDArray[np.uint8]: ...
    @property
    def valid(self) -> NDArray[np.bool_]: ...
    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def geometry(self) -> tuple[int, int, int]: ...

@final
class StereoMatcher:
    def __new__(cls, config: StereoConfig | None = None) -> Self: ...
    @property
    def config(self) -> StereoConfig: ...
    @property
    def kernel(self) -> Literal["scalar", "simd"]: ...
    def match(
        self,
        left: NDArray[np.uint8],
        right: NDArray[np.uint8],
        reference: Literal["left", "right"] = ...,
        coarse_left: NDArray[np.uint8] | None = None,
        coarse_right: NDArray[np.uint8] | None = None,
    ) -> StereoResult: ...
    def match_both(
        self,
        left: NDArray[np.uint8],
        right: NDArray[np.uint8],
        coarse_left: NDArray[np.uint8] | None = None,
        coarse_right: NDArray[np.uint8] | None = None,
    ) -> StereoPairResult: ...

@final
class MotionMatcher:
    def __new__(cls, config: MotionConfig | None = None) -> Self: ...
    @property
    def config(self) -> MotionConfig: ...
    def match(
        self,
        prev: NDArray[np.uint8],
        curr: NDArray[np.uint8],
        predicted: NDArray[np.floating] | None = None,
    ) -> MotionResult: ...

_Box = tuple[float, float, float, float]

@final
class VisualPipeline:
    """Stereo both ways, motion per camera, segmentation, tracking, occlusion and state.

    ``stereo=None`` is :meth:`StereoConfig.pipeline_default`; a config given is used as it is.
    """

    def __new__(
        cls,
        stereo: StereoConfig | None = None,
        motion: MotionConfig | None = None,
        *,
        left_max: float = ...,
        right_min: float = ...,
        far_max_px: float = ...,
        near_min_px: float = ...,
        position_band: float = ...,
        no_occlusion_min_visible: float = ...,
        complete_max_visible: float = ...,
        stereo_sad_ratio: float = ...,
        motion_sad_ratio: float = ...,
        max_occluded_frames: int = ...,
        depth_gate_px: float = ...,
        max_global_shift_px: int = ...,
        image_width: int = ...,
        image_height: int = ...,
        rig: tuple[float, float, float, float, float, float] | None = None,
    ) -> Self: ...
    def reset(
        self,
        left: _Box | None = None,
        right: _Box | None = None,
        *,
        left_disparity_px: float | None = None,
        right_disparity_px: float | None = None,
    ) -> None: ...
    @property
    def frame(self) -> int: ...
    def step(
        self,
        left: NDArray[np.uint8],
        right: NDArray[np.uint8],
        ego_shift_px: float | None = None,
        ego_step_m: tuple[float, float] | None = None,
    ) -> PipelineOutput: ...

@final
class PipelineOutput:
    @property
    def frame(self) -> int: ...
    @property
    def state_id(self) -> int | None: ...
    @property
    def times_ms(self) -> dict[str, float]: ...
    @property
    def left(self) -> CameraOutput: ...
    @property
    def right(self) -> CameraOutput: ...

@final
class CameraOutput:
    @property
    def stereo(self) -> StereoResult: ...
    @property
    def motion(self) -> MotionResult | None: ...
    @property
    def global_shift_px(self) -> int: ...
    @property
    def disparity(self) -> NDArray[np.float32]: ...
    @property
    def labels(self) -> NDArray[np.int32]: ...
    @property
    def target_cells(self) -> NDArray[np.bool_]: ...
    @property
    def judgement(self) -> NDArray[np.uint8]: ...
    @property
    def target_box(self) -> _Box | None: ...
    @property
    def predicted_box(self) -> _Box | None: ...
    @property
    def predicted_mean(self) -> tuple[float, float, float] | None: ...
    @property
    def cluster_means(self) -> NDArray[np.float64]: ...
    @property
    def cluster_counts(self) -> NDArray[np.uint64]: ...
    @property
    def target_clusters(self) -> list[int]: ...
    @property
    def neighbours(self) -> list[int]: ...
    @property
    def code_length(self) -> float: ...
    @property
    def track_state(
        self,
    ) -> Literal["unselected", "visible", "occluded", "lost-left", "lost-right"]: ...
    @property
    def split_merged(self) -> tuple[bool, bool]: ...
    @property
    def status_index(self) -> int | None: ...
    @property
    def visible_fraction(self) -> float | None: ...
    @property
    def occluder_reach_px(self) -> tuple[float, float] | None: ...
    @property
    def position_fraction(self) -> float | None: ...
    @property
    def disparity_px(self) -> float | None: ...

_F32 = NDArray[np.float32]

@final
class RayCaster:
    """The simulator's ray-casting loops (crate ``sketch_render``) for one layout's prisms."""

    def __new__(
        cls,
        normals: _F32,
        starts: _F32,
        tangents: _F32,
        perim0: _F32,
        heights: _F32,
        inv_texel_h: _F32,
        ncols: NDArray[np.int64],
        level_dist: NDArray[np.float64],
        obj_stride: int,
        level_stride: int,
        mount_height: float,
    ) -> Self: ...
    def cast(
        self,
        num: _F32,
        cams: _F32,
        dx: _F32,
        dy: _F32,
        lo: int,
        n_az: int,
        az: NDArray[np.intp],
        k: _F32,
        s_floor: _F32,
        base_ids: NDArray[np.uint8],
        col_lo: NDArray[np.intp],
        col_hi: NDArray[np.intp],
        row_k_min: _F32,
        row_k_max: _F32,
    ) -> tuple[_F32, NDArray[np.uint8], _F32]: ...
    def render(
        self,
        num: _F32,
        cams: _F32,
        dx: _F32,
        dy: _F32,
        az: NDArray[np.intp],
        k: _F32,
        s_floor: _F32,
        base_ids: NDArray[np.uint8],
        col_lo: NDArray[np.intp],
        col_hi: NDArray[np.intp],
        row_k_min: _F32,
        row_k_max: _F32,
        image: _F32,
        tex: _F32,
        tex_h: int,
        tex_w: int,
        inv_texel: float,
        gain: tuple[float, float],
        offset: tuple[float, float],
        noise_sigma: float,
        noise: _F32,
        inv_h: _F32,
    ) -> tuple[_F32, NDArray[np.uint8], _F32, NDArray[np.uint8]]: ...

@final
class PrismProjector:
    """The image columns a vertical prism spans in each camera (crate ``sketch_render``)."""

    def __new__(
        cls,
        focal: float,
        principal_points: tuple[tuple[float, float], tuple[float, float]],
        width: float,
        height: float,
        tilt: float,
        mount_height: float,
        near: float,
    ) -> Self: ...
    def columns(
        self,
        camera: int,
        corners: NDArray[np.float64],
        prism_height: float,
        origin: tuple[float, float],
        forward: tuple[float, float],
    ) -> tuple[float, float] | None:
        """First and last column (continuous px) of the prism's in-image part; None unseen."""
