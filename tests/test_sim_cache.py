"""ShapeCache: hits, keys that change with every input, corrupt entries recomputed, no pickle."""

import json
import zipfile

import numpy as np
import pytest

import sim
import sim._cache as cache_module
from rodload import Rod

ROD = Rod(0.26, 0.0005, 81e9, 32e9, 2000.0)
LOADS = dict(force=(0.0, -0.05, 0.02), moment=(0.002, 0.0, -0.001))


def solve(cache, **changes):
    kwargs = {**LOADS, "solver": "kirchhoff", "elements": 32, **changes}
    return sim.solve_rod(ROD, cache=cache, **kwargs)


def test_second_solve_is_a_hit_with_the_same_result(tmp_path):
    cache = sim.ShapeCache(tmp_path / "shapes")
    first = solve(cache)
    second = solve(cache)
    assert (cache.hits, cache.misses, cache.corrupt) == (1, 1, 0)
    assert second.info["cache"] == "hit"
    np.testing.assert_array_equal(first.knot_positions, second.knot_positions)
    np.testing.assert_array_equal(first.sample(20).moments, second.sample(20).moments)
    assert second.rod == ROD and second.solver == "kirchhoff"
    assert len(list((tmp_path / "shapes").glob("*.npz"))) == 1


def test_a_hit_does_not_solve(tmp_path, monkeypatch):
    cache = sim.ShapeCache(tmp_path)
    solve(cache)
    import sim._kirchhoff as kirchhoff

    def boom(*args, **kwargs):
        raise AssertionError("solved although cached")

    monkeypatch.setattr(kirchhoff, "solve_kirchhoff", boom)
    solve(cache)
    assert cache.hits == 1


@pytest.mark.parametrize("change", [
    {"force": (0.0, -0.05, 0.0201)},
    {"moment": (0.002, 0.0, -0.0011)},
    {"gravity": (0.0, 0.0, -9.8)},
    {"elements": 33},
    {"clamp_position": (0.0, 0.0, 1e-9)},
    {"clamp_rotation": np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])},
    {"solver": "exudyn", "elements": 8},
])
def test_every_input_changes_the_key(tmp_path, change):
    cache = sim.ShapeCache(tmp_path)
    solve(cache)
    solve(cache, **change)
    assert (cache.hits, cache.misses) == (0, 2)


def test_rod_and_package_versions_are_in_the_key(tmp_path, monkeypatch):
    cache = sim.ShapeCache(tmp_path)
    base = cache.inputs(ROD, LOADS["force"], LOADS["moment"], (0, 0, -9.81), "kirchhoff",
                        {"knots": 32}, (0, 0, 0), np.eye(3))
    other_rod = cache.inputs(Rod(0.26, 0.0005, 81e9, 32e9, 2001.0), LOADS["force"],
                             LOADS["moment"], (0, 0, -9.81), "kirchhoff", {"knots": 32},
                             (0, 0, 0), np.eye(3))
    assert cache.key(base) != cache.key(other_rod)
    monkeypatch.setattr(cache_module, "_versions", lambda solver: {"numpy": "0.0"})
    newer = cache.inputs(ROD, LOADS["force"], LOADS["moment"], (0, 0, -9.81), "kirchhoff",
                         {"knots": 32}, (0, 0, 0), np.eye(3))
    assert cache.key(base) != cache.key(newer)


def _entry(tmp_path):
    (npz,) = tmp_path.glob("*.npz")
    return npz, npz.with_suffix(".json")


@pytest.mark.parametrize("damage", ["flip_byte", "truncate", "header", "missing_npz",
                                    "swap_arrays"])
def test_corrupt_entry_is_detected_and_recomputed(tmp_path, damage):
    cache = sim.ShapeCache(tmp_path)
    good = solve(cache)
    npz, header = _entry(tmp_path)
    blob = bytearray(npz.read_bytes())
    if damage == "flip_byte":
        blob[len(blob) // 2] ^= 0xFF
        npz.write_bytes(bytes(blob))
    elif damage == "truncate":
        npz.write_bytes(bytes(blob[:100]))
    elif damage == "header":
        header.write_text("{not json")
    elif damage == "missing_npz":
        npz.unlink()
    else:  # valid npz, checksum updated, but the arrays are not a solved shape
        np.savez(npz, knot_s=np.zeros(3), knot_positions=np.zeros((2, 3)),
                 knot_frames=np.zeros((3, 3, 3)))
        h = json.loads(header.read_text())
        import hashlib

        h["sha256"] = hashlib.sha256(npz.read_bytes()).hexdigest()
        header.write_text(json.dumps(h))
    again = solve(cache)
    assert (cache.hits, cache.misses, cache.corrupt) == (0, 2, 1)
    np.testing.assert_allclose(again.knot_positions, good.knot_positions, atol=1e-15)
    solve(cache)  # the entry was rewritten and is good again
    assert cache.hits == 1


def test_entries_hold_plain_arrays_and_a_checksum(tmp_path):
    cache = sim.ShapeCache(tmp_path)
    solve(cache)
    npz, header = _entry(tmp_path)
    with zipfile.ZipFile(npz) as z:
        assert sorted(z.namelist()) == ["knot_frames.npy", "knot_positions.npy", "knot_s.npy"]
    with np.load(npz, allow_pickle=False) as data:
        assert data["knot_frames"].dtype == np.float64
    h = json.loads(header.read_text())
    assert h["key"] == npz.stem and len(h["sha256"]) == 64
    assert h["inputs"]["solver"] == "kirchhoff" and h["inputs"]["rod"]["density"] == 2000.0
