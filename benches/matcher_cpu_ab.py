"""The stereo matcher's CPU time per call, this tree against another commit's, in turns.

    git archive BASE python | tar -x -C /tmp/base          # the baseline's Python package ...
    cp BUILT_NATIVE_SO /tmp/base/python/stereo_sketch/_native.abi3.so   # ... and its module
    nice -n 10 .venv/bin/python benches/matcher_cpu_ab.py --baseline /tmp/base/python
        [--calls 300] [--rounds 7]

Criterion times wall clock, which on a machine shared by more jobs than cores measures the
waits as well (its rounds spread by up to 2× under a load of 10 on 2 cores). This times CPU
(``time.process_time``) over ``--calls`` calls of ``match_both`` and ``match`` on the real
fixture (``tests/data/motorcycle_256x240.npz``) with ``StereoConfig()`` and with the
pipeline's default, each round in a fresh interpreter per tree, the trees in turn (baseline,
this tree, baseline, ...). Rows: median CPU ms per call over the rounds, and the ratio.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

from stereo_sketch.results import recorded

HERE = Path(__file__).resolve().parent
OURS = HERE.parent / "python"
FIXTURE = HERE.parent / "tests" / "data" / "motorcycle_256x240.npz"

CHILD = """
import io, json, sys, time
sys.path.insert(0, {tree!r})
import numpy as np
from PIL import Image
import stereo_sketch as ss
assert ss.__file__.startswith({tree!r}), ss.__file__
with np.load({fixture!r}) as z:
    left, right = (
        np.ascontiguousarray(np.asarray(Image.open(io.BytesIO(z[k].tobytes())).convert("L")))
        for k in ("left_png", "right_png")
    )
out = {{}}
for cname, cfg in (("StereoConfig()", ss.StereoConfig()),
                   ("pipeline_default()", ss.StereoConfig.pipeline_default())):
    m = ss.StereoMatcher(cfg)
    for name, call in (("match_both", lambda: m.match_both(left, right)),
                       ("match", lambda: m.match(left, right))):
        for _ in range(10):
            call()
        t0 = time.process_time()
        for _ in range({calls}):
            call()
        out[name + ", " + cname] = (time.process_time() - t0) / {calls} * 1e3
print(json.dumps(out))
"""


def measure(tree: Path, calls: int) -> dict[str, float]:
    """One fresh interpreter on ``tree``: CPU ms per call of each case."""
    code = CHILD.format(tree=str(tree), fixture=str(FIXTURE), calls=calls)
    done = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    out: dict[str, float] = json.loads(done.stdout)
    return out


def main(argv: list[str] | None = None) -> int:
    """Prints the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True, help="the baseline's python/")
    parser.add_argument("--calls", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args(argv)
    runs: dict[str, list[dict[str, float]]] = {"base": [], "new": []}
    for _ in range(args.rounds):
        runs["base"].append(measure(args.baseline.resolve(), args.calls))
        runs["new"].append(measure(OURS, args.calls))
    print(f"CPU ms per call, median of {args.rounds} rounds of {args.calls} calls")
    print(f"{'case':<32} {'base':>8} {'new':>8} {'new/base':>9}")
    for case in runs["base"][0]:
        b = statistics.median(r[case] for r in runs["base"])
        n = statistics.median(r[case] for r in runs["new"])
        print(f"{case:<32} {b:>8.3f} {n:>8.3f} {n / b:>9.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(recorded("matcher_cpu_ab", main))
