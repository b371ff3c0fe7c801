"""`rodload estimate --plot FILE.png`: a picture of one estimate, from points and from images."""

import json
import struct

import cv2
import numpy as np
import pytest
from test_cli_estimate import ROD_FILE, bent_points, write_csv
from test_cli_vision import files  # noqa: F401 (the calibration and pair on disk)

import sim
from rodload_cli.main import main


def png_size(path):
    """(width, height) of a PNG file, from its IHDR chunk."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG file"
    return struct.unpack(">II", data[16:24])


def test_plot_from_points_is_a_png_of_sensible_size(tmp_path, capsys):
    csv = write_csv(tmp_path / "p.csv", bent_points())
    plot = tmp_path / "out" / "estimate.png"
    assert main(["estimate", "--points", csv, "--rod", str(ROD_FILE), "--json",
                 "--plot", str(plot)]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["singular"] is False  # stdout stays the estimate
    assert f"wrote {plot}" in err
    width, height = png_size(plot)
    assert 600 <= width <= 1600 and 300 <= height <= 1000


@pytest.mark.parametrize("given, message", [
    ("figure.pdf", "--plot: expected a file name ending in .png, got"),
    ("folder.png", "is a directory; expected the path of a file to write"),
])
def test_a_bad_plot_path_exits_2_before_any_work(tmp_path, capsys, given, message):
    csv = write_csv(tmp_path / "p.csv", bent_points())
    target = tmp_path / given
    if given == "folder.png":
        target.mkdir()
    assert main(["estimate", "--points", csv, "--rod", str(ROD_FILE),
                 "--plot", str(target)]) == 2
    out, err = capsys.readouterr()
    assert message in err and out == ""


def test_plot_over_its_own_input_or_many_files_is_refused(tmp_path, capsys):
    csv = write_csv(tmp_path / "p.png", bent_points())  # a points file named .png
    assert main(["estimate", "--points", csv, "--rod", str(ROD_FILE), "--plot", csv]) == 2
    assert "is also the input of --points" in capsys.readouterr().err
    write_csv(tmp_path / "a.csv", bent_points())
    assert main(["estimate", "--points", str(tmp_path), "--rod", str(ROD_FILE), "--plot",
                 str(tmp_path / "x.png")]) == 2
    assert "--plot: expected one points file" in capsys.readouterr().err


def test_plot_from_images_shows_the_views(files, tmp_path, capsys):  # noqa: F811
    from rodload import load_rod

    root, _, _ = files
    rod_file = tmp_path / "rod.toml"
    rod_file.write_text("length = 0.26\nradius = 0.0005\nyoung_modulus = 81e9\n"
                        "shear_modulus = 32e9\ndensity = 2000.0\n")
    eq = sim.solve_rod(load_rod(rod_file), force=(0.0, 0.1, 0.45), moment=(0.0, 0.0, 0.01),
                       solver="kirchhoff")
    left, right = sim.render_stereo(sim.load_rig("paper"), eq.sample(2001).positions, 0.0005,
                                    seed=3)
    cv2.imwrite(str(tmp_path / "l.png"), left)
    cv2.imwrite(str(tmp_path / "r.png"), right)
    images = ["--calib", str(root / "calib.json"), "--left", str(tmp_path / "l.png"),
              "--right", str(tmp_path / "r.png"), "--rod", str(rod_file)]
    plot = tmp_path / "fit.png"
    assert main(["estimate", *images, "--plot", str(plot)]) == 0
    assert f"wrote {plot}" in capsys.readouterr().err
    width, height = png_size(plot)
    assert 800 <= width <= 1600 and 500 <= height <= 1000
    # the views are drawn: the picture is taller than one from points alone
    image = cv2.imread(str(plot))
    assert image.shape[:2] == (height, width) and np.ptp(image) > 0
    two = tmp_path / "two.png"
    assert main(["estimate", *images, "--method", "kirchhoff", "--plot", str(two)]) in (0, 6)
    assert png_size(two)[1] == height
