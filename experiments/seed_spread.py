"""Do two ways of training learn as well as each other? Their policies on the same held-out layouts.

    .venv/bin/python experiments/seed_spread.py --group "one core" A0.npz A1.npz ... \\
        --group "two actors" B0.npz B1.npz ... [--count 500] [--workers 2] [--json FILE] \\
        [--cache DIR] [--obs-mode oracle] [--cycle-repeats N]

Evaluates every policy file (played as ``evaluate`` plays it, or with ``--cycle-repeats N``;
oracle mode by default) on the first ``--count`` held-out
layouts from their own starts and from the easy starts, and prints each policy's success and
collision rates, each group's mean, sample deviation, minimum and maximum, and every later group
against the first: the difference of the means with an exact permutation p-value (every way of
splitting the pooled seeds into groups of these sizes), and how many of its policies lie within
the first group's spread.

Why a large count: one policy's success on 100 layouts has a binomial deviation of about 3.5
points, as large as the seeds' own spread, so on 100 layouts "within the spread" mostly
compares evaluation noise; on 500 layouts it is 1.6 points and what remains is the spread of
the training runs. The layouts past the packaged ones continue the held-out stream (never used
in training), and every episode is seeded, so the same files give the same table.
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import itertools
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from stereo_sketch.commands.args import add_cycle_repeats
from stereo_sketch.commands.common import load_policy
from stereo_sketch.commands.evaluate import evaluate_policy
from stereo_sketch.experiments.evaluation import easy_starts, heldout_layouts
from stereo_sketch.experiments.sweep_table import spread
from stereo_sketch.learn.policy_file import PolicyFileError
from stereo_sketch.paths import OutputPathError, output_file, write_text_atomic
from stereo_sketch.sim.layout import Layout

#: The figures of a policy, in table order: own-start and easy-start success, and their mean.
FIGURES = ("own", "easy", "both")
#: The fields of :class:`PolicyFigures` that ``--cache`` keeps, in order.
CACHED = ("own", "own_collisions", "easy", "easy_collisions", "both")


@dataclass(frozen=True, slots=True)
class PolicyFigures:
    """One policy's rates on the layouts (``both``: own and easy starts pooled)."""

    group: str
    path: str
    own: float
    own_collisions: float
    easy: float
    easy_collisions: float
    both: float


def permutation_p(first: Sequence[float], second: Sequence[float]) -> float:
    """Two-sided exact permutation p-value of the difference of the means: the share of all
    splits of the pooled values into groups of these sizes whose difference is at least as
    large (in absolute value) as the observed one. Exact and assumption-free for six seeds a
    side (924 splits); refuses groups too large to enumerate."""
    pooled = [*first, *second]
    n, k = len(pooled), len(first)
    if k == 0 or k == n:
        raise ValueError("both groups need at least one value")
    if math.comb(n, k) > 200_000:
        raise ValueError(f"{math.comb(n, k)} splits are too many to enumerate")
    total = math.fsum(pooled)

    def diff(chosen: Sequence[float]) -> float:
        s = math.fsum(chosen)
        return abs(s / k - (total - s) / (n - k))

    observed = diff(first)
    splits = list(itertools.combinations(pooled, k))
    # A tolerance, so that a split equal to the observed one up to rounding counts.
    hits = sum(1 for c in splits if diff(c) >= observed - 1e-12)
    return hits / len(splits)


def within(values: Sequence[float], reference: Sequence[float]) -> int:
    """How many ``values`` lie within the reference's [min, max]."""
    lo, hi = min(reference), max(reference)
    return sum(1 for v in values if lo <= v <= hi)


def measure(
    group: str,
    path: str,
    count: int,
    workers: int,
    obs_mode: str,
    cache: Path | None = None,
    cycle_repeats: int | None = None,
) -> PolicyFigures:
    """One policy on the first ``count`` held-out layouts, own and easy starts.

    With ``cache``, the figures are kept in that folder under the policy file's SHA-256, the
    count and the mode, and taken from there on a later run (the episodes are seeded, so they
    would come out the same on the same code; empty the folder when the simulator changes)."""
    if cache is None:
        return _measure(group, path, count, workers, obs_mode, cycle_repeats)
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
    played = "" if cycle_repeats is None else f"_cycles{cycle_repeats}"
    kept = cache / f"{digest}_{count}_{obs_mode}{played}.json"
    if kept.is_file():
        figures = json.loads(kept.read_text())
        return PolicyFigures(group, path, *(figures[f] for f in CACHED))
    measured = _measure(group, path, count, workers, obs_mode, cycle_repeats)
    cache.mkdir(parents=True, exist_ok=True)
    kept.write_text(json.dumps({f: getattr(measured, f) for f in CACHED}) + "\n")
    return measured


@functools.cache
def layouts_of(count: int) -> tuple[list[Layout], list[Layout]]:
    """The first ``count`` held-out layouts and their easy starts, made once for every policy
    (500 of them take about 5 CPU s)."""
    layouts = heldout_layouts("paper", count)
    return layouts, easy_starts(layouts)


def _measure(
    group: str, path: str, count: int, workers: int, obs_mode: str, cycle_repeats: int | None
) -> PolicyFigures:
    layouts, easy_layouts = layouts_of(count)
    own, _, _ = evaluate_policy(path, layouts, "paper", obs_mode, 0, workers, cycle_repeats)
    easy, _, _ = evaluate_policy(path, easy_layouts, "paper", obs_mode, 0, workers, cycle_repeats)
    o, e = own.success.value, easy.success.value
    return PolicyFigures(
        group,
        path,
        o,
        own.collision.value,
        e,
        easy.collision.value,
        (o + e) / 2,
    )


def report(rows: Sequence[PolicyFigures], groups: Sequence[str]) -> tuple[str, dict[str, object]]:
    """The printed table and its JSON: per policy, per group, and each group against the first."""
    lines = ["| group | policy | own: success / collisions | easy: success / collisions | both |"]
    lines.append("|---|---|---|---|---|")
    for r in rows:
        lines.append(
            f"| {r.group} | {r.path} | {r.own:.3f} / {r.own_collisions:.3f} | "
            f"{r.easy:.3f} / {r.easy_collisions:.3f} | {r.both:.3f} |"
        )
    by = {g: [r for r in rows if r.group == g] for g in groups}
    summary: dict[str, dict[str, object]] = {}
    lines += ["", "| group | figure | mean | std | min | max |", "|---|---|---|---|---|---|"]
    for g in groups:
        summary[g] = {}
        for f in FIGURES:
            s = spread([getattr(r, f) for r in by[g]])
            summary[g][f] = s
            cells = " | ".join(f"{s[k]:.3f}" for k in ("mean", "std", "min", "max"))
            lines.append(f"| {g} | {f} | {cells} |")
    compare: dict[str, dict[str, object]] = {}
    first = groups[0]
    lines += [
        "",
        f"| against {first} | figure | difference of means | permutation p | within its spread |",
    ]
    lines.append("|---|---|---|---|---|")
    for g in groups[1:]:
        compare[g] = {}
        for f in FIGURES:
            a = [getattr(r, f) for r in by[first]]
            b = [getattr(r, f) for r in by[g]]
            d = math.fsum(b) / len(b) - math.fsum(a) / len(a)
            p = permutation_p(a, b)
            w = within(b, a)
            compare[g][f] = {"difference": d, "p": p, "within": w, "of": len(b)}
            lines.append(f"| {g} | {f} | {d:+.3f} | {p:.3f} | {w} of {len(b)} |")
    data: dict[str, object] = {
        "policies": [asdict(r) for r in rows],
        "groups": summary,
        "against_first": compare,
    }
    return "\n".join(lines), data


def parse_groups(argv: Sequence[str]) -> tuple[argparse.Namespace, list[tuple[str, list[str]]]]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--group",
        nargs="+",
        action="append",
        required=True,
        metavar=("NAME", "POLICY"),
        help="a group's name, then its policy files (give --group two or more times)",
    )
    p.add_argument("--count", type=int, default=500, help="held-out layouts (own and easy)")
    p.add_argument("--workers", type=int, default=1, help="processes running episodes")
    p.add_argument("--obs-mode", choices=("oracle", "vision"), default="oracle")
    p.add_argument("--json", help="also write the figures here")
    p.add_argument("--cache", help="keep each policy's figures in this folder and reuse them")
    add_cycle_repeats(p)
    args = p.parse_args(argv)
    groups = [(g[0], list(g[1:])) for g in args.group]
    if len(groups) < 2 or any(len(files) == 0 for _, files in groups):
        p.error("give --group NAME POLICY... at least twice, each with a policy file")
    if len({name for name, _ in groups}) != len(groups):
        p.error("the groups need different names")
    if args.count < 1 or args.workers < 1:
        p.error("--count and --workers must be >= 1")
    return args, groups


def main(argv: Sequence[str] | None = None) -> int:
    args, groups = parse_groups(sys.argv[1:] if argv is None else argv)
    try:  # bad input stops here, before hours of episodes
        json_path = output_file(args.json, "--json")
        for _, files in groups:
            for f in files:
                load_policy(f)
    except (PolicyFileError, OutputPathError, OSError) as e:
        print(f"seed_spread: {e}", file=sys.stderr)
        return 2
    cache = Path(args.cache) if args.cache else None
    rows = [
        measure(name, f, args.count, args.workers, args.obs_mode, cache, args.cycle_repeats)
        for name, files in groups
        for f in files
    ]
    text, data = report(rows, [name for name, _ in groups])
    print(text)
    if json_path is not None:
        meta = {"count": args.count, "obs_mode": args.obs_mode}
        write_text_atomic(json_path, json.dumps({**meta, **data}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
