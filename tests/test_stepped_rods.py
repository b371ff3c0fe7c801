"""Rods of sections: the forward model and the ground truth against known answers."""

import numpy as np
import pytest

import sim
from rodload import Rod, RodSection, kirchhoff_shape_from_tip_wrench
from sim._render import render_radiance

ALU = dict(young_modulus=70e9, shear_modulus=26e9, density=2700.0)


def _stepped_3d():
    """Three sections, EI about 10 : 3 : 1 by radius, the tip tapered."""
    return Rod(sections=[RodSection(0.10, 0.75e-3, 81e9, 32e9, 2000.0),
                         RodSection(0.09, 0.57e-3, 81e9, 32e9, 2000.0),
                         RodSection(0.07, 0.43e-3, 81e9, 32e9, 2000.0, end_radius=0.35e-3)])


@pytest.mark.parametrize("split", [0.3, 0.6])
def test_two_section_cantilever_matches_euler_bernoulli(split):
    # small tip force, no weight: w(L) = P int_0^L (L - x)^2 / EI(x) dx (Euler-Bernoulli)
    length = 0.25
    l1 = split * length
    rod = Rod(sections=[RodSection(l1, 0.8e-3, **ALU), RodSection(length - l1, 0.5e-3, **ALU)])
    ei1, ei2 = rod.bending_stiffness_at([0.0, length])
    force = 0.002
    exact = force * ((length**3 - (length - l1)**3) / (3 * ei1) + (length - l1)**3 / (3 * ei2))
    assert exact < 0.01 * length  # small deflection
    shape = kirchhoff_shape_from_tip_wrench(rod, (0, 0, -force), (0, 0, 0), (0, 0, 0))
    assert -shape.tip_position[2] == pytest.approx(exact, rel=1e-3)
    # the moment at the clamp and the curvature jump at the step: m = P (L - s), u = m / EI
    m = shape.moments(np.array([0.0, l1]))
    assert m[:, 1] == pytest.approx([force * length, force * (length - l1)], rel=1e-4)


def test_a_rod_of_one_section_is_the_uniform_rod():
    uniform = Rod(length=0.26, radius=0.5e-3, young_modulus=81e9, shear_modulus=32e9,
                  density=2000.0)
    split = Rod(sections=[RodSection(0.1, 0.5e-3, 81e9, 32e9, 2000.0),
                          RodSection(0.16, 0.5e-3, 81e9, 32e9, 2000.0)])
    f, m, g = (0, -0.3, -0.5), (0.01, 0, 0.005), (0, 0, -9.81)
    a = kirchhoff_shape_from_tip_wrench(uniform, f, m, g)
    b = kirchhoff_shape_from_tip_wrench(split, f, m, g)
    s = np.linspace(0, 0.26, 50)
    assert np.abs(a.positions(s) - b.positions(s)).max() < 1e-9 * 0.26


@pytest.mark.parametrize("load", [((0.0, -0.3, -0.5), (0.01, 0.0, 0.005)),
                                  ((0.2, 0.4, 0.3), (-0.005, 0.01, 0.0))])
def test_exudyn_matches_the_kirchhoff_solver_on_stepped_3d_rods_with_weight(load):
    rod = _stepped_3d()
    force, moment = (np.array(v) for v in load)
    g = np.array([0.0, 0.0, -9.81])
    ex = sim.solve_rod(rod, force, moment, g, solver="exudyn")
    ki = sim.solve_rod(rod, force, moment, g, solver="kirchhoff")
    s = np.linspace(0, rod.length, 300)
    a, b = ex.at(s), ki.at(s)
    assert np.abs(ex.tip_position - ex.knot_positions[0]).max() > 0.2 * rod.length  # bent
    assert np.abs(a.positions - b.positions).max() < 1e-4 * rod.length
    # the internal moments (paper Eq. (4) with rho A(s)) agree too
    assert np.abs(a.moments - b.moments).max() < 1e-3 * np.abs(b.moments).max()
    # section boundaries are element boundaries
    assert np.isin(rod.section_bounds, ex.knot_s).all()


# -- the estimators on a rod of sections ---------------------------------------------------

from rodload import estimate_tip_wrench, tip_wrench_bound  # noqa: E402

G = np.array([0.0, 0.0, -9.81])
LOAD = (np.array([0.05, -0.12, -0.14]), np.array([0.004, -0.003, 0.002]))


def _three_sections():
    return Rod(sections=[RodSection(0.10, 0.75e-3, 81e9, 32e9, 2000.0),
                         RodSection(0.09, 0.57e-3, 81e9, 32e9, 2000.0),
                         RodSection(0.07, 0.43e-3, 81e9, 32e9, 2000.0)])


@pytest.fixture(scope="module")
def stepped_shape():
    rod = _three_sections()
    return rod, sim.solve_rod(rod, *LOAD, G, solver="exudyn")


def test_no_window_spans_a_section_boundary(stepped_shape):
    rod, eq = stepped_shape
    samples = eq.sample(100)
    est = estimate_tip_wrench(samples.positions, rod, G, method="kirchhoff")
    k = est.window
    s = samples.s
    for i in est.used:  # each used point's window lies within one section
        assert len(set(rod.section_index(s[i - k:i + k + 1]).tolist())) == 1
    # the points next to a boundary get no frame (each section's own ends)
    inner = rod.section_bounds[1:-1]
    near = [int(np.argmin(np.abs(s - b))) for b in inner]
    assert not set(near) & set(est.used.tolist())
    assert len(est.used) < len(s) - 2 * k


@pytest.mark.parametrize("method, tolerance", [("kirchhoff", 0.01), ("model", 1e-4)])
def test_estimators_recover_the_tip_force_of_a_stepped_rod(stepped_shape, method, tolerance):
    rod, eq = stepped_shape
    points = eq.sample(100).positions
    est = estimate_tip_wrench(points, rod, G, method=method)
    force = LOAD[0]
    assert np.linalg.norm(est.force - force) < tolerance * np.linalg.norm(force)
    # a uniform rod of the mean EI (the sections ignored) is far off
    wrong = estimate_tip_wrench(points, rod.uniform_equivalent(), G, method=method)
    assert np.linalg.norm(wrong.force - force) > 0.2 * np.linalg.norm(force)


def test_paper_method_uses_gj_of_each_point(stepped_shape):
    rod, eq = stepped_shape
    points = eq.sample(100).positions
    stiff = rod.scaled("shear_modulus", 2.0)
    a = estimate_tip_wrench(points, rod, G, method="paper")
    b = estimate_tip_wrench(points, stiff, G, method="paper")
    assert not np.allclose(a.wrench, b.wrench)  # GJ tau t enters Eq. (11)
    c = estimate_tip_wrench(points, rod, G, method="kirchhoff")
    d = estimate_tip_wrench(points, stiff, G, method="kirchhoff")
    assert np.allclose(c.wrench, d.wrench)  # the projected balance has no GJ


def test_bound_takes_a_rod_of_sections(stepped_shape):
    rod, _ = stepped_shape
    bound = tip_wrench_bound(rod, 20e-6, *LOAD, G, n_points=100)
    uniform = tip_wrench_bound(rod.uniform_equivalent(), 20e-6, *LOAD, G, n_points=100)
    assert np.all(np.isfinite(bound.std)) and not np.allclose(bound.std, uniform.std)


# -- the renderer: a radius that changes along the rod -------------------------------------


def test_renderer_draws_the_radius_of_each_section():
    f, depth = 1500.0, 0.4
    cam = sim.Camera((241, 241), [[f, 0, 120], [0, f, 120], [0, 0, 1]], (0.0,) * 5, np.eye(3),
                     np.zeros(3))
    rod = Rod(sections=[RodSection(0.03, 1.2e-3, **ALU), RodSection(0.03, 0.6e-3, **ALU)])
    s = np.linspace(0.0, rod.length, 121)
    line = np.stack([np.zeros_like(s), s - 0.03, np.full_like(s, depth)], axis=1)  # image rows
    radius = rod.radius_at(s)
    grey = sim.RenderOptions(noise=False, blur_sigma=0.0, supersampling=8, ambient=1.0,
                             specular=0.0, background=0.2, rod_albedo=0.8)
    coverage = (render_radiance(cam, line, radius, grey) - 0.2) / 0.6
    width = coverage.sum(axis=1)  # pixels covered along each row
    row = lambda y: int(round(120 + f * y / depth))  # noqa: E731
    for y, r in ((-0.02, 1.2e-3), (0.02, 0.6e-3)):  # well inside each section
        expected = 2 * f * r / np.sqrt(depth**2 - r**2)
        assert width[row(y)] == pytest.approx(expected, abs=0.05)
    with pytest.raises(ValueError, match=r"radius: expected a number > 0 or one a centreline "
                                         r"point \(121\)"):
        render_radiance(cam, line, radius[:-1], grey)


def test_radius_along_a_centreline():
    rod = Rod(sections=[RodSection(0.03, 1.2e-3, **ALU), RodSection(0.03, 0.6e-3, **ALU)])
    line = np.stack([np.linspace(0, 0.06, 7), np.zeros(7), np.zeros(7)], axis=1)
    assert sim.radius_along(rod, line) == pytest.approx([1.2e-3] * 3 + [0.6e-3] * 4)
    uniform = Rod(0.06, 1e-3, **ALU)
    assert sim.radius_along(uniform, line) == 1e-3


def test_command_line_estimates_with_a_rod_file_of_sections(tmp_path, capsys):
    import json
    from pathlib import Path

    from rodload_cli.main import main

    rod_file = Path(__file__).parents[1] / "scenarios" / "rods" / "stepped_three.toml"
    shape = tmp_path / "shape.csv"
    assert main(["simulate", "--rod", str(rod_file), "--force", *map(str, LOAD[0]),
                 "--moment", *map(str, LOAD[1]), "-o", str(shape)]) == 0
    rows = [line for line in shape.read_text().splitlines() if not line.startswith("#")]
    points = tmp_path / "points.csv"
    points.write_text("\n".join(",".join(r.split(",")[:4]) for r in rows) + "\n")
    capsys.readouterr()
    assert main(["estimate", "--points", str(points), "--rod", str(rod_file), "--method",
                 "model", "--noise", "1e-6", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.linalg.norm(np.array(out["force"]) - LOAD[0]) < 1e-3 * np.linalg.norm(LOAD[0])
    assert len(out["rod"]["section"]) == 3
