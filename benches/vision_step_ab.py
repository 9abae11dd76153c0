"""Vision-mode env steps/s of this tree against another commit's, side by side in one run.

    git archive BASE python | tar -x -C /tmp/base    # the baseline's Python package ...
    cp BUILT_NATIVE_SO /tmp/base/python/stereo_sketch/  # ... and its native module, built
    nice -n 10 .venv/bin/python benches/vision_step_ab.py --baseline /tmp/base/python
        [--baseline-renderer numpy] [--steps 400] [--rounds 3] [--seed 0]

Each round runs :func:`vision_step.run` (native renderer, the same seeded episodes) once on
each tree, each in a fresh interpreter whose ``stereo_sketch`` comes from that tree, in turn
(baseline, this tree, baseline, ...), so the machine's load falls on both alike. The
observations must be the same on both (the images are byte-identical, so the states are),
unless ``--allow-different-states``: against a baseline from before a change of the vision's
behaviour (a tracker or judgment fix) the same scripted actions give other states, and where
the vision ends an episode (a goal it sees) the two trees' episodes end apart; the bench then
prints the share of steps whose state differs, so the ratio is read knowing that.
Rows: env steps/s (median over the rounds, CPU time) and the mean CPU time per call of the
render pair, the pipeline step and the oracle geometry; the ratio is what to quote.

``--plain`` times only whole ``env.step`` calls through the env's public API (no per-part rows),
on layouts each tree's env draws itself from ``reset(seed=seed + episode)``, so it also runs on
trees older than this bench (the tree issue 18 was filed on, 8e3b3f3, whose scenario was the
4 x 4 m arena: the layouts differ, so its states are not compared). The images of the two
trees then differ; the steps are the same kind of work (a 256 x 240 pair rendered, the
pipeline stepped on it, the oracle's status), and the ratio is read as such.

``--baseline-renderer numpy`` runs the baseline with its numpy renderer (the reference path,
the code before the native caster), so the ratio is the whole of the vision step's speed-up:
the native caster and every cut since, against the baseline tree as it was before them.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
OURS = HERE.parent / "python"

CHILD = """
import json, sys
sys.path[:0] = [{tree!r}, {benches!r}]
import stereo_sketch, vision_step
assert stereo_sketch.__file__.startswith({tree!r}), stereo_sketch.__file__
vision_step.run({native}, 20, {seed})  # warm the caches (textures, ray tables)
s, parts, obs = vision_step.run({native}, {steps}, {seed})
means = {{k: sum(v) / len(v) for k, v in parts.items() if v}}
print(json.dumps({{"per_step": s, "parts": means, "obs": obs}}))
"""

CHILD_PLAIN = """
import json, sys, time
sys.path[:0] = [{tree!r}]
import numpy as np
import stereo_sketch
from stereo_sketch.sim.env import StereoSketchEnv
assert stereo_sketch.__file__.startswith({tree!r}), stereo_sketch.__file__
def run(steps):
    env = StereoSketchEnv(scenario="paper", obs_mode="vision")
    actions = np.random.default_rng({seed}).integers(0, 9, size=steps)
    episode = 0
    env.reset(seed={seed})
    t = time.process_time()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(int(a))
        if terminated or truncated:
            episode += 1
            env.reset(seed={seed} + episode)
    return (time.process_time() - t) / steps
run(20)  # warm the caches (textures, ray tables)
print(json.dumps({{"per_step": run({steps}), "parts": {{}}, "obs": []}}))
"""


def measure(
    tree: Path, steps: int, seed: int, native: bool = True, plain: bool = False
) -> dict[str, object]:
    """One run of ``steps`` env steps on ``tree``'s package, in a fresh interpreter, with its
    native renderer or its numpy one."""
    child = CHILD_PLAIN if plain else CHILD
    code = child.format(tree=str(tree), benches=str(HERE), steps=steps, seed=seed, native=native)
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout
    result: dict[str, object] = json.loads(out.strip().splitlines()[-1])
    return result


def main() -> None:
    """Runs both trees in turn and prints the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", type=Path, required=True, help="the baseline's python/ folder")
    ap.add_argument(
        "--baseline-renderer",
        choices=("native", "numpy"),
        default="native",
        help="the baseline's renderer (this tree always runs the native one)",
    )
    ap.add_argument("--steps", type=int, default=400, help="env steps per tree and round")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--allow-different-states",
        action="store_true",
        help="report, not refuse, states that differ (a baseline with other vision behaviour)",
    )
    ap.add_argument(
        "--plain",
        action="store_true",
        help="whole env steps on each tree's own drawn layouts (trees older than this bench)",
    )
    args = ap.parse_args()
    if args.plain and args.baseline_renderer == "numpy":
        raise SystemExit("--plain runs each tree's default renderer; leave out --baseline-renderer")
    trees = {"baseline": args.baseline.resolve(), "this tree": OURS}
    native = {"baseline": args.baseline_renderer == "native", "this tree": True}
    runs: dict[str, list[dict[str, object]]] = {name: [] for name in trees}
    for _ in range(args.rounds):
        for name, tree in trees.items():
            runs[name].append(measure(tree, args.steps, args.seed, native[name], args.plain))
        if args.plain:
            continue
        if runs["baseline"][-1]["obs"] != runs["this tree"][-1]["obs"]:
            if not args.allow_different_states:
                raise SystemExit(
                    "the two trees saw different states (--allow-different-states to "
                    "compare them anyway)"
                )
    first_base: list[int] = runs["baseline"][0]["obs"]  # type: ignore[assignment]
    first_ours: list[int] = runs["this tree"][0]["obs"]  # type: ignore[assignment]
    differing = sum(a != b for a, b in zip(first_base, first_ours, strict=True))
    kind = (
        "each tree's own layouts and renderer"
        if args.plain
        else (f"baseline renderer {args.baseline_renderer}")
    )
    print(f"vision-mode env steps, {args.steps} steps x {args.rounds} rounds (CPU time), {kind}")
    rate = {}
    for name, results in runs.items():
        per = statistics.median(float(r["per_step"]) for r in results)  # type: ignore[arg-type]
        rate[name] = 1.0 / per
        parts = {
            k: statistics.mean(float(r["parts"][k]) for r in results)  # type: ignore[index]
            for k in ("render", "pipeline", "geometry")
            if not args.plain
        }
        cells = "  ".join(f"{k} {v * 1e3:.3f} ms" for k, v in parts.items())
        print(f"  {name:<10} {rate[name]:7.1f} steps/s  {cells}")
    print(f"  ratio      {rate['this tree'] / rate['baseline']:.2f}x")
    if not args.plain:
        print(f"  states that differ: {differing} of {args.steps} steps")


if __name__ == "__main__":
    main()
