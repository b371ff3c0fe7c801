"""A calibration that does not fit the images is reported as a calibration mismatch, which
view and how far, before a long fit (docs/conventions.md, "Calibration mismatch"); a real
partial view stays a partial shape."""

import json

import cv2
import numpy as np
import pytest
from test_cli_vision import files  # noqa: F401 (the calibration and pair on disk)

from rodload import PartialShapeError
from rodload.vision import CalibrationMismatch, load_calibration, reconstruct
from rodload.vision._multiview import CLAMP_MISMATCH_PX, CLAMP_NOWHERE_PX, clamp_offsets
from rodload_cli.main import main


def shifted(root, tmp_path, dx, cameras=(1,)):
    """The calibration with these cameras moved `dx` metres along their own x (all of them:
    the world pose wrong; one: that camera's)."""
    data = json.loads((root / "calib.json").read_text())
    for i in cameras:
        data["cameras"][i]["t"][0] += dx
    data.pop("covariance", None)
    path = tmp_path / f"shifted_{dx}_{len(cameras)}.json"
    path.write_text(json.dumps(data))
    return path


def images(root):
    return [cv2.imread(str(root / f"{v}.png"), cv2.IMREAD_GRAYSCALE) for v in ("left", "right")]


def test_the_clamp_lies_on_the_rod_when_the_calibration_fits(files):  # noqa: F811
    from rodload.vision._centreline import centreline_from_image

    root, _, _ = files
    cameras = load_calibration(root / "calib.json")
    lines = [centreline_from_image(im, view=c.name)
             for c, im in zip(cameras, images(root), strict=True)]
    offsets = clamp_offsets(cameras, lines, np.zeros(3))
    assert max(offsets.values()) < 2.0, offsets  # measured: under a pixel


def test_the_rod_nowhere_near_is_refused_before_the_fit(files, tmp_path):  # noqa: F811
    root, _, _ = files
    cameras = load_calibration(shifted(root, tmp_path, 0.05, cameras=(0, 1)))
    with pytest.raises(CalibrationMismatch, match=r"calibration mismatch: view 'left': the "
                       r"rod lies \d+ px from where the calibration puts its clamp .* in every "
                       r"view"):
        reconstruct(images(root), cameras, length=0.26, clamp_position=(0, 0, 0),
                    clamp_direction=(1, 0, 0))


def test_a_mismatch_is_said_as_one_not_as_a_hidden_tip(files, tmp_path, capsys):  # noqa: F811
    root, _, _ = files

    def run(calib):
        status = main(["reconstruct", "--calib", str(calib), "--left", str(root / "left.png"),
                       "--right", str(root / "right.png"), "-o", str(tmp_path / "p.csv")])
        return status, capsys.readouterr().err

    status, err = run(shifted(root, tmp_path, 0.01, cameras=(0, 1)))  # the world pose wrong
    assert status == 2 and "calibration mismatch: view 'left'" in err, err
    px = float(err.split("the rod lies ")[1].split(" px")[0])
    assert CLAMP_MISMATCH_PX < px  # how far, in pixels
    assert not (tmp_path / "p.csv").exists()
    # one camera wrong: in that view alone it looks like a hidden clamp, and both are said,
    # the mismatch first
    status, err = run(shifted(root, tmp_path, 0.01))
    assert status in (2, 4), err
    message = err.split("error: ", 1)[-1].split("refused: ", 1)[-1]
    assert "calibration mismatch: view 'right'" in message.split(";")[0], err


def test_a_real_partial_view_stays_a_partial_shape(files):  # noqa: F811
    root, curve, _ = files
    cameras = load_calibration(root / "calib.json")
    left, right = images(root)
    tip = cameras[0].project(curve[-1])
    hidden = left.copy()
    x, y = np.round(tip).astype(int)
    hidden[max(y - 120, 0):y + 120, max(x - 120, 0):x + 120] = int(np.median(left))
    with pytest.raises(PartialShapeError) as info:
        rec = reconstruct([hidden, right], cameras, length=0.26, clamp_position=(0, 0, 0),
                          clamp_direction=(1, 0, 0))
        if not rec.complete:
            raise PartialShapeError("; ".join(rec.missing))
    assert not isinstance(info.value, CalibrationMismatch)
    assert CLAMP_NOWHERE_PX > CLAMP_MISMATCH_PX
