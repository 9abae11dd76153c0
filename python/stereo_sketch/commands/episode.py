"""``stereo-sketch episode``: one episode of a policy, printed as the paper's Table 2.

Each row is a *state step* (one held action): its number with the range of primitive steps it
took in brackets, the left and right image statuses it started from, and the left and right
wheel commands. ``--snapshots DIR`` writes the env's picture at the start of every state step
(rows marked ``*``, as the paper marks the steps shown in its Fig. 7).

Recording is pluggable: anything with the :class:`Recorder` methods can watch the episode (the
rerun recording of the visualisation issue plugs in here); :class:`SnapshotRecorder` is one.
"""

from __future__ import annotations

import argparse
import io
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from PIL import Image

from stereo_sketch.actions import wheels_of
from stereo_sketch.commands.args import add_cycle_repeats
from stereo_sketch.commands.common import describe, load_policy, policy_env
from stereo_sketch.experiments.evaluation import easy_starts, heldout_layouts, run_episode
from stereo_sketch.paths import output_file, output_folder, write_text_atomic
from stereo_sketch.sim.layout import Layout
from stereo_sketch.sim.scenarios import SCENARIOS, generate, load_heldout
from stereo_sketch.states import StereoState
from stereo_sketch.viz import RerunLogger


@dataclass(frozen=True, slots=True)
class StateStep:
    """One row of Table 2."""

    step: int
    first_primitive: int
    last_primitive: int
    left: str
    right: str
    left_wheel: str
    right_wheel: str
    marked: bool = False

    def row(self) -> str:
        """The row in the paper's layout."""
        span = (
            f"{self.first_primitive}"
            if self.first_primitive == self.last_primitive
            else f"{self.first_primitive}-{self.last_primitive}"
        )
        name = f"{self.step}{'*' if self.marked else ''}({span})"
        return f"{name:<14}{self.left:<12}{self.right:<12}{self.left_wheel:<3}{self.right_wheel}"


class Recorder(Protocol):
    """Watches an episode: the env's picture and status at the start of every state step."""

    def on_step(self, step: StateStep, env: Any) -> bool:
        """Record; True when this step was recorded (it is then marked in the table)."""
        ...

    def close(self) -> None:
        """Flush and finish."""
        ...


class SnapshotRecorder:
    """Writes ``step_NNN.png`` (the env's ``rgb_array`` picture) before every state step."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        directory.mkdir(parents=True, exist_ok=True)

    def on_step(self, step: StateStep, env: Any) -> bool:
        """Save the picture of the state this step starts from."""
        frame = env.render()
        if frame is None:
            return False
        buf = io.BytesIO()
        Image.fromarray(np.asarray(frame)).save(buf, format="PNG")
        (self.directory / f"step_{step.step:03d}.png").write_bytes(buf.getvalue())
        return True

    def close(self) -> None:
        """Nothing to flush."""


class RerunRecorder:
    """Logs what the robot sees at every state step to a rerun recording (vision mode).

    Both camera images, the disparity grid, the regions, the target and hidden cells and the
    motion vectors (:class:`stereo_sketch.viz.RerunLogger`); in oracle mode, which has no
    vision, the env's picture (top view and both images) instead.
    """

    def __init__(self, path: Path) -> None:
        self.logger = RerunLogger(path)

    def on_step(self, step: StateStep, env: Any) -> bool:
        """Log the frame this state step starts from."""
        base = env.unwrapped
        frame, vision = base.last_frame, base.last_vision
        if frame is not None and vision is not None:
            self.logger.log(step.step, frame.left.image, frame.right.image, vision)
            return True
        picture = env.render()
        if picture is None:
            return False
        self.logger.log_picture(step.step, np.asarray(picture))
        return True

    def close(self) -> None:
        """Finish the file."""
        self.logger.close()


def table2(steps: list[StateStep]) -> str:
    """The header and rows of Table 2."""
    head = f"{'state step':<14}{'left':<12}{'right':<12}{'L':<3}R"
    return "\n".join([head, *(s.row() for s in steps)])


def play(
    policy_path: str | Path,
    layout: Layout,
    obs_mode: str = "oracle",
    recorder: Recorder | None = None,
    seed: int = 0,
    cycle_repeats: int | None = None,
) -> tuple[list[StateStep], dict[str, Any]]:
    """Run one greedy episode (the env reset with ``seed``: its sensor noise), played as
    ``evaluate`` plays it (``cycle_repeats``; None: the file's); the Table 2 rows and the
    episode's result."""
    policy = load_policy(policy_path)
    player = policy.player(cycle_repeats)
    render_mode = "rgb_array" if recorder is not None else None
    env = policy_env(
        policy, layout.scenario if layout.scenario in SCENARIOS else "paper", obs_mode, render_mode
    )
    steps: list[StateStep] = []
    primitive = [0]
    marked = [False]
    before: list[StereoState] = []

    def policy_fn(obs: int) -> int:
        if not before:  # the first state: the augmented id's plain state
            plain = policy.memory.base(obs) if policy.memory is not None else obs
            before.append(StereoState.from_id(plain))
        if recorder is not None:
            probe = StateStep(len(steps) + 1, primitive[0] + 1, primitive[0] + 1, "", "", "", "")
            marked[0] = recorder.on_step(probe, env)
        return player(obs)

    def on_step(_obs: int, action: int, info: dict[str, Any]) -> None:
        state = before[-1]
        lw, rw = wheels_of(action)
        n = int(info.get("primitives", 1))
        steps.append(
            StateStep(
                step=len(steps) + 1,
                first_primitive=primitive[0] + 1,
                last_primitive=primitive[0] + n,
                left=state.left.short,
                right=state.right.short,
                left_wheel=lw.letter,
                right_wheel=rw.letter,
                marked=marked[0],
            )
        )
        primitive[0] += n
        # What the policy saw: the vision's state in vision mode, the true one in oracle mode.
        before.append(info.get("vision_state", info["state"]))

    result = run_episode(env, policy_fn, layout, seed=seed, on_step=on_step)
    if recorder is not None:
        recorder.close()
    return steps, {**asdict(result), "policy": describe(policy)}


def outcome_name(result: dict[str, Any]) -> str:
    """How an episode ended; in vision mode it can stop where the vision, not the truth, says
    goal."""
    if result["success"]:
        return "goal"
    if result["collision"]:
        return "collision"
    if result["truncated"]:
        return "truncated"
    return "stopped where the vision said goal (not the true goal)"


def layout_from_args(args: argparse.Namespace) -> Layout:
    """The layout the arguments name: a held-out one (maybe with an easy start) or a drawn one."""
    if args.easy_start and not args.heldout:
        raise ValueError("--easy-start needs --heldout")
    if args.heldout:
        named = {lay.name: lay for lay in load_heldout()}
        if args.heldout not in named or args.easy_start:
            # A start's move depends on the layouts before it (one stream), as in evaluate.
            extended = heldout_layouts(args.scenario, 100)
            if args.easy_start:
                extended = easy_starts(extended)
            by_name = {lay.name: lay for lay in extended}
            if args.heldout not in by_name:
                raise ValueError(f"no held-out layout named {args.heldout!r}")
            return by_name[args.heldout]
        return named[args.heldout]
    return generate(args.scenario, np.random.default_rng(args.seed))


def reset_seed(args: argparse.Namespace, layout: Layout) -> int:
    """``--reset-seed``, or what ``evaluate --seed 0`` resets this held-out layout's episode
    with (its index: episode ``i`` gets ``seed + i``), so the episode is the evaluated one;
    0 for a drawn layout."""
    if args.reset_seed is not None:
        return int(args.reset_seed)
    if not args.heldout:
        return 0
    names = [lay.name for lay in heldout_layouts(args.scenario, 100)]
    return names.index(layout.name) if layout.name in names else 0


def run(args: argparse.Namespace) -> int:
    """The ``episode`` subcommand."""
    # Every output is checked before the episode runs, not when it is written.
    snapshots = output_folder(args.snapshots, "--snapshots")
    rerun = output_file(args.rerun, "--rerun")
    json_path = output_file(args.json, "--json")
    load_policy(args.policy)  # a bad file stops here, before a recorder makes its output
    layout = layout_from_args(args)
    recorder: Recorder | None = None
    if snapshots is not None:
        recorder = SnapshotRecorder(snapshots)
    elif rerun is not None:
        recorder = RerunRecorder(rerun)
    steps, result = play(
        args.policy,
        layout,
        args.obs_mode,
        recorder,
        reset_seed(args, layout),
        args.cycle_repeats,
    )
    outcome = outcome_name(result)
    print(
        f"layout {layout.name or '(drawn)'}: {outcome} after {result['actions']} state steps, "
        f"{result['primitives']} primitive steps, {result['metres']:.2f} m"
    )
    print(table2(steps))
    if json_path is not None:
        write_text_atomic(
            json_path,
            json.dumps({"result": result, "steps": [asdict(s) for s in steps]}, indent=1) + "\n",
        )
    return 0


def register(subparsers: Any) -> None:
    """Adds the ``episode`` subcommand."""
    p: argparse.ArgumentParser = subparsers.add_parser(
        "episode", help="one episode of a policy, printed as the paper's Table 2"
    )
    p.add_argument("--policy", required=True, help="policy file (policy.npz)")
    p.add_argument("--scenario", choices=SCENARIOS, default="paper")
    p.add_argument("--heldout", metavar="NAME", help="a held-out layout, e.g. paper-03")
    p.add_argument(
        "--easy-start",
        action="store_true",
        help="the held-out layout with its start moved near the target (as evaluate --easy-starts)",
    )
    p.add_argument("--seed", type=int, default=0, help="draw a layout from this seed instead")
    p.add_argument("--obs-mode", choices=("oracle", "vision"), default="oracle")
    p.add_argument(
        "--reset-seed",
        type=int,
        help="the env's reset seed (sensor noise); default: the one `evaluate --seed 0` gives "
        "the held-out layout (its index), so the episode is the evaluated one",
    )
    add_cycle_repeats(p)
    shown = p.add_mutually_exclusive_group()
    shown.add_argument("--snapshots", metavar="DIR", help="write a picture per state step")
    shown.add_argument(
        "--rerun", metavar="FILE", help="write a rerun recording (.rrd) of what the robot sees"
    )
    p.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    p.set_defaults(run=run)
