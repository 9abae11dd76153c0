"""Layout generation: seeded, valid (inside, apart, a path exists), the paper level hides the
target, and the packaged held-out set."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stereo_sketch.sim import scenarios
from stereo_sketch.sim.env import EnvConfig
from stereo_sketch.sim.layout import Layout, Pose, box, regular_prism, separation
from stereo_sketch.sim.planner import _run_at, _run_components, free_cells, has_path
from stereo_sketch.sim.scenarios import (
    SCENARIOS,
    HeldoutConfigError,
    ScenarioConfig,
    check_heldout_config,
    generate,
    heldout_config,
    heldout_rng,
    hides_target,
    is_valid,
    load_heldout,
    robot_footprint,
)
from stereo_sketch.sim.world import RobotConfig, WorldConfig

TARGET = regular_prism((3.5, 2.0), 0.12, 8, 1.2, 1)
ROOM = (4.0, 4.0)
"""The hand-built layouts below sit in a 4 x 4 m room with 0.1 m margins (``SMALL``)."""
SMALL = ScenarioConfig(arena=ROOM, wall_margin=0.1)


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_same_seed_same_layout(scenario: str) -> None:
    a = generate(scenario, np.random.default_rng(3))
    b = generate(scenario, np.random.default_rng(3))
    c = generate(scenario, np.random.default_rng(4))
    assert a == b
    assert a != c


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_generated_layouts_are_valid(scenario: str) -> None:
    rng = np.random.default_rng(11)
    cfg = ScenarioConfig()
    expected = {"open": 0, "paper": 1, "cluttered": 3}[scenario]
    for _ in range(8):
        layout = generate(scenario, rng)
        assert layout.scenario == scenario
        assert len(layout.obstacles) == expected
        assert is_valid(layout)
        assert all(o.height < layout.target.height for o in layout.obstacles)
        for i, a in enumerate(layout.obstacles):
            assert separation(a, layout.target) >= cfg.clearance
            for b in layout.obstacles[i + 1 :]:
                assert separation(a, b) >= cfg.clearance
        if scenario == "paper":
            assert hides_target(layout)


def test_planner_finds_a_way_round_and_none_through_a_wall() -> None:
    robot = Pose(0.6, 2.0, 0.0)
    post = box((2.0, 2.0), (0.3, 0.8), 0.0, 0.5, 2)
    assert has_path(Layout(robot, TARGET, (post,), ROOM), 0.283)
    wall = box((2.0, 2.0), (0.2, 3.9), 0.0, 0.5, 2)  # leaves 5 cm at each end
    assert not has_path(Layout(robot, TARGET, (wall,), ROOM), 0.283)
    assert not is_valid(Layout(robot, TARGET, (wall,), ROOM), SMALL)
    # In the 8 m room the same wall has 4 m of floor beyond its upper end: a way round.
    assert has_path(Layout(robot, TARGET, (wall,)), 0.283)
    gap = (box((2.0, 0.6), (0.2, 1.0), 0.0, 0.5, 2), box((2.0, 3.4), (0.2, 1.0), 0.0, 0.5, 3))
    # The gap between y = 1.1 and 2.9 takes the 0.57 m disc easily; a 1.9 m disc does not fit.
    assert has_path(Layout(robot, TARGET, gap, ROOM), 0.283)
    assert not has_path(Layout(robot, TARGET, gap, ROOM), 0.95)


def test_free_cells_block_the_inflated_shapes_and_walls() -> None:
    obstacle = (box((2.0, 2.0), (0.4, 0.4), 0.0, 0.5, 2),)
    layout = Layout(Pose(0.6, 2.0, 0.0), TARGET, obstacle, ROOM)
    free = free_cells(layout, 0.3, 0.05)
    assert free.shape == (80, 80)
    assert not free[40, 40]  # the obstacle's centre, (2.025, 2.025)
    # Cell 29 is centred at x = 1.475, 0.325 m from the face at x = 1.8; cell 30 at 0.275 m.
    assert free[40, 29] and not free[40, 30]
    assert not free[0, :].any() and not free[:, -1].any()  # within 0.3 m of the walls


def test_overlapping_or_outside_layouts_are_invalid() -> None:
    robot = Pose(0.6, 2.0, 0.0)
    on_robot = (box((0.7, 2.0), (0.3, 0.3), 0.0, 0.5, 2),)
    assert not is_valid(Layout(robot, TARGET, on_robot, ROOM), SMALL)
    on_target = (box((3.45, 2.0), (0.3, 0.3), 0.0, 0.5, 2),)
    assert not is_valid(Layout(robot, TARGET, on_target, ROOM), SMALL)
    assert not is_valid(Layout(Pose(0.1, 2.0, 0.0), TARGET, (), ROOM), SMALL)
    assert is_valid(Layout(robot, TARGET, (), ROOM), SMALL)
    # The default room wants 2 m to every wall: the robot 0.6 m from one is out.
    assert not is_valid(Layout(robot, TARGET, ()))
    shifted = Layout(Pose(2.6, 4.0, 0.0), regular_prism((5.5, 4.0), 0.12, 8, 1.2, 1))
    assert is_valid(shifted)


def test_paper_layouts_start_with_the_robot_facing_the_target_behind_an_obstacle() -> None:
    rng = np.random.default_rng(0)
    for _ in range(5):
        layout = generate("paper", rng)
        tx, ty = layout.target.centre
        bearing = math.atan2(ty - layout.robot.y, tx - layout.robot.x)
        off = (bearing - layout.robot.theta + math.pi) % (2 * math.pi) - math.pi
        assert abs(off) <= math.radians(8.0) + 1e-9
        ox, oy = layout.obstacles[0].centre
        along = (ox - layout.robot.x) * math.cos(bearing) + (oy - layout.robot.y) * math.sin(
            bearing
        )
        dist = math.hypot(tx - layout.robot.x, ty - layout.robot.y)
        assert 0.3 * dist < along < 0.7 * dist


def test_heldout_set_is_packaged_and_valid() -> None:
    layouts = load_heldout()
    assert len(layouts) == 30
    assert len({lay.name for lay in layouts}) == 30
    for scenario in SCENARIOS:
        assert len(load_heldout(scenario)) == 10
    for layout in layouts:
        assert is_valid(layout)
        if layout.scenario == "paper":
            assert hides_target(layout)


def _least_wall_gap(layout: Layout) -> float:
    w, h = layout.arena
    shapes = [robot_footprint(layout.robot, ScenarioConfig().robot), layout.target]
    a = np.vstack([p.array for p in (*shapes, *layout.obstacles)])
    return float(min(a[:, 0].min(), a[:, 1].min(), w - a[:, 0].max(), h - a[:, 1].max()))


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_no_shape_and_no_start_lies_within_2_m_of_a_wall(scenario: str) -> None:
    rng = np.random.default_rng(5)
    layouts = [generate(scenario, rng) for _ in range(25)] + load_heldout(scenario)
    for layout in layouts:
        assert layout.arena == (8.0, 8.0)
        assert _least_wall_gap(layout) >= 2.0
    # The margin is the config's: a 1 m margin lets shapes come nearer.
    loose = ScenarioConfig(wall_margin=1.0)
    gaps = [_least_wall_gap(generate(scenario, rng, loose)) for _ in range(25)]
    assert min(gaps) >= 1.0 and min(gaps) < 2.0


def test_a_room_too_small_for_the_margin_is_refused() -> None:
    with pytest.raises(ValueError, match="wall_margin"):
        ScenarioConfig(arena=(5.0, 5.0))


def test_the_heldout_file_records_its_config_and_refuses_another() -> None:
    assert heldout_config() == ScenarioConfig().to_json()
    check_heldout_config(EnvConfig().layouts, heldout_config())
    with pytest.raises(HeldoutConfigError, match=r"arena: \[8.0, 8.0\] in the file, \[4.0, 4.0\]"):
        load_heldout("paper", ScenarioConfig(arena=(4.0, 4.0), wall_margin=0.1))
    # A nested field (the env's robot, which checks the paths) counts too, named by its path.
    other = EnvConfig(world=WorldConfig(robot=RobotConfig(footprint=0.3)))
    with pytest.raises(HeldoutConfigError, match=r"robot\.footprint: 0\.4 in the file, 0\.3 here"):
        load_heldout("paper", other.layouts)
    with pytest.raises(HeldoutConfigError, match="records no scenario config"):
        check_heldout_config(ScenarioConfig(), None)


def test_a_version_1_heldout_file_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    old = {"version": 1, "seed": scenarios.HELDOUT_SEED, "layouts": []}
    monkeypatch.setattr(scenarios, "_packaged", lambda: old)
    with pytest.raises(HeldoutConfigError, match="regenerate"):
        load_heldout()


def test_heldout_stream_is_not_a_training_seed() -> None:
    # Training draws from env seeds; the held-out stream is keyed by its own root seed.
    first = generate("paper", heldout_rng("paper"))
    assert first == generate("paper", heldout_rng("paper"))
    assert first != generate("paper", np.random.default_rng(0))
    assert load_heldout("paper")[0].robot == first.robot


def test_layout_json_round_trip() -> None:
    layout = generate("cluttered", np.random.default_rng(9))
    back = Layout.from_json(layout.to_json())
    assert back == layout
    with pytest.raises(ValueError):
        generate("maze", np.random.default_rng(0))


def _bfs_labels(free: np.ndarray) -> dict[tuple[int, int], int]:
    """Reference: eight-connected flood fill, cell by cell."""
    labels: dict[tuple[int, int], int] = {}
    ny, nx = free.shape
    for sy in range(ny):
        for sx in range(nx):
            if not free[sy, sx] or (sy, sx) in labels:
                continue
            stack = [(sy, sx)]
            labels[(sy, sx)] = len(set(labels.values()))
            while stack:
                y, x = stack.pop()
                for dy in (-1, 0, 1):
                    for dx in (-1, 0, 1):
                        q = (y + dy, x + dx)
                        if 0 <= q[0] < ny and 0 <= q[1] < nx and free[q] and q not in labels:
                            labels[q] = labels[(sy, sx)]
                            stack.append(q)
    return labels


def test_run_components_match_a_cell_flood_fill() -> None:
    rng = np.random.default_rng(0)
    for _ in range(40):
        free = rng.random((14, 17)) < rng.uniform(0.3, 0.7)
        runs, label = _run_components(free)
        ref = _bfs_labels(free)
        cells = sorted(ref)
        ours = {c: label[_run_at(runs, *c)] for c in cells}
        for a in cells[::3]:
            for b in cells[::5]:
                assert (ours[a] == ours[b]) == (ref[a] == ref[b])
