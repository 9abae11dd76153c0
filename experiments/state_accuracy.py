"""How often the vision's per-image status agrees with the simulator's oracle.

    .venv/bin/python experiments/state_accuracy.py [--episodes 60] [--steps 40] [--seed 0 [1 2 ...]]
        [--json out.json] [--dump-disagreements DIR] [--dump-limit 20] [--stereo FIELD=VALUE ...]

Episodes are drawn across the scenario levels (open, paper, cluttered in turn) and driven by a
scripted policy that mixes steering towards the target (from the true pose) with random
primitives held for a few steps, so that the frames cover approach, turning, partial and full
occlusion and losing the target. Every frame of both cameras is compared: agreement per
attribute (appearance, position, disparity; on frames where both sides see the target), lost-side
agreement, and the whole per-image status, with confusion matrices. Targets (issue 4): position
and disparity >= 95 %, appearance >= 85 %, whole status >= 80 %.

Several seeds run ``--episodes`` each (episode ``ep`` of seed ``s`` resets with seed
``s * 100000 + ep``) and the figures pool them; each seed's own figures are printed too.

``--stereo FIELD=VALUE`` sets a field of the pipeline's stereo config (from
``StereoConfig.pipeline_default()``; ``--stereo prefilter=xsobel uniqueness_span=dx``), to
measure a matching rule on the pipeline.

``--dump-disagreements DIR`` writes a PNG with the overlays (stereo_sketch.viz) of each frame
where vision and oracle disagree, up to ``--dump-limit``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stereo_sketch import StereoConfig
from stereo_sketch.actions import N_ACTIONS
from stereo_sketch.results import recorded
from stereo_sketch.sim.env import StereoSketchEnv
from stereo_sketch.states import Appearance, Disparity, ImageStatus, Position
from stereo_sketch.vision import make_pipeline

LEVELS = ("open", "paper", "cluttered")


def steer(env: StereoSketchEnv, rng: np.random.Generator) -> int:
    """Turn towards the target and drive on, from the true pose (the scripted part)."""
    pose, target = env.pose, env.layout.target
    tx = float(np.mean([v[0] for v in target.vertices]))
    ty = float(np.mean([v[1] for v in target.vertices]))
    bearing = math.atan2(ty - pose.y, tx - pose.x) - pose.theta
    bearing = math.atan2(math.sin(bearing), math.cos(bearing))
    if bearing > 0.25:
        return 3 * 2 + 0  # left back, right forward: turn left
    if bearing < -0.25:
        return 3 * 0 + 2
    return 0 if rng.random() < 0.8 else int(rng.integers(N_ACTIONS))


@dataclass
class Tally:
    """Counts of agreement and the confusion matrices."""

    frames: int = 0
    whole: int = 0
    both_seen: int = 0
    appearance: int = 0
    position: int = 0
    disparity: int = 0
    lost_both: int = 0
    lost_side: int = 0
    seen_vs_lost: int = 0
    conf_app: np.ndarray = field(default_factory=lambda: np.zeros((4, 4), np.int64))
    conf_pos: np.ndarray = field(default_factory=lambda: np.zeros((3, 3), np.int64))
    conf_disp: np.ndarray = field(default_factory=lambda: np.zeros((3, 3), np.int64))

    def add(self, truth: ImageStatus, seen: ImageStatus) -> bool:
        """Counts one image; True when the whole status agrees."""
        self.frames += 1
        same = truth == seen
        self.whole += same
        if truth.lost is None and seen.lost is None:
            assert truth.appearance is not None and seen.appearance is not None
            assert truth.position is not None and seen.position is not None
            assert truth.disparity is not None and seen.disparity is not None
            self.both_seen += 1
            self.appearance += truth.appearance == seen.appearance
            self.position += truth.position == seen.position
            self.disparity += truth.disparity == seen.disparity
            self.conf_app[truth.appearance, seen.appearance] += 1
            self.conf_pos[truth.position, seen.position] += 1
            self.conf_disp[truth.disparity, seen.disparity] += 1
        elif truth.lost is not None and seen.lost is not None:
            self.lost_both += 1
            self.lost_side += truth.lost == seen.lost
        else:
            self.seen_vs_lost += 1
        return same

    def summary(self) -> dict[str, Any]:
        """Rates (percent) and matrices (rows: oracle, columns: vision)."""

        def pct(a: int, b: int) -> float:
            return round(100.0 * a / b, 1) if b else float("nan")

        return {
            "images": self.frames,
            "whole_status_pct": pct(self.whole, self.frames),
            "both_seen_images": self.both_seen,
            "appearance_pct": pct(self.appearance, self.both_seen),
            "position_pct": pct(self.position, self.both_seen),
            "disparity_pct": pct(self.disparity, self.both_seen),
            "lost_side_pct": pct(self.lost_side, self.lost_both),
            "seen_vs_lost_disagreements": self.seen_vs_lost,
            "confusion_appearance": self.conf_app.tolist(),
            "confusion_position": self.conf_pos.tolist(),
            "confusion_disparity": self.conf_disp.tolist(),
        }


def _matrix(name: str, labels: list[str], m: list[list[int]]) -> str:
    head = f"{name:>10} " + " ".join(f"{lab:>6}" for lab in labels)
    rows = [
        f"{lab:>10} " + " ".join(f"{v:6d}" for v in row) for lab, row in zip(labels, m, strict=True)
    ]
    return "\n".join([head, *rows])


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Drives the episodes of every seed and returns the pooled summary (with ``per_seed``)."""
    env = StereoSketchEnv(obs_mode="vision", images=True)
    if getattr(args, "stereo", None):
        # The environment builds its pipeline with the default stereo config; swap in the asked one.
        env._pipeline = make_pipeline(
            env.config.status, stereo_config(args.stereo), camera=env.config.camera
        )
    tally = Tally()
    per_seed: dict[int, Tally] = {}
    dumped = 0
    times: list[float] = []
    start = time.perf_counter()
    for seed in args.seed:
        rng = np.random.default_rng(seed)
        own = per_seed.setdefault(seed, Tally())
        for ep in range(args.episodes):
            level = LEVELS[ep % len(LEVELS)]
            _, info = env.reset(seed=seed * 100_000 + ep, options={"scenario": level})
            held, action = 0, 0
            for _ in range(args.steps):
                truth, seen = info["state"], info["vision_state"]
                times.append(info["vision"].times_ms["total"])
                for name in ("left", "right"):
                    ok = tally.add(getattr(truth, name), getattr(seen, name))
                    own.add(getattr(truth, name), getattr(seen, name))
                    if not ok and args.dump_disagreements and dumped < args.dump_limit:
                        from stereo_sketch.viz import save_overlay_png

                        frame = info["frame"]
                        stem = f"s{seed}_ep{ep:03d}_t{info['steps']:03d}_{name}.png"
                        caption = f"{name} image: oracle {getattr(truth, name).short}, vision "
                        caption += f"{getattr(seen, name).short} ({level} layout, seed {seed}, "
                        caption += f"step {info['steps']})"
                        save_overlay_png(
                            Path(args.dump_disagreements) / stem,
                            frame.left.image,
                            frame.right.image,
                            info["vision"],
                            caption,
                        )
                        dumped += 1
                if held <= 0:
                    if rng.random() < 0.6:
                        action, held = steer(env, rng), 1
                    else:
                        action, held = int(rng.integers(N_ACTIONS)), int(rng.integers(1, 6))
                held -= 1
                _, _, terminated, truncated, info = env.step(action)
                if terminated or truncated:
                    break
    result = tally.summary()
    result["episodes"] = args.episodes * len(args.seed)
    result["seeds"] = list(args.seed)
    result["per_seed"] = {str(k): v.summary() for k, v in per_seed.items()}
    result["seconds"] = round(time.perf_counter() - start, 1)
    result["pipeline_ms_median"] = round(float(np.median(times)), 3)
    return result


def stereo_config(fields: list[str]) -> StereoConfig:
    """The pipeline's default stereo config with ``FIELD=VALUE`` items set (ints, floats,
    ``true``/``false`` and names as they read); a bad field or value is a clear error."""
    cfg = StereoConfig.pipeline_default()
    for item in fields:
        name, sep, text = item.partition("=")
        if not sep:
            raise SystemExit(f"--stereo: expected FIELD=VALUE, got {item!r}")
        value: Any = text
        if text.lower() in ("true", "false"):
            value = text.lower() == "true"
        else:
            for kind in (int, float):
                try:
                    value = kind(text)
                    break
                except ValueError:
                    pass
        try:
            setattr(cfg, name, value)
        except (AttributeError, ValueError) as e:
            raise SystemExit(f"--stereo {item}: {e}") from e
    return cfg


def main(argv: list[str] | None = None) -> int:
    """Prints the agreement table; writes JSON when asked."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--episodes", type=int, default=60)
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--seed", type=int, nargs="+", default=[0])
    p.add_argument("--json", type=Path)
    p.add_argument("--dump-disagreements", type=Path)
    p.add_argument("--dump-limit", type=int, default=20)
    p.add_argument("--stereo", nargs="+", default=[], metavar="FIELD=VALUE")
    args = p.parse_args(argv)
    r = run(args)
    print(
        f"{r['episodes']} episodes, {r['images']} images ({r['images'] // 2} frame pairs), "
        f"{r['seconds']} s, pipeline median {r['pipeline_ms_median']} ms"
    )
    for key in (
        "whole_status_pct",
        "appearance_pct",
        "position_pct",
        "disparity_pct",
        "lost_side_pct",
        "seen_vs_lost_disagreements",
        "both_seen_images",
    ):
        print(f"  {key:>28}: {r[key]}")
    if len(r["per_seed"]) > 1:
        for seed, own in r["per_seed"].items():
            print(
                f"  seed {seed}: {own['images']} images, whole {own['whole_status_pct']}, "
                f"appearance {own['appearance_pct']}, position {own['position_pct']}, "
                f"disparity {own['disparity_pct']}, lost side {own['lost_side_pct']}"
            )
    print(_matrix("appearance", [a.short for a in Appearance], r["confusion_appearance"]))
    print(_matrix("position", [a.short for a in Position], r["confusion_position"]))
    print(_matrix("disparity", [a.short for a in Disparity], r["confusion_disparity"]))
    if args.json:
        args.json.write_text(json.dumps(r, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(recorded("state_accuracy", main))
