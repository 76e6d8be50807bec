"""Mechanics: patch friction with a limit surface, against closed forms worked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import dblquad
from shapely.geometry import Polygon, box

from flatgen import box as flat_box
from gripselect.devices import load_gripper
from gripselect.mechanics import G, ferrari_canny, holding, limit_surface_factor, patch_radius
from gripselect.planner import plan
from gripselect.readers.flatfile import parse_flat

from test_poses import DATA


def mean_radius_rect(a, b):
    """(1/A)∫|r| dA over a 2a × 2b rectangle, by numerical quadrature (the reference)."""
    return dblquad(lambda y, x: math.hypot(x, y), -a, a, -b, b, epsabs=1e-12)[0] / (4 * a * b)


@pytest.mark.parametrize("a,b", [(10, 10), (10, 4), (25, 1)])
def test_patch_radius_rectangle(a, b):
    # ρ is in closed form: to the quadrature's own accuracy, and the same turned and moved
    assert patch_radius(box(-a, -b, a, b)) == pytest.approx(mean_radius_rect(a, b), rel=1e-9)
    from shapely import affinity

    turned = affinity.translate(affinity.rotate(box(-a, -b, a, b), 37.0), 120.0, -45.0)
    assert patch_radius(turned) == pytest.approx(mean_radius_rect(a, b), rel=1e-9)


def test_patch_radius_triangle_hole_and_pieces():
    # a triangle: ∫ over y then x, exact bounds (no indicator), about its centroid
    c = ((0 + 10 + 3) / 3, (0 + 0 + 7) / 3)
    tri = Polygon([(0, 0), (10, 0), (3, 7)])
    f = lambda y, x: math.hypot(x - c[0], y - c[1])  # noqa: E731
    lo = lambda x: 0.0  # noqa: E731
    hi = lambda x: 7 * x / 3 if x <= 3 else 7 * (10 - x) / 7  # noqa: E731
    ref = dblquad(f, 0, 10, lo, hi, epsabs=1e-11)[0] / tri.area
    assert patch_radius(tri) == pytest.approx(ref, rel=1e-8)
    # the same triangle listed clockwise: the orientation does not matter
    assert patch_radius(Polygon([(0, 0), (3, 7), (10, 0)])) == pytest.approx(patch_radius(tri), rel=1e-12)
    # two squares 10 apart: the centroid lies between them, outside both
    two = box(0, 0, 10, 10).union(box(20, 0, 30, 10))
    ref2 = 2 * dblquad(lambda y, x: math.hypot(x - 15, y - 5), 0, 10, 0, 10, epsabs=1e-11)[0] / 200
    assert patch_radius(two) == pytest.approx(ref2, rel=1e-9)
    # a square with a square hole: the annulus' integral is the difference
    holed = box(-10, -10, 10, 10).difference(box(-4, -4, 4, 4))
    outer = dblquad(lambda y, x: math.hypot(x, y), -10, 10, -10, 10, epsabs=1e-11)[0]
    inner = dblquad(lambda y, x: math.hypot(x, y), -4, 4, -4, 4, epsabs=1e-11)[0]
    assert patch_radius(holed) == pytest.approx((outer - inner) / (400 - 64), rel=1e-9)


def test_patch_radius_disk_and_line():
    # disk of radius R: (1/A)∫ r dA = 2R/3
    disk = Polygon([(10 * math.cos(t), 10 * math.sin(t)) for t in np.linspace(0, 2 * math.pi, 721)[:-1]])
    assert patch_radius(disk) == pytest.approx(20 / 3, rel=1e-3)
    # a thin strip of length L is a line contact: ρ → L/4
    assert patch_radius(box(-20, -0.01, 20, 0.01)) == pytest.approx(10, rel=1e-3)


def test_limit_surface_pure_cases():
    caps = [(10.0, 50.0), (10.0, 50.0)]
    assert limit_surface_factor(20.0, 0.0, caps) == pytest.approx(1.0, rel=1e-9)  # 2μF
    assert limit_surface_factor(0.0, 100.0, caps) == pytest.approx(1.0, rel=1e-9)  # 2μFρ
    # two equal ellipses sum to one ellipse twice as big: (f/20)² + (τ/100)² = 1/λ²
    assert limit_surface_factor(12.0, 80.0, caps) == pytest.approx(1 / math.hypot(12 / 20, 80 / 100), rel=1e-6)


def test_limit_surface_factor_searches_one_quadrant_for_the_whole_circle():
    # λ is the least ratio over the whole circle of directions; the search samples only
    # 0° to 90°, where the load is largest.  Against a dense search of the whole circle,
    # on random loads and unequal patches (two ellipses that do not sum to one)
    rng = np.random.default_rng(7)
    theta = np.linspace(0.0, 2 * math.pi, 400_001)
    c, s = np.cos(theta), np.sin(theta)
    for _ in range(60):
        f, tau = rng.uniform(0.0, 30.0), rng.uniform(0.0, 400.0) * rng.integers(0, 2)
        caps = [(rng.uniform(1, 20), rng.uniform(1, 200)) for _ in range(2)]
        if f <= 0 and tau <= 0:
            continue
        h = sum(np.sqrt((fm * c) ** 2 + (mm * s) ** 2) for fm, mm in caps)
        load = f * c + tau * s
        dense = float(np.min(np.where(load > 1e-12, h / np.where(load > 1e-12, load, 1.0), np.inf)))
        assert limit_surface_factor(f, tau, caps) == pytest.approx(dense, rel=1e-6)
        # the sign of either part of the load does not matter
        if f > 0 and tau > 0:
            assert limit_surface_factor(-f, tau, caps) == limit_surface_factor(f, -tau, caps) \
                == limit_surface_factor(f, tau, caps)


PAD = box(-10, -10, 10, 10)
UP = np.array([0.0, 0.0, 1.0])  # the contact frame's z is up: gravity in the contact plane


def test_box_at_centroid_slips_below_mg_over_2mu():
    m, mu = 1.2, 0.5
    g_eff = 1.5 * G  # gravity plus 0.5 g handling, in the worst direction: along gravity
    f_star = m * g_eff / (2 * mu)
    for factor, holds in ((0.98, False), (1.02, True)):
        h = holding((PAD, PAD), np.eye(4), np.zeros(3), m, friction=mu, force=factor * f_star, up=UP)
        assert h.holds is holds
        assert h.safety == pytest.approx(factor, rel=1e-6)
        assert h.force_needed == pytest.approx(f_star, rel=1e-6)


def test_long_bar_off_centre_needs_more_force():
    # held d = 60 mm from its centre of mass along the bar: tangential load m g_eff and a
    # torque m g_eff d about the closing axis; two equal patches → one ellipse with
    # semi-axes 2μF and 2μFρ, so F* = m g_eff / (2μ) · √(1 + (d/ρ)²)
    m, mu, d = 0.8, 0.6, 60.0
    rho = mean_radius_rect(10, 10)
    f_star = m * 1.5 * G / (2 * mu) * math.sqrt(1 + (d / rho) ** 2)
    for factor, holds in ((0.98, False), (1.02, True)):
        h = holding((PAD, PAD), np.eye(4), np.array([d, 0.0, 0.0]), m, friction=mu, force=factor * f_star, up=UP)
        assert h.holds is holds, (factor, h.safety)
        assert h.safety == pytest.approx(factor, rel=1e-3)
    assert f_star > 5 * m * 1.5 * G / (2 * mu)  # the torque, not the weight, decides


def test_no_gravity_direction_means_worst_case():
    m, mu = 1.0, 0.5
    h = holding((PAD, PAD), np.eye(4), np.zeros(3), m, friction=mu, force=100.0, up=None)
    # the load m(g + a) may point anywhere; the worst is in the contact plane
    assert h.force_needed == pytest.approx(m * 1.5 * G / (2 * mu), rel=2e-3)


def test_ferrari_canny():
    # two facing square patches: force closure (ε > 0), and more friction → larger ε
    e1 = ferrari_canny((PAD, PAD), np.eye(4), 30.0, np.zeros(3), 0.3, 50.0)
    e2 = ferrari_canny((PAD, PAD), np.eye(4), 30.0, np.zeros(3), 0.8, 50.0)
    assert 0 < e1 < e2
    # a sliver patch on one side is still closure, but weaker against torsion
    e3 = ferrari_canny((PAD, box(-10, -0.1, 10, 0.1)), np.eye(4), 30.0, np.zeros(3), 0.8, 50.0)
    assert e3 < e2


def test_planned_grasp_slips_when_the_gripper_is_weak(tmp_path):
    # a 60 × 40 × 40 mm steel block (0.754 kg): 2 × 0.8 × F must carry 1.5 g × 0.754 kg
    # = 11.1 N → F* = 6.93 N; the test gripper gives 50 N (holds), a 5 N one slips
    text = (DATA / "test-gripper.toml").read_text()
    weak = tmp_path / "weak.toml"
    weak.write_text(text.replace('grip = "50 N"', 'grip = "5 N"').replace('name = "test-gripper"', 'name = "weak"'))
    part = parse_flat(flat_box(60, 40, 40), units="mm")
    from gripselect.devices import Setup, MATERIALS

    strong = plan(part, gripper=load_gripper(DATA / "test-gripper.toml"), rest_on="-z",
                  setup=Setup(gripper=None, vise=None, material="steel", density=MATERIALS["steel"]))
    assert strong.selection.status == "ok"
    hold = strong.grips[strong.selection.grip - 1].poses[0].holding
    assert hold.mass == pytest.approx(60 * 40 * 40 * 1e-9 * 7850)
    assert hold.force_needed == pytest.approx(hold.mass * 1.5 * G / (2 * 0.8), rel=1e-3)
    failing = plan(part, gripper=load_gripper(weak), rest_on="-z",
                   setup=Setup(gripper=None, vise=None, material="steel", density=MATERIALS["steel"]))
    horizontal = [c for c in failing.candidates if abs(c.axis[2]) < 0.5]
    assert all("slips" in failing.grips[c.id - 1].codes for c in horizontal)
    assert failing.selection.status == "no_grip"
