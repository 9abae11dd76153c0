"""Argument types for the subcommands' counts and durations.

``type=int`` takes ``--count -1`` (``evaluate`` then ran 9 layouts: ``list[:-1]``) and
``type=float`` takes ``nan`` and ``inf``; these types reject such values while the command line
is parsed, so argparse prints the flag, the value and the reason, and exits with status 2 before
any work.
"""

from __future__ import annotations

import argparse
import math


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (a count of episodes, layouts, steps ...)."""
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer (>= 1), got {value}")
    return value


def non_negative_int(text: str) -> int:
    """An integer >= 0 (a count where 0 skips the work, or a length where 0 means none)."""
    value = _int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {value}")
    return value


def finite_float(text: str) -> float:
    """Any finite number (not nan, not inf); the config it goes to checks its range."""
    return _finite(text)


def positive_float(text: str) -> float:
    """A finite number > 0 (a time box in minutes, a distance ...)."""
    value = _finite(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def add_cycle_repeats(parser: argparse.ArgumentParser) -> None:
    """``--cycle-repeats N``: how a policy file is played (``learn/cycle_breaker.py``); None, the
    default, leaves the file's own (``train --cycle-repeats``)."""
    parser.add_argument(
        "--cycle-repeats",
        type=non_negative_int,
        default=None,
        metavar="N",
        help="play the policy leaving a cycle of holds that has run N times (0: the plain "
        "greedy policy); default: the policy file's own (train --cycle-repeats)",
    )
