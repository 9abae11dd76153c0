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

class VisionError(ValueError):
    """Bad input to the vision core: wrong dtype, shape or size, or an invalid config value."""

__all__ = [
    "NO_SAD",
    "REASON_LOW_TEXTURE",
    "REASON_LR_INCONSISTENT",
    "REASON_NOT_UNIQUE",
    "REASON_OUT_OF_IMAGE",
    "REASON_VALID",
    "MotionConfig",
    "MotionMatcher",
    "MotionResult",
    "StereoConfig",
    "StereoMatcher",
    "StereoPairResult",
    "StereoResult",
    "VisionError",
    "simd_available",
]

def simd_available() -> bool: ...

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
    lr_tolerance: int
    subpixel: bool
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
        lr_tolerance: int = ...,
        subpixel: bool = ...,
        parallel: bool = ...,
        kernel: str = ...,
    ) -> Self: ...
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
        reference: Literal["left", "right"] = "left",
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
