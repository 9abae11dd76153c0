"""A policy file through the robot runtime on the simulator, against ``evaluate``.

    .venv/bin/python experiments/runtime_on_simulator.py --policy runs/targets5/train/policy.npz \
        [--count 10] [--scenario paper]

Each held-out layout runs once through :class:`~stereo_sketch.robot.loop.ControlLoop` with the
simulator as camera and base (:class:`~stereo_sketch.robot.sim_link.SimulatorLink`) and the
ground-truth states as perception, unpaced, at the simulator's control period; and once
through the learner's evaluation env. Printed: how each ended in both. The two agree when the
runtime holds and re-decides actions as training did (the hold cap, the memory's context).
"""

from __future__ import annotations

import argparse
import sys

from stereo_sketch.commands.common import load_policy, policy_env, policy_env_config
from stereo_sketch.experiments.evaluation import heldout_layouts, run_episode
from stereo_sketch.results import recorded
from stereo_sketch.robot.bases import SpeedMap
from stereo_sketch.robot.config import LoopSettings, SpeedSettings
from stereo_sketch.robot.loop import ControlLoop
from stereo_sketch.robot.perception import TargetSelection
from stereo_sketch.robot.policy import PolicyFilePolicy
from stereo_sketch.robot.sim_link import SimulatorLink


def main(argv: list[str] | None = None) -> int:
    """Prints one line per layout and the agreement."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--policy", required=True)
    p.add_argument("--count", type=int, default=10)
    p.add_argument("--scenario", default="paper")
    args = p.parse_args(argv)
    file = load_policy(args.policy)
    env = policy_env(file, args.scenario, "oracle")
    task = policy_env_config(file)  # the runtime's simulator: the policy's position band
    agree = goals = 0
    layouts = heldout_layouts(args.scenario, args.count)
    for i, layout in enumerate(layouts):
        link = SimulatorLink(args.scenario, layout=layout, config=task)
        settings = LoopSettings(
            rate_hz=1.0 / link.period, late_periods=10, max_hold_s=0, max_steps=500
        )
        loop = ControlLoop(
            link.source,
            link.oracle,
            PolicyFilePolicy(file),
            link.base,
            SpeedMap(SpeedSettings()),
            settings,
            TargetSelection(),
            pace=False,
            watchdog=False,
        )
        runtime = "goal" if loop.run().reason == "goal" else "no goal"
        r = run_episode(env, file.player(), layout, seed=i)
        evaluated = "goal" if r.success else "no goal"
        agree += runtime == evaluated
        goals += runtime == "goal"
        print(f"{layout.name}: runtime {runtime}, evaluate {evaluated}", flush=True)
    print(f"runtime goals {goals} of {len(layouts)}; agrees with evaluate on {agree}")
    return 0


if __name__ == "__main__":
    sys.exit(recorded("runtime_on_simulator", main))
