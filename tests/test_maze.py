"""The maze format, the shipped `paper` maze against SPEC section 2, and the top-down picture."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim_bridge.maze import MazeError, load_maze, parse_maze
from sim_bridge.maze_checks import paper_constraints, rooms, straight_line_blocked

SMALL = """name: small
start: {x: 0.5, y: 0.5, yaw: 0.0}
targets: {A: [1.5, 0.5]}
scenarios: {1: {target: A, max_steps: 50}}
origin: [0.0, 0.0]
layout: |
  +--+--+
  |  |  |
  +  +  +
  |     |
  +--+--+
"""


@pytest.fixture(scope="module")
def paper():
    return load_maze("paper")


def _check(paper, name: str):
    (check,) = [c for c in paper_constraints(paper) if c.name == name]
    return check


def test_paper_start_pose(paper):
    assert paper.start == (0.5, 0.5, 0.0)
    assert (paper.rows, paper.cols, paper.cell_size) == (10, 10, 1.0)
    assert paper.bounds == (-5.0, 5.0, -5.0, 5.0)


def test_paper_targets_are_the_spec_cell_centres(paper):
    assert paper.targets == {"S1": (-2.5, 2.5), "S2": (-2.5, 4.5), "S3": (4.5, 4.5)}
    for name in ("S1", "S2", "S3"):
        assert _check(paper, f"{name} at a cell centre").ok


@pytest.mark.parametrize("target", ["S1", "S2", "S3"])
def test_paper_straight_line_to_each_target_crosses_a_wall(paper, target):
    assert straight_line_blocked(paper, paper.targets[target])


def test_paper_path_lengths_grow_and_s3_is_far(paper):
    lengths = [paper.path_length(t) for t in ("S1", "S2", "S3")]
    assert lengths[0] < lengths[1] < lengths[2]
    assert lengths[2] >= 14
    assert all(n > 0 for n in lengths)


def test_paper_has_three_rooms_joined_by_corridors(paper):
    assert len(rooms(paper)) >= 3
    assert _check(paper, "rooms joined by 1-cell corridors").ok


def test_every_paper_constraint_holds(paper):
    failed = [c for c in paper_constraints(paper) if not c.ok]
    assert failed == []


def test_scenarios_match_the_paper(paper):
    assert {k: (s.target, s.max_steps) for k, s in paper.scenarios.items()} == {
        1: ("S1", 500), 2: ("S2", 600), 3: ("S3", 1000)}


def test_unblocked_straight_line_is_detected():
    maze = parse_maze(SMALL)
    assert straight_line_blocked(maze, (1.2, 1.8))
    assert not straight_line_blocked(maze, (0.5, 1.4))
    assert not straight_line_blocked(maze, (1.5, 0.5))


def test_small_maze_walls_and_bfs():
    maze = parse_maze(SMALL)
    assert (maze.rows, maze.cols) == (2, 2)
    assert maze.v_walls[1, 1] and not maze.v_walls[0, 1]
    assert maze.path_length("A") == 1
    assert maze.bfs((0, 1))[1, 1] == 3


def test_user_maze_file_loads(tmp_path: Path):
    path = tmp_path / "mine.yaml"
    path.write_text(SMALL)
    maze = load_maze(path)
    assert maze.name == "small" and maze.source == str(path)


@pytest.mark.parametrize("bad, line, expected", [
    (SMALL.replace("  +  +  +\n", "  +  *  +\n"), 9, "expected '+' at column 4"),
    (SMALL.replace("  |  |  |\n", "  |  x  |\n"), 8, "expected '|' or ' '"),
    (SMALL.replace("  +--+--+\n  |  |", "  +--+  +\n  |  |", 1), 7, "outer boundary must be closed"),
    (SMALL.replace("  |     |\n", "  |        |\n"), 10, "expected 7 like the first line"),
    (SMALL.replace("  +  +  +\n", "  +  + -+\n"), 9, "expected '--' or '  '"),
])
def test_malformed_layout_names_file_line_and_expectation(tmp_path: Path, bad, line, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(bad)
    with pytest.raises(MazeError) as err:
        load_maze(path)
    assert f"{path}:{line}:" in str(err.value)
    assert expected in str(err.value)


@pytest.mark.parametrize("bad, expected", [
    (SMALL.replace("targets: {A: [1.5, 0.5]}", "targets: {A: [9.5, 0.5]}"), "outside the maze bounds"),
    (SMALL.replace("target: A,", "target: B,"), "names target 'B'"),
    (SMALL.replace("name: small\n", "name: small\ncolour: red\n"), "unknown key 'colour'"),
    (SMALL.replace("start: {x: 0.5, y: 0.5, yaw: 0.0}\n", ""), "missing key 'start'"),
    (SMALL.replace("max_steps: 50", "max_steps: -3"), "max_steps must be a positive integer"),
    ("name: [unclosed\n", "not valid YAML"),
])
def test_malformed_header_is_named(tmp_path: Path, bad, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(bad)
    with pytest.raises(MazeError, match=expected) as err:
        load_maze(path)
    assert str(path) in str(err.value)


def test_unknown_maze_name_lists_shipped_mazes():
    with pytest.raises(MazeError, match="shipped mazes: paper"):
        load_maze("no_such_maze")


def test_picture_of_the_maze_with_lidar(tmp_path: Path, paper):
    from sim_bridge.render import draw_maze
    from sim_bridge.simulator import MazeSim

    sim = MazeSim(paper)
    r = sim.observe()
    out = draw_maze(paper, tmp_path / "maze.png", pose=(r.pose.x, r.pose.y, r.pose.yaw), ranges=r.ranges)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
