"""The native pipeline and the simulator's oracle cut their measurements at the same points."""

from __future__ import annotations

from dataclasses import asdict, fields

from stereo_sketch import _native
from stereo_sketch.status_config import StatusConfig


def test_the_native_defaults_are_the_python_status_config() -> None:
    native = _native.default_status_thresholds()
    python = asdict(StatusConfig())
    assert set(native) == {f.name for f in fields(StatusConfig)}
    # Exact: both sides write the same decimal literals, so the doubles are equal.
    assert native == python
