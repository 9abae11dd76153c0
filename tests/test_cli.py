"""The console script as a new user meets it (issue 16): every ``--help``, the first imports in a
fresh interpreter, counts that must be positive, output paths checked before any work, a run
that ``train`` must not overwrite, and every error as one line with a non-zero exit."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from stereo_sketch.cli import build_parser, main, one_line, run_guarded
from stereo_sketch.learn.policy_file import PolicyFile, stereo_state_space, write_policy
from stereo_sketch.learn.qlearner import QLearner
from stereo_sketch.paths import OutputPathError, output_file, output_folder
from stereo_sketch.states import N_STATES
from tests.hand_policies import write_stereo_policy

ROOT = Path(__file__).resolve().parent.parent


def python_path() -> str:
    """The caller's PYTHONPATH and the repository root (for ``tests``)."""
    return os.pathsep.join(p for p in (os.environ.get("PYTHONPATH"), str(ROOT)) if p)


def subcommands() -> list[str]:
    """The subcommand names, read from the parser (a new subcommand is tested unasked)."""
    parser = build_parser()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return sorted(action.choices)
    raise AssertionError("no subcommands")


def fresh(code: str) -> subprocess.CompletedProcess[str]:
    """``code`` in a new interpreter (nothing imported before it), from a neutral folder."""
    return subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT / "tests",
        env={**os.environ, "PYTHONPATH": python_path()},
    )


def error_line(capsys: pytest.CaptureFixture[str]) -> str:
    """The one line a failed command printed on stderr."""
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.fixture()
def policy_path(tmp_path: Path) -> Path:
    return write_stereo_policy(tmp_path / "policy.npz", QLearner(N_STATES, 9), 10)


# ---------------------------------------------------------------------------------- --help


def test_the_top_level_help_lists_every_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    assert "usage: stereo-sketch" in text
    for name in subcommands():
        assert name in text


@pytest.mark.parametrize("name", subcommands())
def test_every_subcommands_help(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        main([name, "--help"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: stereo-sketch {name}")
    assert "--help" in text


def test_the_console_script_help_in_a_fresh_interpreter() -> None:
    done = fresh("import sys; from stereo_sketch.cli import main; sys.exit(main(['--help']))")
    assert done.returncode == 0, done.stderr
    assert "evaluate" in done.stdout and "95% intervals" in done.stdout


# ---------------------------------------------------------------------- first imports


def test_readme_import_of_make_pipeline_in_a_fresh_interpreter() -> None:
    done = fresh(
        "import sys\n"
        "from stereo_sketch.vision import make_pipeline\n"
        "make_pipeline()\n"
        "print('pymunk' in sys.modules)\n"
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False"  # the vision needs the rig, not the physics


def test_import_stereo_sketch_registers_the_env_without_loading_the_simulator() -> None:
    done = fresh(
        "import sys\n"
        "import stereo_sketch, gymnasium\n"
        "print('pymunk' in sys.modules, 'stereo_sketch.sim.env' in sys.modules)\n"
        "env = gymnasium.make('StereoSketch-v0', scenario='open')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(type(env.unwrapped).__name__, env.observation_space.contains(obs))\n"
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "False", "StereoSketchEnv", "True"]


def test_the_sim_package_names_load_on_first_use() -> None:
    import stereo_sketch.sim as sim

    assert sim.ENV_ID == "StereoSketch-v0"
    assert sim.World.__module__ == "stereo_sketch.sim.world"
    assert "StereoSketchEnv" in dir(sim)
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        _ = sim.Nope


# -------------------------------------------------------------------- counts and numbers


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["evaluate", "--baseline", "random", "--count", "-1"], "--count"),
        (["evaluate", "--baseline", "random", "--count", "0"], "--count"),
        (["train", "--episodes", "-5"], "--episodes"),
        (["train", "--steps", "0"], "--steps"),
        (["train", "--memory-episodes", "-1"], "--memory-episodes"),
        (["train", "--max-minutes", "nan"], "--max-minutes"),
        (["train", "--alpha", "inf"], "--alpha"),
        (["finetune", "--policy", "p", "--out", "o", "--episodes", "0"], "--episodes"),
        (["run", "--policy", "p", "--config", "c", "--max-steps", "-1"], "--max-steps"),
        (["demo", "--minutes", "-1"], "--minutes"),
        (["demo", "--count", "x"], "--count"),
    ],
)
def test_nonsense_counts_are_refused_by_the_parser(
    argv: list[str], flag: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    line = error_line(capsys)
    assert f"argument {flag}" in line and line.startswith(f"stereo-sketch {argv[0]}: ")


# --------------------------------------------------------------------------- output paths


def test_output_path_checks_name_the_argument(tmp_path: Path) -> None:
    folder, file = tmp_path / "d", tmp_path / "f"
    folder.mkdir()
    file.write_text("x")
    assert output_file(tmp_path / "new" / "deeper" / "a.json", "--json") is not None
    assert output_folder(tmp_path / "new" / "deeper", "--out") is not None
    assert output_file(None, "--json") is None
    with pytest.raises(OutputPathError, match=r"^--json .*: is a folder, expected a file"):
        output_file(folder, "--json")
    with pytest.raises(OutputPathError, match=r"^--out .*: is a file, expected a folder"):
        output_folder(file, "--out")
    with pytest.raises(OutputPathError, match=r"^--json .*f is a file, not a folder"):
        output_file(file / "sub" / "a.json", "--json")
    with pytest.raises(OutputPathError, match=r"^--out: an empty path"):
        output_folder("", "--out")


def never(name: str) -> Any:
    """A stand-in for the work a command must not start."""

    def fail(*_args: Any, **_kwargs: Any) -> Any:
        raise AssertionError(f"{name} ran before the output paths were checked")

    return fail


def test_evaluate_checks_json_before_evaluating(
    policy_path: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import stereo_sketch.commands.evaluate as evaluate

    monkeypatch.setattr(evaluate, "heldout_layouts", never("evaluate"))
    args = ["evaluate", "--policy", str(policy_path), "--count", "1", "--json", str(tmp_path)]
    assert main(args) == 2
    assert error_line(capsys) == f"stereo-sketch evaluate: --json {tmp_path}: is a folder, " + (
        "expected a file"
    )


@pytest.mark.parametrize("flag", ["--snapshots", "--rerun", "--json", "--json-under-a-file"])
def test_episode_checks_its_outputs_before_the_episode(
    flag: str,
    policy_path: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import stereo_sketch.commands.episode as episode

    monkeypatch.setattr(episode, "play", never("the episode"))
    file = tmp_path / "file.txt"
    file.write_text("x")
    wrong = {
        "--snapshots": ("--snapshots", file),
        "--rerun": ("--rerun", tmp_path),
        "--json": ("--json", tmp_path),
        "--json-under-a-file": ("--json", file / "out.json"),
    }[flag]
    assert main(["episode", "--policy", str(policy_path), wrong[0], str(wrong[1])]) == 2
    line = error_line(capsys)
    assert line.startswith(f"stereo-sketch episode: {wrong[0]} {wrong[1]}: "), line


def test_train_and_finetune_and_demo_check_out_before_any_work(
    policy_path: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import stereo_sketch.commands.demo as demo
    import stereo_sketch.commands.finetune as finetune
    import stereo_sketch.commands.train as train

    monkeypatch.setattr(train, "make_env", never("training"))
    monkeypatch.setattr(finetune, "policy_env", never("fine-tuning"))
    monkeypatch.setattr(demo, "_subcommand", never("the demo"))
    file = tmp_path / "file.txt"
    file.write_text("x")
    for argv in (
        ["train", "--quiet", "--out", str(file)],
        ["finetune", "--policy", str(policy_path), "--quiet", "--out", str(file)],
        ["demo", "--out", str(file)],
    ):
        assert main(argv) == 2
        assert error_line(capsys) == f"stereo-sketch {argv[0]}: --out {file}: is a file, " + (
            "expected a folder"
        )


@pytest.mark.parametrize("flag", ["--log", "--record", "--rerun"])
def test_run_checks_log_and_record_before_opening_anything(
    flag: str,
    policy_path: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import stereo_sketch.commands.run as run_command

    monkeypatch.setattr(run_command, "execute", never("the run"))
    config = tmp_path / "robot.toml"
    config.write_text('[camera]\nkind = "simulator"\n')
    file = tmp_path / "file.txt"
    file.write_text("x")
    wrong = {"--log": tmp_path, "--record": file, "--rerun": tmp_path}[flag]
    argv = ["run", "--policy", str(policy_path), "--config", str(config), flag, str(wrong)]
    assert main([*argv, "--dry-run"]) == 2
    assert error_line(capsys).startswith(f"stereo-sketch run: {flag} {wrong}: is a ")


def test_run_names_the_config_key_of_a_bad_log_path(
    policy_path: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import stereo_sketch.commands.run as run_command

    monkeypatch.setattr(run_command, "execute", never("the run"))
    config = tmp_path / "robot.toml"
    config.write_text(f'[camera]\nkind = "simulator"\n[log]\njsonl = "{tmp_path}"\n')
    assert main(["run", "--policy", str(policy_path), "--config", str(config)]) == 2
    assert error_line(capsys).startswith(f"stereo-sketch run: [log] jsonl {tmp_path}: is a")


# ------------------------------------------------------------------- train's --out


TINY = ["--episodes", "3", "--memory-episodes", "0", "--no-curriculum", "--quiet"]
TINY += ["--max-repeats", "5"]


@pytest.mark.slow
def test_train_refuses_an_out_holding_a_run_unless_resume_or_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["train", *TINY, "--out", str(out)]) == 0
    capsys.readouterr()
    first = (out / "policy.npz").read_bytes()
    assert main(["train", *TINY, "--seed", "1", "--out", str(out)]) == 2
    line = error_line(capsys)
    assert line.startswith(f"stereo-sketch train: --out {out}: already holds a run")
    assert "--resume" in line and "--force" in line
    assert (out / "policy.npz").read_bytes() == first  # not touched
    # --force replaces it: the old run's files go first, so none is left beside the new ones.
    (out / "fig4_0.png").write_bytes(b"old")
    assert main(["train", *TINY, "--seed", "1", "--out", str(out), "--force"]) == 0
    assert (out / "policy.npz").read_bytes() != first
    assert not (out / "fig4_0.png").exists()
    # Other files in the folder are the user's, not the run's.
    (out / "notes.txt").write_text("mine")
    assert main(["train", *TINY, "--seed", "2", "--out", str(out), "--force"]) == 0
    assert (out / "notes.txt").read_text() == "mine"
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        main(["train", *TINY, "--out", str(out), "--force", "--resume"])
    assert stop.value.code == 2
    assert "not allowed with argument" in error_line(capsys)


def test_train_into_a_folder_without_a_run_is_allowed(tmp_path: Path) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["train", *TINY, "--out", str(out)]) == 0
    assert (out / "policy.npz").exists() and (out / "notes.txt").read_text() == "mine"


# --------------------------------------------------------------- errors are one line


def test_one_line_joins_a_multi_line_message() -> None:
    assert one_line(ValueError("first\n  second\n\n")) == "first; second"
    assert one_line(KeyError()) == "KeyError"


def _namespace(run: Any) -> argparse.Namespace:
    return argparse.Namespace(command="x", run=run)


def test_run_guarded_maps_errors_to_one_line_and_a_status(
    capsys: pytest.CaptureFixture[str],
) -> None:
    def bad_value(_args: argparse.Namespace) -> int:
        raise ValueError("a bad value\nover two lines")

    def refused(_args: argparse.Namespace) -> int:
        raise PermissionError(13, "Permission denied", "/x")

    def interrupted(_args: argparse.Namespace) -> int:
        raise KeyboardInterrupt

    assert run_guarded(_namespace(bad_value)) == 2
    assert error_line(capsys) == "stereo-sketch x: a bad value; over two lines"
    assert run_guarded(_namespace(refused)) == 1
    assert error_line(capsys) == "stereo-sketch x: [Errno 13] Permission denied: '/x'"
    assert run_guarded(_namespace(interrupted)) == 130
    assert error_line(capsys) == "stereo-sketch x: interrupted"


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate"],
        ["evaluate", "--policy", "/no/such/policy.npz"],
        ["episode", "--policy", "/no/such/policy.npz"],
        ["finetune", "--policy", "/no/such/policy.npz", "--out", "{tmp}/o", "--quiet"],
        ["train", "--quiet", "--out", "{tmp}/none", "--resume"],
        ["sim-snapshot", "--heldout", "nope", "--out", "{tmp}/s.png"],
    ],
)
def test_command_errors_are_one_line_and_a_non_zero_exit(
    argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert status != 0
    assert error_line(capsys).startswith(f"stereo-sketch {argv[0]}: ")


# ------------------------------------------------- crafted policy files, through every command


def crafted(tmp_path: Path, kind: str) -> Path:
    """A policy file with valid checksums and one thing this program cannot use."""
    n_actions = 4 if kind == "four-actions" else 9
    learner = QLearner(N_STATES, n_actions)
    config: dict[str, Any] = {"max_repeats": 10}
    if kind == "nan":
        learner.q[:] = float("nan")
    if kind == "max-repeats-string":
        config["max_repeats"] = "10"
    policy = PolicyFile.from_learner(
        learner, state_space=stereo_state_space(), config=config, checkpoint=False
    )
    if kind == "visits-shape":
        policy.visits = policy.visits[:-1]
    return write_policy(tmp_path / f"{kind}.npz", policy)


KINDS = ["nan", "four-actions", "visits-shape", "max-repeats-string"]


@pytest.mark.parametrize("kind", KINDS)
def test_crafted_policy_files_stop_evaluate_episode_and_run(
    kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = crafted(tmp_path, kind)
    config = tmp_path / "robot.toml"
    config.write_text('[camera]\nkind = "simulator"\n')
    for argv in (
        ["evaluate", "--policy", str(path), "--count", "1"],
        ["episode", "--policy", str(path)],
        ["run", "--policy", str(path), "--config", str(config), "--dry-run", "--max-steps", "2"],
    ):
        assert main(argv) == 2, argv
        line = error_line(capsys)
        assert line.startswith(f"stereo-sketch {argv[0]}: ") and str(path) in line, line


# ------------------------------------------------------------------- the one atomic write


def test_write_atomic_replaces_whole_files_and_cleans_up_after_an_error(tmp_path: Path) -> None:
    from stereo_sketch.paths import write_atomic, write_bytes_atomic, write_text_atomic

    target = tmp_path / "deep" / "out.bin"
    write_bytes_atomic(target, b"old", durable=True)
    assert target.read_bytes() == b"old" and (target.stat().st_mode & 0o777) == 0o644

    def half_then_fail(fh: Any) -> None:
        fh.write(b"half")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        write_atomic(target, half_then_fail)
    assert target.read_bytes() == b"old"  # the reader never sees half a file
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.bin"]  # no temporary left
    write_text_atomic(target, "ünï\n")
    assert target.read_text(encoding="utf-8") == "ünï\n"
