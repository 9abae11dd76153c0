"""N calls of ``match_both`` on the real fixture, for counting the matcher's instructions under
callgrind, which the machine's load does not move (timings spread 2× under a load of 10 on 2
cores):

    valgrind --tool=callgrind --callgrind-out-file=/tmp/cg.new \\
        .venv/bin/python benches/matcher_calls.py python 22 paper
    callgrind_annotate /tmp/cg.new | grep 'sketch_vision::'     # sum the Ir column

``TREE`` is the ``python/`` folder whose ``stereo_sketch`` (with its built native module) is
imported, so another commit's tree can be counted the same way (``benches/matcher_cpu_ab.py``
says how to set one up); ``CASE`` is ``paper`` (``StereoConfig()``) or ``pipeline``.
``--pair target/real-stereo/aloe_3.npz`` matches a view that ``experiments/real_stereo.py``
cached instead of the fixture (Aloe's ``top-right x0.3``: the print leaves the most cells to
the re-match there).
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import numpy as np
from PIL import Image

FIXTURE = Path(__file__).resolve().parents[1] / "tests" / "data" / "motorcycle_256x240.npz"


def main(argv: list[str] | None = None) -> int:
    """Runs the calls; prints nothing (callgrind counts)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tree", type=Path, help="the python/ folder to import stereo_sketch from")
    parser.add_argument("calls", type=int)
    parser.add_argument("case", choices=("paper", "pipeline"))
    parser.add_argument("--pair", type=Path, help="a cached view (.npz with left and right)")
    args = parser.parse_args(argv)
    tree = str(args.tree.resolve())
    sys.path.insert(0, tree)
    import stereo_sketch as ss

    if not str(ss.__file__).startswith(tree):
        raise SystemExit(f"stereo_sketch came from {ss.__file__}, not {tree}")
    if args.pair is not None:
        with np.load(args.pair) as z:
            left, right = (np.ascontiguousarray(z[k]) for k in ("left", "right"))
    else:
        with np.load(FIXTURE) as z:
            left, right = (
                np.ascontiguousarray(
                    np.asarray(Image.open(io.BytesIO(z[k].tobytes())).convert("L"))
                )
                for k in ("left_png", "right_png")
            )
    cfg = ss.StereoConfig() if args.case == "paper" else ss.StereoConfig.pipeline_default()
    m = ss.StereoMatcher(cfg)
    for _ in range(args.calls):
        m.match_both(left, right)
    return 0


if __name__ == "__main__":
    sys.exit(main())
