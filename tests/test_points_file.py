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


# --- separators, units, invalid rows ----------------------------------------------------------

@pytest.mark.parametrize("sep", [",", ";", "\t", " ", "  ", ", ", "; ", " \t"])
@pytest.mark.parametrize("header", ["x{0}y{0}z\n", "s{0}x{0}y{0}z{0}std\n", ""])
def test_comma_semicolon_tab_or_space_separated_read_alike(sep, header):
    cols = header.format("|").strip().split("|") if header else ["x", "y", "z"]
    values = {"s": (0, 1), "x": (1, 4), "y": (2, 5), "z": (3, 6), "std": (1e-6, 2e-6)}
    rows = [sep.join(str(values[c][i]) for c in cols) for i in range(2)]
    pf = points_from_csv(header.format(sep) + "\n".join(rows) + "\n")
    np.testing.assert_array_equal(pf.points, [[1, 2, 3], [4, 5, 6]])
    assert pf.notes == ()
    if "std" in cols:
        np.testing.assert_array_equal(pf.std, [1e-6, 2e-6])


def test_a_versioned_file_with_semicolons_keeps_its_header_block():
    text = ("# rodload points 1\n# frame: world\n# complete: false\n# missing: the tip\n"
            "s;x;y;z;std\n0;1;2;3;1e-6\n1;4;5;6;2e-6\n")
    pf = points_from_csv(text)
    assert pf.complete is False and pf.missing == "the tip"
    np.testing.assert_array_equal(pf.points, [[1, 2, 3], [4, 5, 6]])


def test_an_unknown_separator_is_named_with_those_read():
    with pytest.raises(ValueError, match=r"line 1: expected columns x, y, z in the header row .*"
                                         r"header read as whitespace-separated: \['x\|y\|z'\]; "
                                         r"columns are separated by commas, semicolons, tabs or "
                                         r"spaces"):
        points_from_csv("x|y|z\n1|2|3\n")


@pytest.mark.parametrize(("header", "factor", "said"), [
    ("x [mm],y [mm],z [mm]", 1e-3, "x, y, z in mm"),
    ("x (mm),y (mm),z (mm)", 1e-3, "x, y, z in mm"),
    ("X [MM], Y [MM], Z [MM]", 1e-3, "x, y, z in MM"),
    ("x[cm],y[cm],z[cm]", 1e-2, "x, y, z in cm"),
    ("x [um],y [µm],z [um]", 1e-6, "x, z in um; y in µm"),
    ("x [m],y [m],z [m]", 1.0, None),
    ("s [mm],x [m],y,z", 1.0, None),  # s is never read: its unit changes nothing
])
def test_units_in_the_header_are_converted_to_metres(header, factor, said):
    pf = points_from_csv(header + "\n1,2,3\n4,5,6\n" if not header.startswith("s")
                         else header + "\n0,1,2,3\n9,4,5,6\n")
    np.testing.assert_allclose(pf.points, np.array([[1, 2, 3], [4, 5, 6]]) * factor,
                               rtol=1e-15)
    if said:
        assert pf.notes == (f"{said} (the header row's units): converted to metres",)
    else:
        assert pf.notes == ()


def test_the_std_columns_unit_is_converted_too():
    pf = points_from_csv("x [mm],y [mm],z [mm],std [um]\n1,2,3,4\n4,5,6,7\n")
    np.testing.assert_allclose(pf.std, [4e-6, 7e-6], rtol=1e-15)
    assert pf.notes == ("x, y, z in mm; std in um (the header row's units): converted to "
                        "metres",)


@pytest.mark.parametrize("header", ["x [ft],y,z", "x,y,z (inches)", "x [],y,z"])
def test_an_unknown_unit_is_refused_with_the_forms_taken(header):
    with pytest.raises(ValueError, match=r"line 1: column '.*': expected a length unit of m, "
                                         r"cm, mm or um \(e\.g\. 'x', 'x \[m\]', 'x \[mm\]' or "
                                         r"'x \(mm\)'\), got '"):
        points_from_csv(header + "\n1,2,3\n")


def _with_rows(rows: dict[int, str], n: int = 30, header: str = "x,y,z\n") -> str:
    """A CSV of n points, row i (0-based, below the header) replaced by rows[i]."""
    lines = [rows.get(i, f"{i},{i * 0.1},0") for i in range(n)]
    return header + "\n".join(lines) + "\n"


@pytest.mark.parametrize(("row", "message"), [
    ("nan,1,2", r"line 22: expected finite numbers in columns x, y, z, got \['nan', '1', '2'\]"),
    ("1,inf,2", r"line 22: expected finite numbers in columns x, y, z, got \['1', 'inf', '2'\]"),
    ("1,,2", r"line 22: expected numbers in columns x, y, z, got \['1', '', '2'\]"),
    ("1,2", r"line 22: expected at least 3 columns, got 2 \(read as comma-separated"),
])
def test_an_invalid_row_is_named_by_its_line(row, message):
    with pytest.raises(ValueError, match=message + r".*\(drop_invalid_rows=True leaves such "
                                                   r"rows out\)"):
        points_from_csv(_with_rows({20: row}))


def test_a_decimal_comma_is_named():
    with pytest.raises(ValueError, match=r"line 2: expected numbers in columns x, y, z, got "
                                         r"\['1,5', '2', '3'\]; a decimal comma\? expected a "
                                         r"decimal point"):
        points_from_csv("x;y;z\n1,5;2;3\n")


def test_line_numbers_count_the_header_block_and_blank_lines():
    text = "# rodload points 1\n# frame: world\n# complete: true\nx,y,z\n0,0,0\n\n1,nan,0\n"
    with pytest.raises(ValueError, match="line 7: expected finite numbers"):
        points_from_csv(text)


def test_drop_invalid_rows_leaves_them_out_and_counts_them():
    text = _with_rows({3: "nan,1,2", 20: "1,,2", 25: "1,2"})
    pf = points_from_csv(text, drop_invalid_rows=True)
    assert len(pf.points) == 27 and not np.isnan(pf.points).any()
    np.testing.assert_array_equal(pf.points[:3, 0], [0, 1, 2])
    np.testing.assert_array_equal(pf.points[3, 0], 4)
    assert pf.notes == ("dropped 3 invalid rows of 30 (lines 5, 22, 27; the first, line 5: "
                        "expected finite numbers in columns x, y, z, got ['nan', '1', '2'])",)
    one = points_from_csv(_with_rows({3: "nan,1,2"}), drop_invalid_rows=True)
    assert one.notes == ("dropped 1 invalid row of 30 (line 5: expected finite numbers in "
                         "columns x, y, z, got ['nan', '1', '2'])",)


def test_drop_invalid_rows_drops_the_std_with_its_row_and_lists_at_most_ten_lines():
    rows = {i: "nan,0,0,1e-6" for i in range(0, 24, 2)}
    text = _with_rows(rows, header="x,y,z,std\n").replace(",0\n", ",0,3e-6\n")
    pf = points_from_csv(text, drop_invalid_rows=True)
    assert len(pf.points) == len(pf.std) == 18 and (pf.std == 3e-6).all()
    assert pf.notes[0].startswith("dropped 12 invalid rows of 30 (lines 2, 4, 6, 8, 10, 12, 14, "
                                  "16, 18, 20, ...; the first, line 2: ")


def test_every_row_invalid_is_an_error_even_when_dropping():
    with pytest.raises(ValueError, match=r"got none valid: all 2 rows are invalid \(line 2: "):
        points_from_csv("x,y,z\nnan,1,2\n1,2\n", drop_invalid_rows=True)


def test_a_plain_file_reads_with_no_notes(tmp_path):
    pf = read_points_file(_write(tmp_path, _with_rows({})))
    assert pf.notes == () and len(pf.points) == 30


def _write(tmp_path, text):
    path = tmp_path / "p.csv"
    path.write_text(text)
    return path
