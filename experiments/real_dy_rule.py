"""The dy rule's table alone (``real_stereo.dy_rule_table``), without the rest of the bench:

.venv/bin/python experiments/real_dy_rule.py [--rendered 48]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from real_data import DEFAULT_CACHE, real_pairs, rendered_pairs, truths_of
from real_stereo import dy_rule_table


def main(argv: list[str] | None = None) -> int:
    """Prints the dy rule's table on the real views and, with ``--rendered N``, N rendered pairs."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="where views are cached")
    parser.add_argument("--rendered", type=int, default=0, help="also N rendered pairs")
    args = parser.parse_args(argv)
    real = [(p, truths_of(p)) for p in real_pairs(args.cache)]
    for line in dy_rule_table(real, "the real views", (0, 2)):
        print(line, flush=True)
    if args.rendered > 0:
        rendered = [(p, truths_of(p, tr)) for p, tr in rendered_pairs(args.rendered)]
        for line in dy_rule_table(rendered, f"{args.rendered} rendered pairs", (0,)):
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
