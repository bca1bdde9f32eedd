"""Tests of the independent grasp-result checker on synthetic grasps built here.

The reference grasp: a sphere (radius 5 cm, 0.1 kg) squeezed by three box "links" whose
inner faces are tangent to it on the equator, 120 degrees apart, under gravity; the forces
are a squeeze along the normals plus the least-squares tangential forces that balance it.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from grasp_checker import CheckReport, check_grasp_result, main, sample_surface_lattice

RADIUS = 0.05
MASS = 0.1
GRAVITY = np.array([0.0, 0.0, -9.8])
MU = 0.7
BOX_EXTENTS = (0.01, 0.03, 0.04)  # thickness along the contact normal, width, height; m
CENTRE_W = np.array([0.3, -0.1, 0.4])


def _frame_facing(normal_W: np.ndarray, origin_W: np.ndarray) -> np.ndarray:
    """X_WL whose x axis is normal_W (horizontal) and z axis is world z."""
    x = normal_W / np.linalg.norm(normal_W)
    z = np.array([0.0, 0.0, 1.0])
    y = np.cross(z, x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, y, z])
    X[:3, 3] = origin_W
    return X


def _balancing_forces(points_W: np.ndarray, normals_W: np.ndarray, squeeze: float,
                      push: np.ndarray = np.zeros(3)) -> np.ndarray:
    """Forces (N, 3): squeeze N inward along each normal plus least-squares tangential forces that
    balance the weight and push (N, at the centre)."""
    n = len(points_W)
    forces = -squeeze * normals_W
    columns, tangents = [], []
    for i in range(n):
        t1 = np.cross(normals_W[i], [0.0, 0.0, 1.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(normals_W[i], t1)
        for t in (t1, t2):
            col = np.zeros(6)
            col[:3] = t
            col[3:] = np.cross(points_W[i] - CENTRE_W, t)
            columns.append(col)
            tangents.append((i, t))
    A = np.column_stack(columns)
    rhs = -np.concatenate(
        [forces.sum(axis=0) + MASS * GRAVITY + push, np.cross(points_W - CENTRE_W, forces).sum(axis=0)]
    )
    coeffs, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    for (i, t), c in zip(tangents, coeffs):
        forces[i] += c * t
    return forces


def _write(mesh: trimesh.Trimesh, path: Path) -> str:
    mesh.export(str(path))
    return str(path)


def _reference_result(tmp_path: Path, *, squeeze: float = 2.0, offsets_mm=(0.0, 0.0, 0.0)) -> dict:
    """A balanced three-contact grasp;
    offsets_mm moves each box outward (+) or inward (-) along its normal."""
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=RADIUS)
    box = trimesh.creation.box(extents=BOX_EXTENTS)
    sphere_path = _write(sphere, tmp_path / "sphere.obj")
    box_path = _write(box, tmp_path / "box.obj")
    X_WO = np.eye(4)
    X_WO[:3, 3] = CENTRE_W
    angles = np.radians([0.0, 120.0, 240.0]) + 0.1
    normals = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(3)])
    points = CENTRE_W + RADIUS * normals
    forces = _balancing_forces(points, normals, squeeze)
    links, contacts = [], []
    for i in range(3):
        offset = offsets_mm[i] * 1e-3
        X_WL = _frame_facing(normals[i], points[i] + (BOX_EXTENTS[0] / 2 + offset) * normals[i])
        links.append({"name": f"finger_{i}", "mesh": box_path, "X_WL": X_WL.tolist()})
        contacts.append(
            {
                "link": f"finger_{i}",
                "point_W": points[i].tolist(),
                "normal_W": normals[i].tolist(),
                "force_W": forces[i].tolist(),
                "normal_force": float(-forces[i] @ normals[i]),
                "distance": 0.0,
            }
        )
    net = np.concatenate(
        [forces.sum(axis=0) + MASS * GRAVITY, np.cross(points - CENTRE_W, forces).sum(axis=0)]
    )
    return {
        "schema_version": 1,
        "status": "converged",
        "links": links,
        "self_collision_filtered_pairs": [],
        "object": {"name": "sphere", "mesh": sphere_path, "X_WO": X_WO.tolist(), "mass": MASS,
                   "com_W": CENTRE_W.tolist()},
        "gravity_W": GRAVITY.tolist(),
        "friction": MU,
        "contacts": contacts,
        "metrics": {
            "penetration_m": 0.0,
            "complementarity_gap": 0.0,
            "balance_residual": float(np.linalg.norm(net)),
            "success": True,
        },
    }


@pytest.fixture
def reference(tmp_path: Path) -> dict:
    return _reference_result(tmp_path)


def _categories(report: CheckReport) -> set[str]:
    return report.failure_categories


def test_reference_grasp_passes(reference: dict) -> None:
    """A balanced grasp inside the friction cone with tangent,
    non-penetrating links passes with no failures."""
    report = check_grasp_result(reference)
    assert report.failures == []
    assert report.passed
    assert report.balance_residual < 1e-9
    assert report.min_cone_margin > 0
    assert report.max_contact_distance < 1e-6
    assert report.penetration_m < 1e-6
    assert report.n_force_contacts == 3


def test_reference_grasp_from_json_path(reference: dict, tmp_path: Path) -> None:
    """The checker reads the result from a JSON file path and records that path."""
    path = tmp_path / "result.json"
    path.write_text(json.dumps(reference))
    report = check_grasp_result(path)
    assert report.passed and report.path == str(path)


def test_unbalanced_force_fails_balance(reference: dict) -> None:
    """Scaling one contact force by 1.5 leaves a net force and fails the balance test."""
    bad = copy.deepcopy(reference)
    bad["contacts"][0]["force_W"] = (1.5 * np.asarray(bad["contacts"][0]["force_W"])).tolist()
    bad["contacts"][0]["normal_force"] *= 1.5
    report = check_grasp_result(bad)
    assert not report.passed
    assert "balance" in _categories(report)
    assert {"friction", "penetration", "self_collision"}.isdisjoint(_categories(report))
    assert np.linalg.norm(report.net_force_W) > 0.5


def test_torque_imbalance_fails_balance(reference: dict) -> None:
    """Equal and opposite vertical forces at two contacts keep the net force zero,
    but leave a net torque that fails."""
    bad = copy.deepcopy(reference)
    for i, sign in ((0, 1.0), (1, -1.0)):
        f = np.asarray(bad["contacts"][i]["force_W"])
        bad["contacts"][i]["force_W"] = (f + sign * np.array([0.0, 0.0, 0.3])).tolist()
    report = check_grasp_result(bad)
    assert "balance" in _categories(report)
    assert "friction" not in _categories(report)
    assert np.linalg.norm(report.net_force_W) < 1e-9
    assert np.linalg.norm(report.net_torque_W) > 0.02


def test_force_outside_friction_cone_fails(tmp_path: Path) -> None:
    """A balanced grasp squeezing too lightly
    (tangential > mu * normal) fails the friction cone at every contact."""
    bad = _reference_result(tmp_path, squeeze=0.1)
    report = check_grasp_result(bad)
    assert _categories(report) == {"friction"}
    assert sum(f.startswith("friction: contact") for f in report.failures) == 3
    assert report.min_cone_margin < 0


def test_pulling_force_fails_friction(reference: dict) -> None:
    """A contact force pointing out of the object (the robot pulling) fails as a negative normal force."""
    bad = copy.deepcopy(reference)
    bad["contacts"][2]["force_W"] = (-np.asarray(bad["contacts"][2]["force_W"])).tolist()
    report = check_grasp_result(bad)
    assert any(f.startswith("friction: contact 2") and "normal force" in f for f in report.failures)


def test_contact_away_from_link_fails_distance(tmp_path: Path) -> None:
    """A link 5 mm away from its contact point fails the contact-distance check for that contact only."""
    bad = _reference_result(tmp_path, offsets_mm=(0.0, 5.0, 0.0))
    report = check_grasp_result(bad)
    assert "distance" in _categories(report)
    assert {"balance", "friction", "penetration"}.isdisjoint(_categories(report))
    assert report.contacts[1].distance_to_link == pytest.approx(5e-3, abs=1e-6)
    assert all("contact 1 " in f for f in report.failures if f.startswith("distance"))
    assert "complementarity" in _categories(report)  # 2 N at 5 mm is a gap of 1e-2 N*m


def test_link_pushed_into_object_fails_penetration(tmp_path: Path) -> None:
    """A link pushed 3 mm into the object shows about 3 mm of penetration on that link and fails."""
    bad = _reference_result(tmp_path, offsets_mm=(-3.0, 0.0, 0.0))
    report = check_grasp_result(bad)
    assert "penetration" in _categories(report)
    assert report.link_penetration_m["finger_0"] == pytest.approx(3e-3, abs=3e-4)
    assert report.link_penetration_m["finger_1"] < 1e-6
    assert report.contacts[0].distance_to_link == pytest.approx(-3e-3, abs=1e-6)


def _with_overlapping_links(result: dict, tmp_path: Path, overlap_m: float) -> dict:
    """Add two boxes far from the object whose faces overlap by overlap_m along x."""
    out = copy.deepcopy(result)
    box_path = out["links"][0]["mesh"]
    for name, x in (("extra_a", 0.0), ("extra_b", BOX_EXTENTS[0] - overlap_m)):
        X = np.eye(4)
        X[:3, 3] = [1.0 + x, 1.0, 1.0]
        out["links"].append({"name": name, "mesh": box_path, "X_WL": X.tolist()})
    return out


def test_interpenetrating_links_fail_self_collision(reference: dict, tmp_path: Path) -> None:
    """Two links overlapping by 2 mm fail the self-collision check with about 2 mm depth."""
    bad = _with_overlapping_links(reference, tmp_path, 2e-3)
    report = check_grasp_result(bad)
    assert _categories(report) == {"self_collision"}
    assert report.self_penetration_m["extra_a|extra_b"] == pytest.approx(2e-3, abs=2e-4)


def test_filtered_pair_is_exempt_from_self_collision(reference: dict, tmp_path: Path) -> None:
    """The same overlap between a pair listed in self_collision_filtered_pairs is not a failure."""
    ok = _with_overlapping_links(reference, tmp_path, 2e-3)
    ok["self_collision_filtered_pairs"] = [["extra_b", "extra_a"]]
    report = check_grasp_result(ok)
    assert report.passed, report.failures
    assert "extra_a|extra_b" not in report.self_penetration_m


def test_stale_reported_metrics_fail(reference: dict) -> None:
    """Reported metrics that disagree with the recomputed ones (balance, penetration,
    gap) each fail under metrics."""
    bad = copy.deepcopy(reference)
    bad["metrics"].update(balance_residual=0.5, penetration_m=0.01, complementarity_gap=0.2)
    report = check_grasp_result(bad)
    assert _categories(report) == {"metrics"}
    joined = "\n".join(report.failures)
    for name in ("balance_residual", "penetration_m", "complementarity_gap", "success"):
        assert name in joined


def test_contact_off_object_surface_fails(reference: dict) -> None:
    """A contact point (and its link) moved 5 mm outward off the object surface fails as off the surface."""
    bad = copy.deepcopy(reference)
    n = np.asarray(bad["contacts"][0]["normal_W"])
    bad["contacts"][0]["point_W"] = (np.asarray(bad["contacts"][0]["point_W"]) + 5e-3 * n).tolist()
    X = np.asarray(bad["links"][0]["X_WL"])
    X[:3, 3] += 5e-3 * n
    bad["links"][0]["X_WL"] = X.tolist()
    report = check_grasp_result(bad)
    assert any(f.startswith("distance: contact 0") and "off the object" in f for f in report.failures)
    assert report.contacts[0].distance_to_object == pytest.approx(5e-3, abs=1e-4)


def test_lattice_sampling_covers_triangles_at_spacing() -> None:
    """Every point of a triangle lies within the spacing of a lattice sample."""
    vertices = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, 0.013, 0.0]])
    samples = sample_surface_lattice(vertices, np.array([[0, 1, 2]]), 1e-3)
    rng = np.random.default_rng(0)
    a, b = rng.random((2, 500))
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    probes = a[:, None] * vertices[1] + b[:, None] * vertices[2]
    nearest = np.min(np.linalg.norm(probes[:, None] - samples[None], axis=2), axis=1)
    assert nearest.max() < 1e-3


def test_main_exit_codes(reference: dict, tmp_path: Path) -> None:
    """Run as a command, the checker exits 0 for a passing result,
    1 for a failing one and 2 for a missing file."""
    good = tmp_path / "good.json"
    good.write_text(json.dumps(reference))
    bad_result = copy.deepcopy(reference)
    bad_result["friction"] = 0.05
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(bad_result))
    codes = [main([str(p)]) for p in (good, bad, tmp_path / "missing.json")]
    assert codes == [0, 1, 2]


def test_small_torque_that_the_paper_test_lets_through_fails(reference: dict) -> None:
    """A torque of 1e-3 N*m is under the paper's 1e-2 (L1)
    but over 1e-3 m g L for this 0.1 kg sphere: it fails."""
    bad = copy.deepcopy(reference)
    for i, sign in ((0, 1.0), (1, -1.0)):
        f = np.asarray(bad["contacts"][i]["force_W"])
        bad["contacts"][i]["force_W"] = (f + sign * np.array([0.0, 0.0, 0.012])).tolist()
    report = check_grasp_result(bad)
    assert report.balance_residual < 1e-2  # the paper's test alone would pass
    assert any("torque residual" in f for f in report.failures)
    assert not any("force residual" in f for f in report.failures)


def test_loaded_contact_half_a_millimetre_off_fails(tmp_path: Path) -> None:
    """A loaded contact 0.5 mm from its link fails the 0.2 mm contact distance; 0.1 mm passes."""
    assert not check_grasp_result(_reference_result(tmp_path, offsets_mm=(0.5, 0.0, 0.0))).passed
    report = check_grasp_result(_reference_result(tmp_path, offsets_mm=(0.1, 0.0, 0.0)))
    assert report.passed, report.failures


def test_gap_scales_with_the_load(tmp_path: Path) -> None:
    """With the distance limit widened, 0.5 mm under 2 N still fails the gap of 2e-4 m per newton of load."""
    report = check_grasp_result(_reference_result(tmp_path, offsets_mm=(0.5, 0.5, 0.5)),
                                contact_tolerance=1e-3)
    assert any(f.startswith("complementarity") and "per" not in f and "total normal force" in f
               for f in report.failures)


def test_nothing_held_fails(reference: dict) -> None:
    """A result with no contact at all fails,
    even for an object light enough to pass the paper's balance test."""
    bad = copy.deepcopy(reference)
    bad["object"]["mass"] = 5e-4
    bad["contacts"] = []
    report = check_grasp_result(bad)
    assert report.balance_residual < 1e-2
    assert any("no contact carries force" in f for f in report.failures)


def test_body_with_two_collision_geometries(reference: dict, tmp_path: Path) -> None:
    """A second, distant collision mesh of a finger listed after its real one does not hide the contact."""
    extra = copy.deepcopy(reference["links"][0])
    X = np.asarray(extra["X_WL"])
    X[:3, 3] += np.array([0.0, 0.0, 0.2])
    extra["X_WL"] = X.tolist()
    ok = copy.deepcopy(reference)
    ok["links"].append(extra)
    report = check_grasp_result(ok)
    assert report.passed, report.failures


def test_converged_without_success_fails(reference: dict) -> None:
    """A result whose status says converged while metrics.success is false contradicts itself."""
    bad = copy.deepcopy(reference)
    bad["metrics"]["success"] = False
    report = check_grasp_result(bad)
    assert "metrics" in report.failure_categories


def test_box_edge_pressed_into_a_face_fails_on_its_features(reference: dict, tmp_path: Path) -> None:
    """A box link pressed edge-first 1.3 mm into a flat face: the face inside it is under 1 mm deep
    (the object-side figure passes), but its edge is 1.3 mm in the object and the check fails."""
    result = copy.deepcopy(reference)
    slab = trimesh.creation.box(extents=[0.1, 0.1, 0.1])  # its +x face at x = 0.05 in O = W
    result["object"]["mesh"] = _write(slab, tmp_path / "slab.obj")
    result["object"]["X_WO"] = np.eye(4).tolist()
    edge = trimesh.creation.box(extents=[0.01, 0.02, 0.01])
    result["links"] = [{"name": "edge", "mesh": _write(edge, tmp_path / "edge.obj"), "X_WL": None}]
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    X_WL = np.eye(4)
    X_WL[:3, :3] = [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]]  # 45 degrees about y: an edge leads
    X_WL[0, 3] = 0.05 + 0.005 * np.sqrt(2.0) - 1.3e-3
    result["links"][0]["X_WL"] = X_WL.tolist()
    result["contacts"] = []
    report = check_grasp_result(result)
    assert report.feature_penetration_m == pytest.approx(1.3e-3, abs=1e-6)
    assert report.penetration_m < 1e-3  # the face inside the edge: at most 1.3 / sqrt(2) mm
    assert any("corners and edges" in f for f in report.failures)


def _edge_squeeze(tmp_path: Path, tilt_deg: float) -> dict:
    """A 4 cm cube squeezed on its +x and -x faces by four plates, each contact 0.2 mm from a vertical
    edge; the plate at (+x, +y) turned tilt_deg about that edge toward the +y face (touching it
    only at the edge). Forces: 2 N along the face normals and a quarter of the weight each."""
    h = 0.02
    cube = trimesh.creation.box(extents=[2 * h] * 3)
    plate = trimesh.creation.box(extents=(0.004, 0.01, 0.02))
    cube_path, plate_path = _write(cube, tmp_path / "cube.obj"), _write(plate, tmp_path / "plate.obj")
    links, contacts = [], []
    weight = MASS * 9.8
    for k, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        point = np.array([sx * h, sy * (h - 2e-4), 0.0])
        X_WL = np.eye(4)
        X_WL[:3, 3] = [sx * (h + 0.002), sy * (h - 0.004), 0.0]
        if k == 0 and tilt_deg:
            c, s = np.cos(np.radians(tilt_deg)), np.sin(np.radians(tilt_deg))
            turn = np.eye(4)
            turn[:2, :2] = [[c, -s], [s, c]]
            edge = np.eye(4)
            edge[:3, 3] = [h, h, 0.0]
            X_WL = edge @ turn @ np.linalg.inv(edge) @ X_WL
        links.append({"name": f"plate_{k}", "mesh": plate_path, "X_WL": X_WL.tolist()})
        force = np.array([-sx * 2.0, 0.0, weight / 4])
        contacts.append({"link": f"plate_{k}", "point_W": point.tolist(), "normal_W": [float(sx), 0.0, 0.0],
                         "force_W": force.tolist(), "normal_force": 2.0, "distance": 0.0})
    return {
        "schema_version": 1, "status": "converged", "links": links, "self_collision_filtered_pairs": [],
        "object": {"name": "cube", "mesh": cube_path, "X_WO": np.eye(4).tolist(), "mass": MASS,
                   "com_W": [0.0, 0.0, 0.0]},
        "gravity_W": GRAVITY.tolist(), "friction": MU, "contacts": contacts,
        "metrics": {"penetration_m": 0.0, "complementarity_gap": 0.0, "balance_residual": 0.0,
                    "success": True},
    }


def test_edge_push_from_a_plate_turned_about_the_edge_fails(tmp_path):
    """Four plates flush on a cube's faces, each pushing 0.2 mm from a vertical edge: passes, the force
    0 degrees from each plate's normal is within the cone; turn one plate 45 degrees about its edge
    and its push is 45 degrees from its normal, outside the 35 degree cone: the check fails on edge."""
    flush = check_grasp_result(_edge_squeeze(tmp_path, 0.0), check_self_collision=False)
    assert flush.passed, flush.failures
    assert flush.max_edge_force_angle_deg < np.degrees(np.arctan(MU))
    tilted = check_grasp_result(_edge_squeeze(tmp_path, 45.0), check_self_collision=False)
    assert "edge" in _categories(tilted)
    np.testing.assert_allclose(tilted.max_edge_force_angle_deg, 45.0, atol=2.0)


def _robust(reference: dict, push_N: float = 0.5 * MASS * 9.8) -> dict:
    """The reference grasp as a robust result: scenario "gravity" (its own field) and "+x", a push of
    push_N along +x with the field that balances it at the same contacts; metrics as the solver
    reports a robust grasp's (the scenarios' mean L1 residual, the gap summed over them)."""
    result = copy.deepcopy(reference)
    points = np.array([c["point_W"] for c in result["contacts"]])
    normals = np.array([c["normal_W"] for c in result["contacts"]])
    scenarios = []
    for name, push in (("gravity", np.zeros(3)), ("+x", np.array([push_N, 0.0, 0.0]))):
        forces = _balancing_forces(points, normals, 2.0, push)
        contacts = [dict(c, force_W=f.tolist(), normal_force=float(-f @ n))
                    for c, f, n in zip(result["contacts"], forces, normals)]
        scenarios.append({"name": name, "wrench_W": [*push, 0.0, 0.0, 0.0], "contacts": contacts})
    result["robust"] = {"n_scenarios": 2, "scenarios": scenarios}
    return result


def test_robust_result_passes_with_every_scenario_balanced(reference: dict) -> None:
    """Each load scenario's field balances the weight plus its push: (h) passes and reports both."""
    report = check_grasp_result(_robust(reference))
    assert report.failures == []
    assert [sc.name for sc in report.scenarios] == ["gravity", "+x"]
    assert max(sc.balance_residual for sc in report.scenarios) < 1e-9


def test_robust_scenario_without_its_push_fails_balance(reference: dict) -> None:
    """A "+x" field that balances the weight alone leaves the push unbalanced: a balance failure
    naming the scenario, though the gravity field is fine."""
    bad = _robust(reference)
    bad["robust"]["scenarios"][1]["contacts"] = copy.deepcopy(bad["robust"]["scenarios"][0]["contacts"])
    report = check_grasp_result(bad)
    assert any(f.startswith("balance: scenario '+x'") for f in report.failures), report.failures
    assert not any("scenario 'gravity'" in f for f in report.failures)
    np.testing.assert_allclose(report.scenarios[1].force_residual, 0.5 * MASS * 9.8, rtol=1e-9)


def test_robust_scenario_force_outside_its_cone_fails(reference: dict) -> None:
    """A scenario's contact force with more tangential force than mu allows fails friction."""
    bad = _robust(reference)
    contact = bad["robust"]["scenarios"][1]["contacts"][0]
    n = np.asarray(contact["normal_W"])
    tangent = np.cross(n, [0.0, 0.0, 1.0])
    contact["force_W"] = (-1.0 * n + 0.9 * tangent / np.linalg.norm(tangent)).tolist()
    report = check_grasp_result(bad)
    assert any(f.startswith("friction: scenario '+x': contact 0") for f in report.failures), report.failures

def test_a_robust_results_gap_sums_every_scenarios_contacts(reference: dict) -> None:
    """A robust result reports the gap over the sum of its scenarios' normal forces while
    `contacts` is the gravity field alone: the reported gap is compared with the sum over
    robust.scenarios[].contacts, and a stale one still fails."""
    robust = copy.deepcopy(reference)
    pushed = copy.deepcopy(robust["contacts"])
    for c in pushed:
        c["distance"] = 1e-4
    robust["robust"] = {"scenarios": [{"name": "gravity", "contacts": robust["contacts"]},
                                      {"name": "+x", "contacts": pushed}]}
    gap = sum(c["normal_force"] * 1e-4 for c in pushed)
    robust["metrics"]["complementarity_gap"] = gap
    report = check_grasp_result(robust)
    assert report.failures == []
    robust["metrics"]["complementarity_gap"] = 3.0 * gap
    assert any("complementarity_gap" in f for f in check_grasp_result(robust).failures)
