"""Pinch sites on thin walls and the starts placed on them (grasp/pinch_starts.py)."""

from __future__ import annotations

import numpy as np
import pytest

from sipcc_drake.grasp.pinch_starts import PinchSettings, pinch_configuration, pinch_sites
from sipcc_drake.grasp.robust_starts import other_starts_of
from sipcc_drake.grasp.sidecar import sidecar_standoff
from sipcc_drake.grasp.starts import PalmSpec

#: m: how far a site may lie from where the wall is (the band's middle over the palm's strip)
SITE_ATOL = 2e-3


def _palm(opening: float | None = 0.07) -> PalmSpec:
    """A palm facing +z in its frame, closing along +x, 0.1 x 0.12 m, opening 0.07 m."""
    return PalmSpec(normal_B=np.array([0.0, 0.0, 1.0]), closing_B=np.array([1.0, 0.0, 0.0]), face_offset=0.1,
                    half_extents=(0.05, 0.06), joints={"close": {}, "far": {}}, opening=opening)


def _cup(radius: float = 0.12, wall: float = 0.003, height: float = 0.15) -> np.ndarray:
    """(N, 3) m: the surfaces of an open cylindrical cup (inner and outer wall, rim, a thick
    base), axis +z, open at the top; 2 mm spacing."""
    angles = np.linspace(0.0, 2 * np.pi, int(2 * np.pi * radius / 2e-3), endpoint=False)
    heights = np.arange(0.0, height, 2e-3)
    a, z = np.meshgrid(angles, heights)
    walls = [np.stack([r * np.cos(a).ravel(), r * np.sin(a).ravel(), z.ravel()], axis=1)
             for r in (radius - wall, radius)]
    rim = np.stack([(radius - wall / 2) * np.cos(angles), (radius - wall / 2) * np.sin(angles),
                    np.full_like(angles, height)], axis=1)
    x, y = np.meshgrid(np.arange(-radius, radius, 2e-3), np.arange(-radius, radius, 2e-3))
    inside = np.hypot(x, y) < radius
    base = [np.stack([x[inside], y[inside], np.full(inside.sum(), h)], axis=1) for h in (0.0, 0.02)]
    return np.vstack(walls + [rim] + base)


def _ball(radius: float = 0.04) -> np.ndarray:
    """(N, 3) m: points on a sphere about the origin."""
    rng = np.random.default_rng(0)
    v = rng.standard_normal((20000, 3))
    return radius * v / np.linalg.norm(v, axis=1, keepdims=True)


def test_a_cup_is_pinched_at_its_rim_from_above_across_the_wall():
    """The four sites of an open cup are its rim from above, closing across the wall, on the
    axes through the centre of mass; each a few mm thick, its lever the cup's radius."""
    points = _cup()
    com = np.array([0.0, 0.0, 0.06])
    sites = pinch_sites(points, com, _palm())
    assert len(sites) == 4
    for site in sites:
        assert site.label.startswith("pinch above/")
        assert site.approach_W == (0.0, 0.0, -1.0)
        offset = np.asarray(site.site_W) - com
        closing = np.asarray(site.closing_W)
        # across the wall: the site lies along the closing axis from the centre of mass
        np.testing.assert_allclose(offset - (offset @ closing) * closing, 0.0, atol=SITE_ATOL)
        # the band's middle over the palm's strip: just inside the wall, which curves away
        assert 0.105 < abs(offset @ closing) < 0.12
        assert 0.003 <= site.thickness <= 0.5 * 0.07
        assert site.lever == pytest.approx(abs(offset @ closing), abs=1e-9)


def test_a_solid_ball_and_an_unknown_opening_have_no_site():
    """A ball's first band reaches across the whole window in every direction, and a hand
    whose opening is unknown gets no site at all."""
    assert pinch_sites(_ball(), np.zeros(3), _palm()) == []
    assert pinch_sites(_cup(), np.array([0.0, 0.0, 0.06]), _palm(opening=None)) == []


def test_a_wall_thicker_than_the_thin_fraction_is_no_site():
    """A 5 cm wall is no pinch for a 7 cm opening at thin_fraction 0.5 (3.5 cm), and is one at 0.9
    (with no clearance asked for)."""
    points, com = _cup(wall=0.05), np.array([0.0, 0.0, 0.06])
    assert pinch_sites(points, com, _palm()) == []
    loose = PinchSettings(thin_fraction=0.9, clearance_fraction=0.0)
    assert pinch_sites(points, com, _palm(), loose)


def test_the_glass_pinch_start_puts_the_palm_above_the_rim_and_comes_first(coarse_glass):
    """The wine glass has a rim: its first pinch start faces down with the palm's centre over the
    site, the fingers open and every link clear of the glass, and it is the robust grasp's first
    other start."""
    prepared, _ = coarse_glass
    setup, palm = prepared.setup, prepared.palm
    sites = pinch_sites(setup.cloud_W.points, setup.com_W, palm)
    assert sites and sites[0].approach_W == (0.0, 0.0, -1.0)
    q = pinch_configuration(setup, palm, sites[0], sidecar_standoff(prepared.robot_defaults))
    names = setup.scene.q_names()
    for joint, value in palm.joints["far"].items():
        assert q[names.index(joint)] == pytest.approx(value, abs=1e-12)
    _, g = setup.distance.deepest_points(q)
    assert float(np.min(g)) > 0.0
    plant = setup.scene.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    X_WB = plant.GetBodyByName("palm").EvalPoseInWorld(context)
    face_W = X_WB.multiply(palm.face_B())
    normal_W = X_WB.rotation().multiply(palm.normal_B)
    np.testing.assert_allclose(normal_W, [0.0, 0.0, -1.0], atol=1e-9)
    np.testing.assert_allclose(face_W[:2], np.asarray(sites[0].site_W)[:2], atol=1e-9)
    assert face_W[2] > float(setup.cloud_W.points[:, 2].max())
    other_setup, other_q, label = other_starts_of(prepared)(1)
    assert label == sites[0].label
    # the same pose in world, whatever base reference its setup measures it about
    other_context = other_setup.scene.plant.CreateDefaultContext()
    other_setup.scene.plant.SetPositions(other_context, other_q)
    X_other = other_setup.scene.plant.GetBodyByName("palm").EvalPoseInWorld(other_context)
    np.testing.assert_allclose(X_other.GetAsMatrix4(), X_WB.GetAsMatrix4(), atol=1e-9)
    assert other_starts_of(prepared)(2)[2] == "far"
