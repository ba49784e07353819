"""Worlds from map_server maps and world files: nav2's reading rules, the real maps' quirks, and
errors that name the file and the key."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hddpg.world import FREE, OCCUPIED, UNKNOWN, WorldError, load_map, load_world

MAPS = Path(__file__).parent / "data" / "maps"
WORLDS = Path(__file__).parent / "data" / "worlds"
PIXELS = [0, 50, 100, 128, 205, 254, 255]


def _pgm(path: Path, pixels: np.ndarray, ascii_: bool = False) -> Path:
    h, w = pixels.shape
    if ascii_:
        body = "\n".join(" ".join(str(v) for v in row) for row in pixels)
        path.write_text(f"P2\n# a comment\n{w} {h}\n255\n{body}\n")
    else:
        path.write_bytes(f"P5\n# CREATOR: a test\n{w} {h}\n255\n".encode() + pixels.astype(np.uint8).tobytes())
    return path


def _map(tmp: Path, image: str, **keys: object) -> Path:
    meta = {"image": image, "resolution": 0.05, "origin": [0.0, 0.0, 0.0], "negate": 0,
            "occupied_thresh": 0.65, "free_thresh": 0.196, **keys}
    path = tmp / "map.yaml"
    path.write_text("".join(f"{k}: {v}\n" for k, v in meta.items() if v is not None))
    return path


def _row(tmp: Path, **keys: object) -> np.ndarray:
    _pgm(tmp / "row.pgm", np.array([PIXELS]))
    return load_map(_map(tmp, "row.pgm", **keys)).cells[0].tolist()


def test_the_turtlebot3_world_reads_as_map_server_reads_it():
    world = load_map(MAPS / "tb3_world.yaml")
    values, counts = np.unique(world.cells, return_counts=True)
    assert dict(zip(values.tolist(), counts.tolist())) == {UNKNOWN: 138722, FREE: 7939, OCCUPIED: 795}
    assert world.resolution == 0.05 and world.origin == (-10.0, -10.0, 0.0) and world.cells.shape == (384, 384)
    assert world.walls.sum() == 795 + 138722  # unknown space is a wall by default
    assert load_map(MAPS / "tb3_world.yaml", unknown_is_wall=False).walls.sum() == 795
    raw = np.frombuffer((MAPS / "tb3_world.pgm").read_bytes()[-384 * 384:], np.uint8).reshape(384, 384)
    assert np.array_equal(world.cells[::-1] == FREE, raw == 254)  # image row 0 is the grid's top row
    assert world.blocked_at(np.array([[-10.01, 0.0], [30.0, 0.0]])).all()  # off the grid is a wall


def test_the_depot_free_thresh_makes_its_grey_pixels_free_as_in_nav2():
    world = load_map(MAPS / "nav2_depot.yaml")
    assert world.cells.shape == (307, 604) and world.origin == (0.0, 0.0, 0.0)
    # 205 reads (255 - 205) / 255 = 0.196 < free_thresh 0.25: free, as nav2's map_server makes it
    assert (world.cells == UNKNOWN).sum() == 0 and (world.cells == OCCUPIED).sum() == 5947


def test_trinary_scale_and_raw_follow_the_map_server_rules(tmp_path: Path):
    assert _row(tmp_path) == [100, 100, -1, -1, -1, 0, 0]
    assert _row(tmp_path, mode="Trinary") == [100, 100, -1, -1, -1, 0, 0]  # the mode is case-blind
    # scale: (occ - free) / (occupied - free) * 100 rounded between the thresholds
    assert _row(tmp_path, mode="scale") == [100, 100, 91, 67, 0, 0, 0]
    assert _row(tmp_path, mode="raw") == [0, 50, 100, -1, -1, -1, -1]
    assert _row(tmp_path, negate=1) == [0, -1, -1, -1, 100, 100, 100]
    assert _row(tmp_path, negate="true") == [0, -1, -1, -1, 100, 100, 100]


def test_p2_and_p5_and_a_png_map_give_the_same_grid(tmp_path: Path):
    from PIL import Image

    pixels = np.array([PIXELS, PIXELS[::-1]])
    p5 = load_map(_map(tmp_path, _pgm(tmp_path / "a.pgm", pixels).name)).cells
    p2 = load_map(_map(tmp_path, _pgm(tmp_path / "b.pgm", pixels, ascii_=True).name)).cells
    Image.fromarray(pixels.astype(np.uint8), "L").save(tmp_path / "c.png")
    png = load_map(_map(tmp_path, "c.png")).cells
    assert np.array_equal(p5, p2) and np.array_equal(p5, png)
    assert p5[1].tolist() == [100, 100, -1, -1, -1, 0, 0]  # image row 0 lands on the grid's top row


def test_a_png_with_alpha_reads_as_map_server_reads_it(tmp_path: Path):
    from PIL import Image

    rgba = np.array([[[0, 0, 0, 255], [254, 254, 254, 255], [254, 254, 254, 0], [0, 0, 0, 0]]], np.uint8)
    Image.fromarray(rgba, "RGBA").save(tmp_path / "a.png")
    # trinary averages the opacity in: opaque black 0.25 bright -> occupied; clear white 0.75 -> unknown
    assert load_map(_map(tmp_path, "a.png")).cells[0].tolist() == [100, 0, -1, 100]
    assert load_map(_map(tmp_path, "a.png", mode="scale")).cells[0].tolist() == [100, 0, -1, -1]


def test_the_origin_yaw_turns_the_grid_about_its_corner(tmp_path: Path):
    _pgm(tmp_path / "m.pgm", np.full((4, 6), 254))
    world = load_map(_map(tmp_path, "m.pgm", origin=[1.0, 2.0, math.pi / 2]))
    assert world.cell_center(0, 0) == pytest.approx((1.0 - 0.025, 2.0 + 0.025))
    assert world.cell_center(0, 5) == pytest.approx((1.0 - 0.025, 2.0 + 0.275))  # columns run along +y
    points = np.array([[0.9, 2.2], [0.5, 2.1]])
    assert np.allclose(world.to_world(world.to_grid(points)), points)
    assert world.bounds == pytest.approx((0.8, 1.0, 2.0, 2.3))


@pytest.mark.parametrize("keys, image, expected", [
    ({"mode": "fancy"}, None, r"map.yaml: key 'mode' must be one of trinary, scale, raw"),
    ({"occupied_thresh": 1.5}, None, r"map.yaml: key 'occupied_thresh' must be in \[0.0, 1.0\]"),
    ({"free_thresh": 0.9}, None, r"map.yaml: key 'free_thresh' \(0.9\) must be below occupied_thresh"),
    ({"resolution": None}, None, r"map.yaml: missing key 'resolution'"),
    ({"resolution": 0}, None, r"map.yaml: key 'resolution' must be > 0"),
    ({"origin": [0, 0]}, None, r"map.yaml: key 'origin' must be a list of 3 finite numbers"),
    ({"negate": "maybe"}, None, r"map.yaml: key 'negate' must be 0 or 1"),
    ({"image": "gone.pgm"}, None, r"map.yaml: key 'image': cannot read the image .*gone.pgm"),
    ({}, b"GIF89a not a map", r"map.yaml: key 'image': .*m.pgm is neither a PGM \(P5, P2\) nor a PNG image"),
    ({}, b"P5\n6 4\n255\n\x00\x00", r"map.yaml: key 'image': .*m.pgm: truncated PGM"),
    ({}, b"P5\n6 four\n255\n", r"map.yaml: key 'image': .*m.pgm: PGM header is not width height maxval"),
    ({}, b"\x89PNG\r\n\x1a\nbroken", r"map.yaml: key 'image': .*m.pgm: not a readable PNG"),
])
def test_a_bad_map_fails_naming_the_file_and_the_key(tmp_path: Path, keys: dict, image: bytes | None,
                                                     expected: str):
    if image is None:
        _pgm(tmp_path / "m.pgm", np.full((4, 6), 254))
    else:
        (tmp_path / "m.pgm").write_bytes(image)
    with pytest.raises(WorldError, match=expected):
        load_map(_map(tmp_path, **{"image": "m.pgm", **keys}))


def test_malformed_yaml_fails_naming_the_file(tmp_path: Path):
    path = tmp_path / "map.yaml"
    path.write_text("image: m.pgm\nresolution: [0.05\n")
    with pytest.raises(WorldError, match=r"map.yaml: not valid YAML"):
        load_map(path)


def test_a_world_file_names_a_map_its_start_and_targets(tmp_path: Path):
    world = load_world(WORLDS / "tb3_world.yaml")
    assert world.name == "tb3_world" and world.start == (-2.0, -0.5, 0.0)
    assert world.scenario_goal(3) == (1.8, 0.0) and world.cells.shape == (384, 384)
    assert load_world(WORLDS / "tb3_world.yaml", unknown_is_wall=False).walls.sum() == 795
    bad = tmp_path / "w.yaml"
    for text, expected in [
        (f"map: {MAPS / 'tb3_world.yaml'}\nstart: [0, 0]\n", r"w.yaml: key 'start' must be a list of 3"),
        (f"map: {MAPS / 'tb3_world.yaml'}\nwalls: 3\n", r"w.yaml: unknown key 'walls'"),
        (f"map: {MAPS / 'tb3_world.yaml'}\ntargets: {{A: [0, 0]}}\nscenarios: {{1: {{target: B}}}}\n",
         r"w.yaml: key 'scenarios.1' names target 'B'"),
        (f"map: {MAPS / 'tb3_world.yaml'}\ntargets: {{A: [40, 0]}}\n", r"w.yaml: key 'targets.A': \(40.0, 0.0\) lies off"),
        ("map: nowhere.yaml\n", r"w.yaml: key 'map': no such file .*nowhere.yaml"),
        (f"map: {MAPS / 'tb3_world.yaml'}\nunknown: maybe\n", r"w.yaml: key 'unknown' must be 'wall' or 'free'"),
    ]:
        bad.write_text(text)
        with pytest.raises(WorldError, match=expected):
            load_world(bad)
