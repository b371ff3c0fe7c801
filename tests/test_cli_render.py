"""`rodload render` and `rodload render-calibration`: files written, errors with status 2."""

import json

import cv2
import numpy as np
import pytest

import sim
from rodload_cli.main import main
from rodload_cli.render import DEFAULT_BLUR, amount


@pytest.fixture
def small_rig(tmp_path):
    """The paper rig at a quarter of its resolution, as a rig file."""
    paper = sim.load_rig("paper")
    cams = []
    for cam in (paper.left, paper.right):
        K = cam.K.copy()
        K[:2] /= 4
        K[:2, 2] += 0.5 / 4 - 0.5  # pixel centres: (c + 0.5) / 4 - 0.5
        cams.append(sim.Camera((640, 480), K, cam.dist, cam.R, cam.t))
    path = tmp_path / "small_rig.toml"
    path.write_text(sim.rig_to_toml(sim.StereoRig(*cams, paper.board, paper.world_board_origin)))
    return path


@pytest.fixture
def shape_files(tmp_path):
    rod = tmp_path / "rod.toml"
    rod.write_text("length = 0.26\nradius = 0.0005\nyoung_modulus = 8.1e10\n"
                   "shear_modulus = 3.2e10\ndensity = 2000.0\n")
    s = np.linspace(0, 0.26, 50)
    table = np.column_stack([s, s, 0.1 * s**2, -0.5 * s**2, np.zeros_like(s)])
    shape = tmp_path / "shape.csv"
    np.savetxt(shape, table, delimiter=",", header="s,x,y,z,mx", comments="")
    return rod, shape


def test_render_writes_the_stereo_pair(tmp_path, small_rig, shape_files):
    rod, shape = shape_files
    out = tmp_path / "out"
    assert main(["render", "--rig", str(small_rig), "--rod", str(rod), "--shape", str(shape),
                 "-o", str(out), "--seed", "2"]) == 0
    left = cv2.imread(str(out / "left.png"), cv2.IMREAD_UNCHANGED)
    right = cv2.imread(str(out / "right.png"), cv2.IMREAD_UNCHANGED)
    assert left.shape == right.shape == (480, 640) and left.dtype == np.uint8
    # the same pair as the library renders (PNG is lossless)
    points = np.loadtxt(shape, delimiter=",", skiprows=1)[:, 1:4]
    expected = sim.render_stereo(sim.load_rig(small_rig), points, 0.0005, seed=2)
    np.testing.assert_array_equal(left, expected[0])
    np.testing.assert_array_equal(right, expected[1])
    assert left.max() > 120 and np.median(left) < 40  # a bright rod on a dark background


def test_render_calibration_writes_the_views_and_board_json(tmp_path, small_rig):
    out = tmp_path / "calib"
    assert main(["render-calibration", "--rig", str(small_rig), "-o", str(out),
                 "--views", "2", "--no-noise"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["board.json", "left_00.png", "left_01.png", "right_00.png",
                     "right_01.png", "world_left.png", "world_right.png"]
    board = json.loads((out / "board.json").read_text())
    assert board["pattern_size"] == [11, 8] and board["square"] == 0.02
    assert board["world_origin"] == [0.01, 0.07, -0.03]
    img = cv2.imread(str(out / "world_left.png"), cv2.IMREAD_GRAYSCALE)
    assert cv2.findChessboardCorners(img, (11, 8))[0]


def test_missing_shape_file_is_status_2(tmp_path, small_rig, shape_files, capsys):
    rod, _ = shape_files
    status = main(["render", "--rig", str(small_rig), "--rod", str(rod),
                   "--shape", str(tmp_path / "nope.csv"), "-o", str(tmp_path / "o")])
    assert status == 2
    assert "--shape: cannot read" in capsys.readouterr().err


def test_shape_without_xyz_columns_is_status_2(tmp_path, small_rig, shape_files, capsys):
    rod, _ = shape_files
    bad = tmp_path / "bad.csv"
    bad.write_text("s,a,b\n0,1,2\n1,2,3\n")
    status = main(["render", "--rig", str(small_rig), "--rod", str(rod), "--shape", str(bad),
                   "-o", str(tmp_path / "o")])
    assert status == 2
    assert "expected columns x, y, z" in capsys.readouterr().err


@pytest.mark.parametrize(("text", "message"), [
    (None, "cannot read rig file"),
    ("[left]\nfx = 1\n", "missing table 'right'"),
    ("[left\n", "not valid TOML"),
])
def test_bad_rig_is_status_2(tmp_path, shape_files, capsys, text, message):
    rod, shape = shape_files
    rig = tmp_path / "rig.toml"
    if text is not None:
        rig.write_text(text)
    status = main(["render", "--rig", str(rig), "--rod", str(rod), "--shape", str(shape),
                   "-o", str(tmp_path / "o")])
    assert status == 2
    err = capsys.readouterr().err
    assert "--rig" in err and message in err
    status = main(["render-calibration", "--rig", str(rig), "-o", str(tmp_path / "c")])
    assert status == 2


def test_render_writes_one_image_per_camera_and_says_so(tmp_path, shape_files, capsys):
    rod, shape = shape_files
    rig = tmp_path / "tri.toml"
    rig.write_text(sim.rig_to_toml(sim.scaled_rig(sim.load_rig("trinocular"), 0.25)))
    out = tmp_path / "out"
    assert main(["render", "--rig", str(rig), "--rod", str(rod), "--shape", str(shape),
                 "-o", str(out), "--silhouette"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["left.png", "rear.png", "right.png"]
    err = capsys.readouterr().err
    assert f"wrote 3 silhouettes to {out}: left.png, right.png, rear.png" in err
    assert f"{amount(3, sum(p.stat().st_size for p in out.iterdir()))})" in err
    points = np.loadtxt(shape, delimiter=",", skiprows=1)[:, 1:4]
    expected = sim.render_views(sim.load_rig(rig), points, 0.0005,
                                sim.RenderOptions(silhouette=True))
    for name, image in zip(("left", "right", "rear"), expected, strict=True):
        written = cv2.imread(str(out / f"{name}.png"), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(written, image)
        assert set(np.unique(written)) == {0, 255}


def test_render_calibration_writes_every_cameras_views(tmp_path, capsys):
    rig = tmp_path / "tri.toml"
    rig.write_text(sim.rig_to_toml(sim.scaled_rig(sim.load_rig("trinocular"), 0.25)))
    out = tmp_path / "calib"
    assert main(["render-calibration", "--rig", str(rig), "-o", str(out), "--views", "2",
                 "--no-noise"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["board.json", "left_00.png", "left_01.png", "rear_00.png", "rear_01.png",
                     "right_00.png", "right_01.png", "world_left.png", "world_rear.png",
                     "world_right.png"]
    board = json.loads((out / "board.json").read_text())
    assert board["cameras"] == ["left", "right", "rear"]
    # the trinocular world board stands at 45 degrees (its y axis along (0, -1, -1)/sqrt(2))
    np.testing.assert_allclose(board["world_y_axis"], [0, -2**-0.5, -2**-0.5], atol=1e-15)
    err = capsys.readouterr().err
    assert "wrote 2 board views to" in err
    # how much it wrote: every file of the folder, counted and summed
    assert f"({amount(len(names), sum(p.stat().st_size for p in out.iterdir()))})" in err


@pytest.mark.parametrize(("n_bytes", "shown"), [(65_300_000, "65.3 MB"), (812_000, "0.8 MB"),
                                                (2_345, "2.3 kB")])
def test_amount_says_files_and_size(n_bytes, shown):
    assert amount(3, n_bytes) == f"3 files, {shown}" and amount(1, n_bytes).startswith("1 file,")


def test_render_help_shows_the_seed_and_blur_defaults(capsys):
    assert DEFAULT_BLUR == sim.RenderOptions().blur_sigma
    for command in ("render", "render-calibration"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "seed of the sensor noise (default 0)" in text
        assert f"Gaussian sigma [px] (default {DEFAULT_BLUR:g}, the renderer's)" in text


def test_unknown_rig_name_lists_the_presets(tmp_path, shape_files, capsys):
    rod, shape = shape_files
    status = main(["render", "--rig", "papr", "--rod", str(rod), "--shape", str(shape),
                   "-o", str(tmp_path / "o")])
    assert status == 2
    assert ("--rig: rig 'papr': unknown rig; expected one of paper, biplane, trinocular"
            in capsys.readouterr().err)
