"""Type checks of a config dataclass's fields against their annotations, with named errors.

Without them a wrong type fails far from where it was given, in words that name nothing:
``QConfig(alpha="x")`` raised "'<' not supported between instances of 'float' and 'str'", and
``StatusConfig(left_max=None)`` the same from its range check. Every config of the simulator and
the learner calls :func:`check_types` first in its ``__post_init__``, so a wrong value raises a
``ValueError`` that names the class, the field, what it must be and what it got; the range checks
that follow can then compare numbers safely.

What the annotations allow: ``float`` a finite real number (an ``int`` too; not ``bool``, NaN or
inf), ``int`` an integer (not ``bool``), ``bool``, ``str``, ``X | None``, ``tuple[X, X]`` and
``tuple[X, ...]``, ``Literal[...]``, and a dataclass by its type. Other annotations are not
checked here.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import types
import typing
from typing import Any, Literal, Union, get_args, get_origin

import numpy as np


@functools.cache
def _hints(cls: Any) -> dict[str, Any]:
    """The resolved annotations of a class (once per class)."""
    return typing.get_type_hints(cls)


def _describe(hint: Any) -> str:
    """The annotation in words, for the message."""
    origin, args = get_origin(hint), get_args(hint)
    if origin in (Union, types.UnionType):
        return " or ".join(_describe(a) for a in args)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a tuple of {_describe(args[0])}"
        return f"a tuple of {len(args)} ({', '.join(_describe(a) for a in args)})"
    return {
        float: "a finite number",
        int: "an integer",
        bool: "True or False",
        str: "a string",
        type(None): "None",
    }.get(hint, f"a {getattr(hint, '__name__', hint)}")


def _fits(value: Any, hint: Any) -> bool:
    """Whether ``value`` is of the annotated type (True for annotations not checked here)."""
    origin, args = get_origin(hint), get_args(hint)
    if origin in (Union, types.UnionType):
        return any(_fits(value, a) for a in args)
    if origin is Literal:
        return value in args
    if origin is tuple:
        if not isinstance(value, tuple):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_fits(v, args[0]) for v in value)
        return len(value) == len(args) and all(
            _fits(v, a) for v, a in zip(value, args, strict=True)
        )
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool | np.bool_)
    if hint is int:
        return isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)
    if hint is float:
        return (
            isinstance(value, numbers.Real)
            and not isinstance(value, bool | np.bool_)
            and math.isfinite(value)
        )
    if hint is str:
        return isinstance(value, str)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return isinstance(value, hint)
    return True


def check_types(config: Any) -> None:
    """Raise ``ValueError("Class.field must be ..., got ...")`` for the first field of the
    dataclass instance ``config`` whose value does not fit its annotation."""
    cls: Any = type(config)
    hints = _hints(cls)
    for f in dataclasses.fields(config):
        hint = hints.get(f.name)
        value = getattr(config, f.name)
        if hint is not None and not _fits(value, hint):
            raise ValueError(f"{cls.__name__}.{f.name} must be {_describe(hint)}, got {value!r}")
