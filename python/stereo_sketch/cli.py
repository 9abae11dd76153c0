"""The ``stereo-sketch`` console script: one subcommand per job."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from stereo_sketch import demo, matcher_demo
from stereo_sketch.commands import episode, evaluate, finetune, train
from stereo_sketch.robot import run_command
from stereo_sketch.sim import snapshot


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="stereo-sketch",
        description="Stereo-vision target reaching with occlusion detection (Nakamura & Asada).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo.register(sub)
    matcher_demo.register(sub)
    snapshot.register(sub)
    train.register(sub)
    evaluate.register(sub)
    finetune.register(sub)
    episode.register(sub)
    run_command.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status: int = args.run(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return status


if __name__ == "__main__":
    sys.exit(main())
