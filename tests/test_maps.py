"""The map layer against real files: nav2's own test map and its decoded oracle, the
TurtleBot3 and depot maps, the MovingAI benchmarks, and the project's drawn maps."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from PIL import Image, ImageDraw

from tamodel.errors import InputError
from tamodel.gridmap import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    inflate,
    load_map,
    load_scen,
    map_summary,
    planning_blocked,
)
from tamodel.pictures import (
    FREE_RGB,
    INFLATED_RGB,
    OCCUPIED_RGB,
    ROBOT_COLOURS,
    UNKNOWN_RGB,
    auto_scale,
    cell_centre_px,
    draw_route,
    map_image,
    mark_cell,
    save_png,
)

ROOT = Path(__file__).resolve().parent.parent
MAPS = ROOT / "maps"
DATA = ROOT / "tests" / "data"  # vendored public maps, see tests/data/README.md
ROS = DATA / "ros"
MAPF = DATA / "mapf"
THRESHOLDS = "occupied_thresh: 0.65\nfree_thresh: 0.196\n"


def write_map(tmp: Path, image: bytes, name: str = "m.pgm", extra: str = "") -> Path:
    """A map YAML + image in tmp; `extra` replaces/extends the default fields."""
    (tmp / name).write_bytes(image)
    fields = {"image": name, "resolution": "0.5", "origin": "[1, 2, 0]", "negate": "0"}
    for line in extra.splitlines():
        key, _, value = line.partition(":")
        fields[key.strip()] = value.strip()
    text = "".join(f"{k}: {v}\n" for k, v in fields.items() if v != "DROP")
    yml = tmp / "m.yaml"
    yml.write_text(text + (THRESHOLDS if "thresh" not in extra else ""))
    return yml


def p5(width: int, height: int, pixels: list[int], maxval: int = 255) -> bytes:
    size = ">u2" if maxval > 255 else np.uint8
    body = np.array(pixels, dtype=size).tobytes()
    return f"P5\n{width} {height}\n{maxval}\n".encode() + body


# ---- ROS maps ---------------------------------------------------------------------------


def expected_testmap() -> np.ndarray:
    lines = [ln for ln in (ROS / "nav2_testmap_expected.txt").read_text().splitlines()]
    rows = [[int(v) for v in ln.split()] for ln in lines if ln.strip() and ln[0] != "#"]
    assert len(rows) == 10 and all(len(r) == 10 for r in rows)
    return np.array(rows)  # first line = bottom row = y 0


@pytest.mark.parametrize("name", ["nav2_testmap_pgm.yaml", "nav2_testmap.yaml"])
def test_nav2_testmap_decodes_like_map_server(name: str) -> None:
    m = load_map(ROS / name)
    assert (m.width, m.height, m.resolution, m.origin) == (10, 10, 0.1, (2.0, 3.0, 1.0))
    assert np.array_equal(m.data, expected_testmap())
    assert m.data[0, 0] == FREE and m.data[1, 0] == OCCUPIED  # bottom-left corner
    assert m.counts() == {"free": 71, "occupied": 29, "unknown": 0}


def trinary_oracle(pgm: Path, free_thresh: float) -> np.ndarray:
    """Pillow's PGM decoder + nav2's thresholds, written out the plain way."""
    pixels = np.asarray(Image.open(pgm)).astype(float)
    occ = 1.0 - pixels / 255.0
    out = np.full(pixels.shape, UNKNOWN)
    out[occ > 0.65] = OCCUPIED
    out[occ < free_thresh] = FREE
    return out[::-1]


def oracle_counts(oracle: np.ndarray) -> dict[str, int]:
    """Cell counts of an oracle grid, counted here and not by tamodel."""
    free, occupied = int((oracle == FREE).sum()), int((oracle == OCCUPIED).sum())
    return {"free": free, "occupied": occupied, "unknown": oracle.size - free - occupied}


def test_turtlebot3_world() -> None:
    m = load_map(ROS / "turtlebot3_world.yaml")
    assert (m.width, m.height, m.resolution, m.origin) == (384, 384, 0.05, (-10.0, -10.0, 0.0))
    oracle = trinary_oracle(ROS / "turtlebot3_world.pgm", 0.196)
    assert m.counts() == oracle_counts(oracle) == {"free": 7939, "occupied": 795,
                                                   "unknown": 138722}
    assert sum(m.counts().values()) == 384 * 384
    assert np.array_equal(m.data, oracle)
    assert m.data[0, 0] == UNKNOWN  # grey 205 outside the arena
    assert m.is_free(m.world_to_cell(-2.0, -0.5))  # TurtleBot3's default spawn point
    assert m.data[200, 200] == UNKNOWN and m.data[198, 198] == OCCUPIED  # pillar at (0, 0)
    assert m.data[200, 196] == FREE


def test_nav2_depot_free_thresh_025_makes_grey_free() -> None:
    m = load_map(ROS / "nav2_depot.yaml")
    assert (m.width, m.height, m.resolution, m.origin) == (604, 307, 0.05, (0.0, 0.0, 0.0))
    # grey 205 is occ 0.196 < 0.25: free here, unknown under turtlebot3's 0.196
    oracle = trinary_oracle(ROS / "nav2_depot.pgm", 0.25)
    assert m.counts() == oracle_counts(oracle) == {"free": 179481, "occupied": 5947,
                                                   "unknown": 0}
    assert np.array_equal(m.data, oracle)
    assert map_summary(m) == {
        "file": str(ROS / "nav2_depot.yaml"), "width": 604, "height": 307,
        "resolution": 0.05, "origin": [0.0, 0.0, 0.0],
        "free": 179481, "occupied": 5947, "unknown": 0,
    }  # fmt: skip


# ---- MovingAI ---------------------------------------------------------------------------


@pytest.mark.parametrize("path", sorted(MAPF.glob("*.map")), ids=lambda p: p.name)
def test_movingai_maps(path: Path) -> None:
    text = path.read_text().splitlines()
    height, width = int(text[1].split()[1]), int(text[2].split()[1])
    rows = text[4 : 4 + height]
    m = load_map(path)
    assert (m.width, m.height, m.resolution, m.origin) == (width, height, 1.0, (0.0, 0.0, 0.0))
    c = m.counts()
    assert c["unknown"] == 0 and c["free"] + c["occupied"] == width * height
    assert c["free"] == sum(r.count(".") + r.count("G") for r in rows)
    for row, line in enumerate(rows):  # every cell, through pixel_to_cell
        for col, ch in enumerate(line):
            assert m.is_free(m.pixel_to_cell(row, col)) == (ch in ".G")


def test_movingai_hand_checked_cells() -> None:
    m = load_map(MAPF / "random-32-32-10.map", resolution=0.5)
    # first file row ".......@.........@@.......@....." is the top: y = 31
    assert not m.is_free((7, 31)) and m.is_free((6, 31)) and not m.is_free((17, 31))
    assert m.resolution == 0.5 and m.cell_to_world((7, 31)) == (3.75, 15.75)
    assert load_map(MAPF / "empty-8-8.map").counts() == {"free": 64, "occupied": 0, "unknown": 0}
    assert load_map(MAPF / "random-32-32-10.map").counts()["occupied"] == 102


def test_load_scen_first_pair_in_costmap_frame() -> None:
    pairs = load_scen(MAPF / "random-32-32-10-random-1.scen", 32)
    assert len(pairs) == 461
    # "3 random-32-32-10.map 32 32 11 6 7 18 13.65685425": start col 11 row 6, goal col 7 row 18
    assert pairs[0] == ((11, 25), (7, 13))
    m = load_map(MAPF / "random-32-32-10.map")
    assert all(m.is_free(s) and m.is_free(g) for s, g in pairs)  # frame is right for all


def test_shipped_movingai_copies_are_identical() -> None:
    for name in ("random-32-32-10.map", "random-32-32-10-random-1.scen"):
        assert (MAPS / name).read_bytes() == (MAPF / name).read_bytes()


# ---- the project's maps -----------------------------------------------------------------


def test_thesis50_blocks() -> None:
    m = load_map(MAPS / "thesis50.yaml")
    assert (m.width, m.height, m.resolution, m.origin) == (50, 50, 0.255, (-10.0, -10.0, 0.0))
    assert m.counts() == {"free": 2500 - 213, "occupied": 213, "unknown": 0}
    occupied = [(8, 18), (25, 22), (26, 19), (26, 21), (30, 33), (34, 41), (33, 4), (33, 10),
                (38, 11), (37, 23), (38, 22), (41, 26), (42, 25)]  # fmt: skip
    free = [(7, 18), (8, 17), (8, 23), (26, 18), (26, 22), (33, 11), (37, 22), (42, 26),
            (15, 5), (48, 45)]  # fmt: skip
    assert all(not m.is_free(m.pixel_to_cell(r, c)) for r, c in occupied)
    assert all(m.is_free(m.pixel_to_cell(r, c)) for r, c in free)
    assert m.pixel_to_cell(8, 18) == (18, 41)
    assert m.cell_to_world((18, 41)) == pytest.approx((-5.2825, 0.5825))


def test_thesis50_pixels_are_map_saver_values() -> None:
    pixels = np.asarray(Image.open(MAPS / "thesis50.pgm"))
    assert sorted(np.unique(pixels).tolist()) == [0, 254]
    assert int((pixels == 0).sum()) == 213


def test_planning_blocked_thesis50_one_cell() -> None:
    m = load_map(MAPS / "thesis50.yaml")
    blocked = planning_blocked(m, 0.12)  # 0.12 / 0.255 = 0.47 -> 1 cell
    assert np.array_equal(blocked, inflate(~m.free_mask(), 1))
    corner = m.pixel_to_cell(8, 18)  # top-left cell of block A
    x, y = corner
    assert blocked[y + 1, x - 1] and blocked[y + 1, x] and blocked[y, x - 1]
    assert not blocked[y + 2, x] and not blocked[y, x - 2]
    assert int(blocked.sum()) == 2500 - 2143
    assert np.array_equal(planning_blocked(m, 0.255), blocked)  # exactly 1 cell, not 2
    assert np.array_equal(planning_blocked(m, 0.0), ~m.free_mask())
    assert np.array_equal(planning_blocked(m, 0.26), inflate(~m.free_mask(), 2))


def test_corridor_leaves_one_lane() -> None:
    m = load_map(MAPS / "corridor.yaml")
    assert (m.width, m.height) == (14, 7)
    usable = ~planning_blocked(m, 0.12)
    rows = usable[::-1]  # image rows
    assert rows[3, 2:12].all() and int(rows[3].sum()) == 10
    assert rows[:, 3:11].sum(axis=0).tolist() == [1] * 8  # one row in the corridor
    pockets = {(int(r), int(c)) for r, c in np.argwhere(rows) if r != 3}
    assert pockets == {(2, 2), (4, 2), (2, 11), (4, 11)}


def test_small12_and_warehouse() -> None:
    small = load_map(MAPS / "small12.yaml")
    assert (small.width, small.height, small.counts()["occupied"]) == (12, 12, 44 + 4)
    assert not small.is_free(small.pixel_to_cell(4, 6)) and small.is_free(small.pixel_to_cell(3, 6))
    wh = load_map(MAPS / "warehouse.yaml")
    assert (wh.width, wh.height) == (41, 30)
    assert wh.counts()["occupied"] == 2 * 41 + 2 * 28 + 10 * 2 * 15
    assert int((~planning_blocked(wh, 0.12)).sum()) == 282  # room for 20 robots


def load_make_maps() -> ModuleType:
    spec = importlib.util.spec_from_file_location("make_maps", ROOT / "tools" / "make_maps.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_maps"] = module  # dataclasses look their module up while defining
    spec.loader.exec_module(module)
    return module


def test_make_maps_reproduces_committed_files(tmp_path: Path) -> None:
    written = load_make_maps().write_maps(tmp_path, DATA)
    assert len(written) == 10
    for path in written:
        assert path.read_bytes() == (MAPS / path.name).read_bytes(), path.name


# ---- inflation ----------------------------------------------------------------------------


def test_inflate_by_hand() -> None:
    a = np.zeros((5, 6), dtype=bool)
    a[2, 2] = True
    a[0, 5] = True  # a corner: must not wrap to column 0 or the last row
    got = inflate(a, 1)
    want = np.zeros((5, 6), dtype=bool)
    want[1:4, 1:4] = True
    want[0:2, 4:6] = True
    assert np.array_equal(got, want)
    assert np.array_equal(inflate(a, 0), a) and inflate(a, 0) is not a
    assert inflate(a, 2)[4, 0] and inflate(a, 2)[0, 0] and not inflate(a, 2)[4, 5]
    assert inflate(a, 10).all()
    assert not inflate(np.zeros((3, 3), dtype=bool), 2).any()
    with pytest.raises(ValueError):
        inflate(a, -1)


# ---- image decoding -------------------------------------------------------------------------


def test_p2_with_comments_and_16_bit_p5(tmp_path: Path) -> None:
    p2 = b"P2\n# by hand\n3 # width\n2\n# maxval next\n255\n0 254 205\n# body\n254 0 0\n"
    m = load_map(write_map(tmp_path, p2))
    # image row 0 (top) is "0 254 205" -> y = 1
    assert m.data.tolist() == [[FREE, OCCUPIED, OCCUPIED], [OCCUPIED, FREE, UNKNOWN]]
    assert (m.resolution, m.origin) == (0.5, (1.0, 2.0, 0.0))
    wide = p5(2, 1, [0, 65000], maxval=65535)
    assert load_map(write_map(tmp_path, wide)).data.tolist() == [[OCCUPIED, FREE]]


def test_negate_scale_and_raw_modes(tmp_path: Path) -> None:
    image = p5(5, 1, [0, 40, 120, 200, 255])  # 50 would be occ 0.19608: not < 0.196
    neg = load_map(write_map(tmp_path, image, extra="negate: 1"))
    assert neg.data.tolist() == [[FREE, FREE, UNKNOWN, OCCUPIED, OCCUPIED]]
    scale = load_map(write_map(tmp_path, image, extra="mode: scale"))
    # occ 1 / 0.843 -> 100; 0.529 -> rint((0.529-0.196)/0.454*100) = 73; 0.216 -> 4; 0 -> 0
    assert scale.data.tolist() == [[100, 100, 73, 4, 0]]
    raw = load_map(write_map(tmp_path, image, extra="mode: raw"))
    assert raw.data.tolist() == [[0, 40, UNKNOWN, UNKNOWN, UNKNOWN]]  # p if 0 <= p <= 100


def test_thresholds_are_strict_like_nav2(tmp_path: Path) -> None:
    # pixel 102 is occ 1 - 0.4 = 0.6 exactly; nav2 needs occ > occupied_thresh
    extra = "occupied_thresh: 0.6\nfree_thresh: 0.4"
    m = load_map(write_map(tmp_path, p5(3, 1, [102, 101, 153]), extra=extra))
    assert m.data.tolist() == [[UNKNOWN, OCCUPIED, UNKNOWN]]  # 153: occ 0.4, not < 0.4


def test_png_with_alpha_like_nav2(tmp_path: Path) -> None:
    img = Image.new("RGBA", (3, 1))
    img.putdata([(255, 255, 255, 0), (0, 0, 0, 255), (255, 255, 255, 255)])
    img.save(tmp_path / "a.png")
    yml = write_map(tmp_path, (tmp_path / "a.png").read_bytes(), name="a.png")
    # trinary averages alpha in: transparent white is occ 0.25 -> unknown
    assert load_map(yml).data.tolist() == [[UNKNOWN, OCCUPIED, FREE]]
    yml = write_map(tmp_path, (tmp_path / "a.png").read_bytes(), name="a.png", extra="mode: scale")
    assert load_map(yml).data.tolist() == [[UNKNOWN, OCCUPIED, FREE]]
    Image.new("RGBA", (2, 1), (205, 205, 205, 255)).save(tmp_path / "o.png")  # opaque: no alpha
    yml = write_map(tmp_path, (tmp_path / "o.png").read_bytes(), name="o.png")
    assert load_map(yml).data.tolist() == [[UNKNOWN, UNKNOWN]]


# ---- bad input ------------------------------------------------------------------------------


def raises(path: Path, resolution: float | None = None) -> InputError:
    with pytest.raises(InputError) as info:
        load_map(path, resolution)
    return info.value


def test_truncated_p5_names_the_file(tmp_path: Path) -> None:
    yml = write_map(tmp_path, p5(4, 4, [254] * 16)[:-3])
    err = raises(yml)
    assert err.file == str(tmp_path / "m.pgm") and "truncated" in err.problem
    assert "m.pgm" in str(err) and err.found == 13


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ("resolution: -0.05", "resolution"),
        ("resolution: zero", "resolution"),
        ("resolution: DROP", "resolution"),
        ("mode: fancy", "mode"),
        ("origin: [1, 2]", "origin"),
        ("negate: maybe", "negate"),
        ("image: missing.pgm", "image"),
        ("occupied_thresh: 0.1\nfree_thresh: 0.5", "free_thresh"),
        ("occupied_thresh: 1.5\nfree_thresh: 0.5", "occupied_thresh"),
    ],
)
def test_bad_yaml_fields_name_the_key(tmp_path: Path, extra: str, key: str) -> None:
    yml = write_map(tmp_path, p5(1, 1, [254]), extra=extra)
    err = raises(yml)
    assert err.file == str(yml) and err.key == key, str(err)


def test_bad_files(tmp_path: Path) -> None:
    yml = write_map(tmp_path, p5(1, 1, [254]))
    yml.write_text("image: m.pgm\nresolution: [0.5\n")
    assert "malformed YAML at line 3" in raises(yml).problem
    yml.write_text("- just\n- a list\n")
    assert raises(yml).file == str(yml)
    assert "not found" in raises(tmp_path / "nope.yaml").problem
    assert raises(tmp_path / "x.png").key is None  # unknown suffix
    assert raises(tmp_path).problem  # a directory with no suffix
    bad = write_map(tmp_path, b"P6\n1 1\n255\nabc")
    assert raises(bad).key == "header" and raises(bad).expected == "P5 or P2"
    assert raises(write_map(tmp_path, b"P5\n2 x\n255\n..")).key == "height"
    assert raises(write_map(tmp_path, b"P2\n2 1\n9\n3 12\n")).key == "pixel data"
    junk = write_map(tmp_path, b"not an image", name="m.png")
    assert "decode" in raises(junk).problem
    assert raises(MAPS / "thesis50.yaml", resolution=0.5).key == "resolution"


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("type octile\nheight 2\nwidth 2\nmap\n..\n", "map"),
        ("type octile\nheight 2\nwidth 2\nmap\n..\n...\n", "map row 1 (line 6)"),
        ("type octile\nheight 1\nwidth 2\nmap\n..\n..\n", "map"),
        ("type hex\nheight 1\nwidth 1\nmap\n.\n", "type"),
        ("type octile\nwidth 1\nmap\n.\n", "height"),
        ("type octile\nheight -1\nwidth 1\nmap\n.\n", "height"),
    ],
)
def test_bad_movingai_maps(tmp_path: Path, text: str, key: str) -> None:
    path = tmp_path / "bad.map"
    path.write_text(text)
    assert raises(path).key == key
    assert raises(MAPF / "empty-8-8.map", resolution=-1).key == "resolution"


def test_bad_scen(tmp_path: Path) -> None:
    with pytest.raises(InputError) as info:
        load_scen(MAPF / "random-32-32-10-random-1.scen", 31)
    assert info.value.key == "line 2"
    path = tmp_path / "x.scen"
    path.write_text("version 1\n0\tm.map\t8\t8\t1\t1\t9\t1\t8\n")
    with pytest.raises(InputError, match="outside"):
        load_scen(path, 8)


# ---- pictures -------------------------------------------------------------------------------


def test_map_image_size_and_colours() -> None:
    m = load_map(MAPS / "thesis50.yaml")
    assert auto_scale(m) == 16
    blocked = planning_blocked(m, 0.12)
    img = map_image(m, blocked=blocked)
    assert img.size == (800, 800) and img.mode == "RGB"

    def at(cell: tuple[int, int]) -> tuple[int, int, int]:
        px, py = cell_centre_px(m, cell, 16)
        return img.getpixel((round(px), round(py)))  # type: ignore[return-value]

    assert at(m.pixel_to_cell(8, 18)) == OCCUPIED_RGB
    assert at(m.pixel_to_cell(7, 18)) == INFLATED_RGB
    assert at(m.pixel_to_cell(6, 18)) == FREE_RGB
    assert img.getpixel((18 * 16, 8 * 16)) == OCCUPIED_RGB  # image row 0 = top = highest y
    assert cell_centre_px(m, (0, 49), 16) == (7.5, 7.5)
    plain = map_image(m, scale=3)
    assert plain.size == (150, 150) and plain.getpixel((19 * 3, 7 * 3)) == FREE_RGB
    small = load_map(ROS / "turtlebot3_world.yaml")
    assert map_image(small).size == (768, 768) and map_image(small).getpixel((0, 0)) == UNKNOWN_RGB


def test_drawing_helpers_and_atomic_save(tmp_path: Path) -> None:
    m = load_map(MAPS / "small12.yaml")
    img = map_image(m, scale=10)
    draw = ImageDraw.Draw(img)
    route = [(2, 2), (3, 3), (4, 3)]
    draw_route(draw, m, route, 10, ROBOT_COLOURS[0])
    mark_cell(draw, m, (2, 2), 10, ROBOT_COLOURS[1], "circle")
    mark_cell(draw, m, (8, 8), 10, ROBOT_COLOURS[2], "square")
    mark_cell(draw, m, (5, 8), 10, ROBOT_COLOURS[3], "cross")
    assert img.getpixel((34, 84)) == ROBOT_COLOURS[0]  # on the segment (3,3) -> (4,3)
    assert img.getpixel((24, 94)) == ROBOT_COLOURS[1]  # centre of (2,2)
    assert img.getpixel((84, 34)) == FREE_RGB  # inside the square's outline
    assert img.getpixel((54, 34)) == ROBOT_COLOURS[3]  # where the cross's lines meet
    with pytest.raises(ValueError):
        mark_cell(draw, m, (1, 1), 10, "red", "star")
    assert len(set(ROBOT_COLOURS)) == 20
    out = tmp_path / "m.png"
    save_png(img, out)
    assert Image.open(out).size == (120, 120) and list(tmp_path.iterdir()) == [out]
    with pytest.raises(InputError):
        save_png(img, tmp_path / "no-such-dir" / "m.png")
    with pytest.raises(ValueError):
        save_png(img.convert("CMYK").resize((0, 0)), tmp_path / "bad.png")
    assert list(tmp_path.iterdir()) == [out]  # nothing half-written left behind
