"""`rodload track`: a rendered sequence through the command line, its series and statuses.

Three frames of a ramping tip wrench (90, 92, 94 % of the image fit test's load) on the
paper's simulated rod, Kirchhoff shapes rendered on the paper rig, the true cameras written
as a calibration in the clamp's frame.
"""

import csv
import shutil

import numpy as np
import pytest

from rodload_cli.main import main

cv2 = pytest.importorskip("cv2")
sim = pytest.importorskip("sim")

ROD_FILE = "scenarios/rods/paper_sim.toml"
FORCE, MOMENT = np.array([0.0, -0.5, -1.0]), np.array([0.02, 0.0, 0.01])
SCALES = (0.90, 0.92, 0.94)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    from rodload import load_rod
    from rodload.vision import CameraSet, save_calibration

    root = tmp_path_factory.mktemp("track")
    rod = load_rod(ROD_FILE)
    rig = sim.load_rig("paper")
    save_calibration(root / "calib.json", CameraSet(rig.camera_set().cameras,
                                                    {"world": "clamp"}))
    for k, a in enumerate(SCALES):
        eq = sim.solve_rod(rod, force=a * FORCE, moment=a * MOMENT, gravity=(0, 0, -9.81),
                           solver="kirchhoff")
        images = sim.render_views(rig, eq.sample(2001).positions, rod.radius, seed=k)
        for name, image in zip(rig.names, images, strict=True):
            (root / "frames" / name).mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(root / "frames" / name / f"frame_{k:03d}.png"), image)
    return root


def track(scene, *extra):
    return main(["track", "--calib", str(scene / "calib.json"), "--rod", ROD_FILE, *extra])


def read_series(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def wrenches(rows):
    keys = ("fx", "fy", "fz", "mx", "my", "mz")
    return (np.array([[float(r[k]) for k in keys] for r in rows]),
            np.array([[float(r[f"std_{k}"]) for k in keys] for r in rows]))


def test_a_sequence_of_frames_is_tracked_into_the_series(scene, tmp_path, capsys):
    out = tmp_path / "series.csv"
    status = track(scene, "--frames", str(scene / "frames"), "--fps", "50", "-o", str(out),
                   "--plot", str(tmp_path / "series.png"))
    captured = capsys.readouterr()
    assert status == 0
    assert captured.out.strip().splitlines()[-1] == "3 frames, every one done and reliable"
    assert captured.err.count("rodload track: frame ") == 3
    assert "frame 2/3 (frame_001.png, t = 0.02 s): reliable, warm" in captured.err
    rows = read_series(out)
    assert [r["name"] for r in rows] == [f"frame_{k:03d}.png" for k in range(3)]
    assert [float(r["time"]) for r in rows] == [0.0, 0.02, 0.04]
    assert [r["warm"] for r in rows] == ["false", "true", "true"]
    assert all(r["reliable"] == "true" and r["exit_status"] == "0" for r in rows)
    w, s = wrenches(rows)
    truth = np.outer(SCALES, np.concatenate([FORCE, MOMENT]))
    print(np.round((w - truth) / s, 2))
    assert np.all(np.abs(w - truth)[:, :3] < 5 * s[:, :3])  # measured at most 2.6 std
    # the moment: measured at most 4.2 std, 0.55 % of it (the warm optimum's offset,
    # test_tracker.py)
    rel = np.linalg.norm((w - truth)[:, 3:], axis=1) / np.linalg.norm(truth[:, 3:], axis=1)
    print("moment error / moment", np.round(rel, 4))
    assert np.all(rel < 0.01)
    assert (tmp_path / "series.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_unreadable_frame_is_a_failed_row_and_the_next_is_tracked(scene, tmp_path,
                                                                      capsys):
    frames = tmp_path / "frames"
    shutil.copytree(scene / "frames", frames)
    (frames / "left" / "frame_001.png").write_bytes(b"not a png")
    times = tmp_path / "times.txt"
    times.write_text("# seconds\n0.0\n0.5\n1.25\n")
    out = tmp_path / "series.csv"
    status = track(scene, "--frames", str(frames), "--times", str(times), "-o", str(out))
    captured = capsys.readouterr()
    assert status == 6
    assert captured.out.strip().splitlines()[-1] == (
        "3 frames: 2 reliable, 0 flagged unreliable, 1 failed (the series says why)")
    rows = read_series(out)
    assert [r["exit_status"] for r in rows] == ["0", "2", "0"]
    assert [float(r["time"]) for r in rows] == [0.0, 0.5, 1.25]
    assert "frame_001.png: not an image file" in rows[1]["reason"]
    assert rows[1]["fx"] == "" and rows[1]["reliable"] == "false"
    assert rows[2]["warm"] == "false" and rows[2]["reliable"] == "true"


def test_videos_give_the_series_of_the_frames(scene, tmp_path, capsys):
    videos = []
    for name in ("left", "right"):
        files = sorted((scene / "frames" / name).iterdir())
        first = cv2.imread(str(files[0]), cv2.IMREAD_GRAYSCALE)
        path = tmp_path / f"{name}.avi"
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), 50,
                                 first.shape[::-1], False)  # lossless
        for f in files:
            writer.write(cv2.imread(str(f), cv2.IMREAD_GRAYSCALE))
        writer.release()
        videos += ["--video", f"{name}={path}"]
    assert track(scene, *videos, "-o", str(tmp_path / "v.csv")) == 0
    assert track(scene, "--frames", str(scene / "frames"), "-o", str(tmp_path / "f.csv")) == 0
    capsys.readouterr()
    v, f = read_series(tmp_path / "v.csv"), read_series(tmp_path / "f.csv")
    assert [r["name"] for r in v] == ["0", "1", "2"] and all(r["time"] == "" for r in v)
    np.testing.assert_allclose(wrenches(v)[0], wrenches(f)[0], rtol=0, atol=1e-12)


@pytest.mark.parametrize(("setup", "message"), [
    ("missing", "--frames: expected a folder .*right for camera 'right' of the calibration "
                r"\(cameras left, right\), got none; folders there: left"),
    ("renamed", "--frames: expected the same file names in every camera's folder .*got "
                "frame_002.png only in .*left; frame_2.png only in .*right"),
    ("times", r"--times: expected one time per frame \(3 frames in .*\), got 2"),
])
def test_bad_input_is_refused_by_its_message(scene, tmp_path, capsys, setup, message):
    import re

    frames = tmp_path / "frames"
    shutil.copytree(scene / "frames", frames)
    extra = []
    if setup == "missing":
        shutil.rmtree(frames / "right")
    elif setup == "renamed":
        (frames / "right" / "frame_002.png").rename(frames / "right" / "frame_2.png")
    else:
        (tmp_path / "t.txt").write_text("0\n1\n")
        extra = ["--times", str(tmp_path / "t.txt")]
    out = tmp_path / "s.csv"
    assert track(scene, "--frames", str(frames), "-o", str(out), *extra) == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert not out.exists()


def test_a_video_per_camera_is_required(scene, tmp_path, capsys):
    status = track(scene, "--video", f"left={tmp_path / 'l.avi'}", "-o", str(tmp_path / "s"))
    assert status == 2
    assert ("--video: expected one per camera of the calibration, got none for right"
            in capsys.readouterr().err)
