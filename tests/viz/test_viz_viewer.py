"""Tests of GraspViewer, write_result_html and sipcc-view against a headless Meshcat (no browser)."""

from __future__ import annotations

import json
import logging
import re

import numpy as np
import pytest
from pydrake.geometry import Meshcat
from viz_helpers import CASE, prepared_case, small_solve

from apps import sipcc_view
from sipcc_drake.grasp import solve_grasp
from sipcc_drake.grasp.case import prepare_case
from sipcc_drake.viz import GraspFrame, GraspViewer, ViewerSettings, write_result_html


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat()


def carrying_frame(q, n=6):
    """A frame with n index points on a ring, half of them carrying force."""
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    points = 0.063 * np.column_stack([np.cos(angles), np.sin(angles), np.zeros(n)])
    carrying = np.arange(n) % 2 == 0
    normal = -3.0 * points / 0.063 * carrying[:, None]
    friction = np.tile([0.0, 0.0, 1.5], (n, 1)) * carrying[:, None]
    return GraspFrame(q, points, carrying, normal, friction, label="K 7  TEST", k=7)


def test_viewer_draws_robot_object_and_frame_parts(meshcat):
    """The robot's bodies, the object and a frame's points, arrows and label appear at their Meshcat paths."""
    pc = prepared_case()
    viewer = GraspViewer(pc.setup, meshcat=meshcat)
    assert viewer.url.startswith("http://")
    for body in ("palm", "a_distal", "c_proximal"):
        assert meshcat.HasPath(f"/sipcc/robot/{body}/0"), body
    assert meshcat.HasPath("/sipcc/object")
    viewer.draw(carrying_frame(pc.q_start))
    for part in ("idle_points", "carrying_points", "normal_forces", "friction_forces", "label"):
        assert meshcat.HasPath(f"/sipcc/frame/{part}"), part
    assert viewer.force_scale == pytest.approx(0.4 * 0.126 / np.hypot(3.0, 1.5), rel=1e-3)
    viewer.draw(GraspFrame.pose_only(pc.q_start))  # replaces the frame: nothing left to draw
    assert not meshcat.HasPath("/sipcc/frame/carrying_points")


def test_callback_never_raises_and_never_stops(meshcat, caplog):
    """A callback fed garbage logs the failure and returns None (which does not stop the solver)."""
    viewer = GraspViewer(prepared_case().setup, meshcat=meshcat)
    with caplog.at_level(logging.ERROR, logger="sipcc_drake.viz.meshcat_view"):
        assert viewer.callback(None, object()) is None
        assert viewer.callback("x", 3) is None
    assert sum("visualization failed" in r.message for r in caplog.records) == 1
    assert viewer.frames == []


def test_results_identical_with_and_without_viewer(meshcat):
    """The viewer's callback changes nothing in the solve: same q, index points, forces and history.

    Each solve gets a freshly prepared case: the distance queries remember earlier answers and
    seeds, so a second solve on the same setup may take other (equally exact) code paths, which
    on some CPUs round otherwise. From the same state, the same computation gives the same bits."""
    settings = prepared_case().solver_settings(max_iters=2)
    pc = prepare_case(CASE)
    plain = solve_grasp(pc.setup, pc.q_start, oracle="LSO", settings=settings)
    pc = prepare_case(CASE)
    viewer = GraspViewer(pc.setup, meshcat=meshcat)
    viewer.start_recording()
    drawn = solve_grasp(pc.setup, pc.q_start, oracle="LSO", settings=settings, callback=viewer.callback)
    viewer.stop_and_publish_recording()
    assert len(viewer.frames) == drawn.sipcc.iterations == viewer.num_recorded_frames
    assert np.array_equal(plain.q, drawn.q)
    assert np.array_equal(plain.sipcc.index_points, drawn.sipcc.index_points)
    assert np.array_equal(plain.sipcc.forces, drawn.sipcc.forces)
    assert [r.merit for r in plain.sipcc.history] == [r.merit for r in drawn.sipcc.history]
    assert plain.status == drawn.status


def test_recording_keeps_a_group_per_frame(meshcat):
    """While recording, each frame gets its own group, so the animation can switch between them."""
    pc, result, frames = small_solve()
    viewer = GraspViewer(pc.setup, meshcat=meshcat)
    viewer.start_recording()
    viewer.draw_start(pc.q_start)
    viewer.draw(carrying_frame(result.q))
    viewer.draw_result(result)
    viewer.stop_and_publish_recording()
    assert viewer.num_recorded_frames == 3
    assert meshcat.HasPath("/sipcc/frames/0001/carrying_points")
    assert meshcat.HasPath("/sipcc/frames/0002/label")
    html = viewer.static_html()
    assert html.lstrip().lower().startswith("<!doctype html") and len(html) > 1_000_000


def _self_contained(html: str) -> bool:
    return not re.search(r"<(script|link)[^>]+(src|href)=[\"']?https?://", html, re.IGNORECASE)


def test_write_result_html_from_result_and_from_json(tmp_path):
    """write_result_html writes a self-contained page of over 1 MB from a GraspResult and from its JSON."""
    pc, result, frames = small_solve()
    from_result = write_result_html(result, tmp_path / "a" / "result.html", frames=frames)
    from_json = write_result_html(result.to_json(), tmp_path / "json.html",
                                  settings=ViewerSettings(force_scale=0.01))
    for path in (from_result, from_json):
        html = path.read_text()
        assert path.stat().st_size > 1_000_000
        assert "<html" in html[:500].lower() and _self_contained(html)


def test_sipcc_view_exit_codes(tmp_path, capsys):
    """sipcc-view exits 2 naming the problem for a missing, invalid or incomplete file; 0 writing HTML."""
    _, result, _ = small_solve()
    assert sipcc_view.main([str(tmp_path / "missing.json")]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("{not json")
    assert sipcc_view.main([str(tmp_path / "bad.json")]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    data = result.to_json()
    del data["contacts"]
    (tmp_path / "short.json").write_text(json.dumps(data))
    assert sipcc_view.main([str(tmp_path / "short.json")]) == 2
    assert "contacts" in capsys.readouterr().err
    (tmp_path / "ok.json").write_text(json.dumps(result.to_json()))
    out = tmp_path / "ok.html"
    assert sipcc_view.main([str(tmp_path / "ok.json"), "--html", str(out)]) == 0
    assert out.stat().st_size > 1_000_000 and str(out) in capsys.readouterr().out


def test_guard_points_are_drawn_only_when_there_are_some(meshcat):
    """A frame's guard points appear at frame/guard_points; a frame without guards draws none there."""
    pc = prepared_case()
    viewer = GraspViewer(pc.setup, meshcat=meshcat)
    frame = carrying_frame(pc.q_start)
    viewer.draw(frame)
    assert not meshcat.HasPath("/sipcc/frame/guard_points")
    frame.guards_W = 0.07 * np.eye(3)
    viewer.draw(frame)
    assert meshcat.HasPath("/sipcc/frame/guard_points")
