"""The JSON result (docs/result_schema.md) and one full solve checked by the independent checker."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from grasp_paths import REPO, load_checker

from sipcc_drake.grasp.solve import solve_grasp

SCHEMA_DOC = REPO / "docs" / "result_schema.md"
IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _section(text: str, heading: str) -> str:
    start = text.index(heading)
    rest = text[start + len(heading) :]
    end = re.search(r"^#{2,3} ", rest, flags=re.M)
    return rest[: end.start()] if end else rest


def _table_rows(section: str) -> list[list[str]]:
    rows = []
    for line in section.splitlines():
        if line.startswith("|") and not set(line) <= set("|- "):
            rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows[1:]  # without the header


def _ticks(cell: str) -> list[str]:
    return [t for t in re.findall(r"`([^`]*)`", cell) if IDENT.match(t)]


def documented_schema() -> dict:
    """Field names read from docs/result_schema.md: top level, nested objects, contacts, metrics, history."""
    text = SCHEMA_DOC.read_text()
    top, nested, values = [], {}, {}
    for field, kind, meaning in (r[:3] for r in _table_rows(_section(text, "## Top-level fields"))):
        names = _ticks(field)
        top += names
        if kind in ("object", "list") and names and _ticks(meaning):
            nested[names[0]] = _ticks(meaning)
        elif kind == "str" and _ticks(meaning):
            values[names[0]] = _ticks(meaning)
    contacts = [_ticks(r[0])[0] for r in _table_rows(_section(text, "### `contacts[]`"))]
    metrics = [_ticks(r[0])[0] for r in _table_rows(_section(text, "### `metrics`"))]
    history = _ticks(_section(text, "### `history[]`").replace("\n", " "))
    return {
        "top": top,
        "nested": nested,
        "values": values,
        "contacts": contacts,
        "metrics": metrics,
        "history": history,
    }


def assert_schema(data: dict) -> None:
    """Every documented field is present with a plausible type."""
    schema = documented_schema()
    missing = [f for f in schema["top"] if f not in data]
    assert not missing, f"top-level fields missing: {missing}"
    for field, keys in schema["nested"].items():
        items = data[field] if isinstance(data[field], list) else [data[field]]
        for item in items:
            assert not [k for k in keys if k not in item], (
                f"{field}: missing {[k for k in keys if k not in item]}"
            )
    for field, allowed in schema["values"].items():
        if field == "status":
            assert data[field] in allowed
    for contact in data["contacts"]:
        assert not [k for k in schema["contacts"] if k not in contact]
    assert not [k for k in schema["metrics"] if k not in data["metrics"]]
    assert len(data["history"]) == data["iterations"] > 0
    for record in data["history"]:
        missing = [k for k in schema["history"] if k not in record]
        assert not missing, f"history records lack {missing}"
    assert data["schema_version"] == 1


def assert_consistent(data: dict) -> None:
    """Poses are rigid transforms, vectors have their sizes, contacts name known links."""
    assert len(data["q_names"]) == len(data["q_vector"])
    assert set(data["q"]) <= set(data["q_names"])
    discretization = data["settings"]["grasp"]["discretization"]  # new names and, kept, the first ones
    assert discretization["cloud_res"] == discretization["cloud_spacing"] > 0
    assert discretization["sdf_res"] == discretization["sdf_resolution"] > 0
    for link in data["links"]:  # X_WG (Drake's name for the mesh frame) is X_WL under its first name
        assert link["X_WG"] == link["X_WL"]
    for X in [data["object"]["X_WO"]] + [link["X_WG"] for link in data["links"]]:
        X = np.array(X)
        assert X.shape == (4, 4)
        np.testing.assert_allclose(X[3], [0, 0, 0, 1])
        np.testing.assert_allclose(X[:3, :3] @ X[:3, :3].T, np.eye(3), atol=1e-9)
    assert np.linalg.norm(data["base"]["quaternion_wxyz"]) == pytest.approx(1.0)
    assert len(data["base"]["position"]) == 3 and len(data["base"]["rpy"]) == 3
    names = [link["name"] for link in data["links"]]
    assert len(set(names)) == len(names)
    assert all(c["link"] in names for c in data["contacts"])
    for c in data["contacts"]:
        assert c["normal_force"] == pytest.approx(-np.dot(c["force_W"], c["normal_W"]), abs=1e-9)
        assert np.linalg.norm(c["normal_W"]) == pytest.approx(1.0, abs=1e-6)
    assert data["gravity_W"] == [0.0, 0.0, -9.8]
    assert data["object"]["mass"] > 0 and len(data["object"]["com_W"]) == 3
    assert data["n_cloud_points"] > 0
    assert data["avg_index_points"] >= data["avg_active_index_points"] >= 0
    m = data["metrics"]
    assert m["success"] == (
        m["penetration_m"] < 1e-3 and m["complementarity_gap"] < 1e-2 and m["balance_residual"] < 1e-2
    )


def strict_json(data: dict) -> dict:
    """The dict written as strict JSON (no NaN or inf) and read back."""
    return json.loads(json.dumps(data, allow_nan=False))


def test_schema_doc_parses():
    """The schema document yields the fields the issue requires (a guard on the parser itself)."""
    schema = documented_schema()
    for field in (
        "status",
        "time_s",
        "iterations",
        "robot",
        "q",
        "links",
        "object",
        "gravity_W",
        "friction",
        "contacts",
        "metrics",
        "history",
        "settings",
        "n_cloud_points",
        "avg_index_points",
        "avg_active_index_points",
    ):
        assert field in schema["top"]
    assert schema["nested"]["links"] == ["name", "mesh", "X_WG", "X_WL", "body", "geometry", "sdf_resolution"]
    assert schema["nested"]["robot"] == ["name", "urdf", "package_paths", "parsed_urdf"]
    assert {"point_W", "normal_W", "force_W", "distance", "link"} <= set(schema["contacts"])
    assert {"penetration_m", "complementarity_gap", "balance_residual"} <= set(schema["metrics"])
    assert "k" in schema["history"] and len(schema["history"]) >= 10


def test_converged_wineglass_passes_the_independent_checker(glass_solve):
    """The wine glass from the close start (paper resolution, LSO) converges and the checker passes it."""
    _, result, data = glass_solve
    assert result.status == "converged" and result.converged, data["reason"]
    report = load_checker()(strict_json(data))
    assert report.passed, report.failures
    assert len(data["contacts"]) >= 3  # a three-finger hold, not one lucky point


def test_converged_json_has_every_documented_field(glass_solve):
    """The converged result carries every field of docs/result_schema.md, consistently, as strict JSON."""
    data = strict_json(glass_solve[2])
    assert_schema(data)
    assert_consistent(data)
    assert data["contacts"], "a converged grasp has contacts"
    assert data["settings"]["oracle"] == "LSO" and data["settings"]["case"]["object"] == "wineglass"


def test_contacts_on_one_link_are_a_millimetre_apart(glass_solve):
    """Index points carrying force on the same link are at least 1 mm apart (the exchange's separation)."""
    by_link = {}
    for c in glass_solve[2]["contacts"]:
        by_link.setdefault(c["link"], []).append(c["point_W"])
    for points in by_link.values():
        p = np.array(points)
        d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(len(p))
        assert d.min() >= 1e-3 - 1e-12


def test_unconverged_json_is_complete_and_strict(coarse_sphere):
    """A one-iteration run is not converged, yet its JSON has every documented field and no NaN."""
    prepared, _ = coarse_sphere
    result = solve_grasp(prepared.setup, prepared.q_start, settings=prepared.solver_settings(max_iters=1))
    assert not result.converged and result.status == "max_iterations"
    data = result.to_json()
    text = json.dumps(data, allow_nan=False)  # raises on NaN or inf
    assert "NaN" not in text and "Infinity" not in text
    data = json.loads(text)
    assert_schema(data)
    assert_consistent(data)
    assert data["iterations"] == 1 and not data["metrics"]["success"]
    assert all(v is None or math.isfinite(v) for v in data["timings"].values())
