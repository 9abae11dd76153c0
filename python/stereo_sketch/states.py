"""The state space of paper §4.2, defined once: per-image target status and stereo-pair ids.

Per image the target is either *seen*, as a triplet

- appearance: no occlusion, left side occluded, right side occluded, completely occluded (4);
- position of its centre: left, centre or right third of the image (3);
- disparity: far, middle or near (3);

that is 4 × 3 × 3 = 36 statuses, or *lost*, into the left or into the right (2): 38 statuses per
image. A completely occluded target still has a position and a disparity (the tracker carries
them by prediction; the oracle takes them from the unoccluded projection).

A state is the pair (left image status, right image status): 38 × 38 = 1444 ids,
``id = 38 * left.index + right.index``. The observation space is this full product so that an id
never changes meaning.

**How this relates to the paper's 1327.** The paper reports 1327 states without listing which of
the 1444 combinations it dropped (117 of them). Geometry rules out these 73: with parallel
cameras a point at left-image column ``u`` lies at right-image column ``u - d`` with ``d > 0``,
and the left camera sits to the left of the right one, so a target lost into the left of the
left image is lost into the left of the right image too, and one lost into the right of the
right image is lost into the right of the left image. That forbids (left: lost-left, right:
anything else), 37 pairs, and (left: anything else, right: lost-right), 37 pairs, one pair
counted twice: 1444 − 73 = 1371 consistent states (:func:`is_consistent`). The remaining 44 of
the paper's exclusions are not recoverable from the text; since the per-image statuses are
estimated independently by the vision, we keep every combination in the observation space and
simply never visit the inconsistent ones in simulation.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from stereo_sketch import _native


class Appearance(IntEnum):
    """How much of the target is hidden, and on which side (paper: NO, LO, RO, CO)."""

    NO_OCCLUSION = 0
    LEFT_OCCLUDED = 1
    RIGHT_OCCLUDED = 2
    COMPLETELY_OCCLUDED = 3

    @property
    def short(self) -> str:
        """Two-letter name as in the paper's Table 2."""
        return ("NO", "LO", "RO", "CO")[self.value]


class Position(IntEnum):
    """Which third of the image width holds the target's centre."""

    LEFT = 0
    CENTRE = 1
    RIGHT = 2

    @property
    def short(self) -> str:
        """One-letter name as in the paper's Table 2."""
        return "LCR"[self.value]


class Disparity(IntEnum):
    """Distance class of the target, from its stereo disparity."""

    FAR = 0
    MIDDLE = 1
    NEAR = 2

    @property
    def short(self) -> str:
        """One-letter name as in the paper's Table 2 (M for middle/medium)."""
        return "FMN"[self.value]


class Side(IntEnum):
    """The side a lost target left the view to."""

    LEFT = 0
    RIGHT = 1


# The encoding is defined once, in the native core (crates/sketch_vision/src/status.rs); this
# module reads it, so the vision pipeline's state ids and these can never disagree.
N_SEEN: int = _native.N_SEEN
"""Seen statuses per image: 36."""
N_IMAGE_STATUSES: int = _native.N_IMAGE_STATUSES
"""Statuses per image: 38."""
N_STATES: int = _native.N_STATES
"""Stereo-pair states: 1444 (see the module text for the paper's 1327)."""

_STATUS_TABLE: tuple[tuple[int | None, int | None, int | None, int | None], ...] = tuple(
    _native.status_table()
)
"""Per image status index: (appearance, position, disparity, lost side), from the native core."""
_STATUS_INDEX = {row: i for i, row in enumerate(_STATUS_TABLE)}


@dataclass(frozen=True, slots=True)
class ImageStatus:
    """One image's target status: seen with (appearance, position, disparity), or lost to a side.

    Build one with :meth:`seen` or :meth:`lost_into`; exactly one of the two forms is set.
    """

    appearance: Appearance | None = None
    position: Position | None = None
    disparity: Disparity | None = None
    lost: Side | None = None

    def __post_init__(self) -> None:
        triplet = (self.appearance, self.position, self.disparity)
        if self.lost is None and None in triplet:
            raise ValueError("a seen status needs appearance, position and disparity")
        if self.lost is not None and triplet != (None, None, None):
            raise ValueError("a lost status has no appearance, position or disparity")

    @classmethod
    def seen(cls, appearance: Appearance, position: Position, disparity: Disparity) -> ImageStatus:
        """The status of a target in view (possibly completely occluded)."""
        return cls(appearance=appearance, position=position, disparity=disparity)

    @classmethod
    def lost_into(cls, side: Side) -> ImageStatus:
        """The status of a target outside the view, on ``side``."""
        return cls(lost=side)

    @property
    def index(self) -> int:
        """0..35 for seen statuses (appearance-major), 36 lost-left, 37 lost-right."""

        def code(v: IntEnum | None) -> int | None:
            return None if v is None else int(v)

        key = (code(self.appearance), code(self.position), code(self.disparity), code(self.lost))
        return _STATUS_INDEX[key]

    @classmethod
    def from_index(cls, index: int) -> ImageStatus:
        """The inverse of :attr:`index`; one shared instance per index (statuses are frozen):
        the vision's statuses are looked up twice per env step."""
        if not 0 <= index < N_IMAGE_STATUSES:
            raise ValueError(
                f"image status index must be in 0..{N_IMAGE_STATUSES - 1}, got {index}"
            )
        if cls is not ImageStatus:
            return cls._build(index)
        status = _BY_INDEX.get(index)
        if status is None:
            status = _BY_INDEX[index] = cls._build(index)
        return status

    @classmethod
    def _build(cls, index: int) -> ImageStatus:
        """A new status for a checked index."""
        appearance, position, disparity, lost = _STATUS_TABLE[index]
        if lost is not None:
            return cls.lost_into(Side(lost))
        assert appearance is not None and position is not None and disparity is not None
        return cls.seen(Appearance(appearance), Position(position), Disparity(disparity))

    @property
    def short(self) -> str:
        """A compact name such as ``(NO,C,M)`` (the paper's notation) or ``LOST-L``."""
        if self.lost is not None:
            return "LOST-" + "LR"[int(self.lost)]
        assert self.appearance is not None and self.position is not None
        assert self.disparity is not None
        return f"({self.appearance.short},{self.position.short},{self.disparity.short})"


_BY_INDEX: dict[int, ImageStatus] = {}
"""The statuses :meth:`ImageStatus.from_index` has built, by index."""


@dataclass(frozen=True, slots=True)
class StereoState:
    """The pair of image statuses that the learner sees as one discrete state."""

    left: ImageStatus
    right: ImageStatus

    @property
    def id(self) -> int:
        """``38 * left.index + right.index``, in 0..1443."""
        return _native.pair_state_id(self.left.index, self.right.index)

    @classmethod
    def from_id(cls, state_id: int) -> StereoState:
        """The inverse of :attr:`id`."""
        if not 0 <= state_id < N_STATES:
            raise ValueError(f"state id must be in 0..{N_STATES - 1}, got {state_id}")
        left, right = _native.pair_statuses(state_id)
        return cls(ImageStatus.from_index(left), ImageStatus.from_index(right))

    @property
    def short(self) -> str:
        """``left right`` in the paper's notation, e.g. ``(NO,R,N) (NO,L,N)``."""
        return f"{self.left.short} {self.right.short}"


GOAL_STATE = StereoState(
    left=ImageStatus.seen(Appearance.NO_OCCLUSION, Position.RIGHT, Disparity.NEAR),
    right=ImageStatus.seen(Appearance.NO_OCCLUSION, Position.LEFT, Disparity.NEAR),
)
"""Table 1: left image no occlusion, right, near; right image no occlusion, left, near."""
GOAL_ID = GOAL_STATE.id


def is_consistent(state: StereoState) -> bool:
    """False for the 73 pairs that parallel stereo geometry forbids (see the module text)."""
    lost_left = ImageStatus.lost_into(Side.LEFT)
    lost_right = ImageStatus.lost_into(Side.RIGHT)
    if state.left == lost_left and state.right != lost_left:
        return False
    return not (state.right == lost_right and state.left != lost_right)


def consistent_state_ids() -> list[int]:
    """The ids of all 1371 consistent states, ascending."""
    return [i for i in range(N_STATES) if is_consistent(StereoState.from_id(i))]
