import numpy as np
import pytest

from rodload import PointsFile, points_from_csv, points_to_csv, read_points_file, write_points_file


def _shape(n=20):
    s = np.linspace(0, 0.2, n)
    return np.stack([s, 0.1 * s**2, 0.05 * s**3], -1)


def test_round_trip_keeps_every_field(tmp_path):
    p = _shape()
    pf = PointsFile(p, std=np.full(len(p), 2e-6), complete=False, clamp_position=[0, 0, 0],
                    clamp_direction=[2, 0, 0], length=0.2, missing="the tip: view right",
                    source="test")
    write_points_file(tmp_path / "p.csv", pf)
    back = read_points_file(tmp_path / "p.csv")
    np.testing.assert_array_equal(back.points, p)  # repr() of floats round-trips exactly
    np.testing.assert_array_equal(back.std, pf.std)
    assert back.complete is False and back.frame == "world"
    np.testing.assert_array_equal(back.clamp_direction, [1, 0, 0])  # normalised
    assert back.length == 0.2 and back.missing == "the tip: view right" and back.source == "test"


def test_s_column_is_the_arc_length():
    text = points_to_csv(PointsFile(_shape(), complete=True))
    rows = [line.split(",") for line in text.splitlines() if not line.startswith("#")][1:]
    s = np.array([float(r[0]) for r in rows])
    p = _shape()
    np.testing.assert_allclose(s[-1], np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


@pytest.mark.parametrize("text", ["x,y,z\n1,2,3\n4,5,6\n", "\ufeffX, Y, Z\n1,2,3\n4,5,6\n",
                                  "1,2,3\n4,5,6\n", "s,x,y,z,extra\n0,1,2,3,a\n1,4,5,6,b\n"])
def test_plain_csv_reads_with_nothing_else_known(text):
    pf = points_from_csv(text)
    np.testing.assert_array_equal(pf.points, [[1, 2, 3], [4, 5, 6]])
    assert pf.complete is None and pf.std is None and pf.clamp_position is None


@pytest.mark.parametrize(("text", "match"), [
    ("# rodload points 2\n# frame: world\n# complete: true\nx,y,z\n1,2,3\n", "version 1"),
    ("# rodload points 1\n# complete: true\nx,y,z\n1,2,3\n", "'# frame: ...'"),
    ("# rodload points 1\n# frame: world\n# complete: yes\nx,y,z\n1,2,3\n", "true, false"),
    ("# rodload points 1\n# frame: world\n# complete: true\n# colour: red\nx,y,z\n", "colour"),
    ("# rodload points 1\n# frame: world\n# complete: true\n# clamp_position: 0 0\nx,y,z\n",
     "clamp_position: expected 3 numbers"),
    ("x,y,z\n", "below the header row, got none"),
    ("", "got none"),
    ("a,b,c\n1,2,3\n", r"missing \['x', 'y', 'z'\]"),
    ("x,y,z\n1,2,three\n", "line 2: expected numbers"),
    ("1,2\n", "at least 3 columns"),
])
def test_malformed_text_says_what_was_expected(text, match):
    with pytest.raises(ValueError, match=match):
        points_from_csv(text)


def test_file_errors_name_the_file(tmp_path):
    (tmp_path / "bin.csv").write_bytes(b"\xf4\x00\x81garbage")
    with pytest.raises(ValueError, match=r"bin\.csv: expected a CSV text file.*binary"):
        read_points_file(tmp_path / "bin.csv")
    with pytest.raises(ValueError, match="got a directory"):
        read_points_file(tmp_path)
    with pytest.raises(ValueError, match=r"nope\.csv: cannot read"):
        read_points_file(tmp_path / "nope.csv")
