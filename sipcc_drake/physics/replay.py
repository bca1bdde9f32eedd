"""An HTML replay of a Drake hold check: Meshcat's recording of the run, as one offline page.

The settle and then each push (every push restarts from the settled state; the recording plays
them one after the other) are recorded by a MeshcatVisualizer and exported with StaticHtml
(viewer and assets inline, works offline). Contact forces are drawn by Drake's ContactVisualizer.
This module is the only part of sipcc_drake.physics that imports Meshcat.
"""

from __future__ import annotations

import logging
from pathlib import Path

from sipcc_drake.errors import InputError
from sipcc_drake.physics.drake_engine import run_hold
from sipcc_drake.physics.scene import HoldScene, scene_from_result
from sipcc_drake.physics.settings import HoldSettings

logger = logging.getLogger(__name__)


def run_hold_with_html(
    scene: HoldScene | dict, settings: HoldSettings, html_path: Path, *, feed_forward: bool, push: bool
) -> dict:
    """run_hold (Drake) with a Meshcat recording, written to html_path; returns run_hold's dict."""
    if isinstance(scene, dict):
        scene = scene_from_result(scene)
    from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
    from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams

    drake_logger = logging.getLogger("drake")
    level = drake_logger.level
    drake_logger.setLevel(logging.WARNING)  # its "listening at" notice would mislead: nobody listens
    try:
        meshcat = Meshcat()
    finally:
        drake_logger.setLevel(level)
    visualizers = []

    def visualize(builder, plant, scene_graph):
        params = MeshcatVisualizerParams(publish_period=settings.drake_record_dt_s, role=Role.kIllustration)
        visualizers.append(MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params))
        contact_params = ContactVisualizerParams(
            publish_period=settings.drake_record_dt_s, newtons_per_meter=20.0
        )
        ContactVisualizer.AddToBuilder(builder, plant, meshcat, contact_params)

    def on_simulator(phase, simulator):
        if phase == "start":
            visualizers[0].StartRecording()
        else:
            visualizers[0].StopRecording()
            visualizers[0].PublishRecording()

    data = run_hold(
        scene, settings, feed_forward=feed_forward, push=push, visualize=visualize, on_simulator=on_simulator
    )
    _frame_camera(meshcat, scene)
    html_path = Path(html_path)
    try:
        html_path.parent.mkdir(parents=True, exist_ok=True)
        html_path.write_text(meshcat.StaticHtml())
    except OSError as e:
        raise InputError(f"cannot write {html_path}: {e}", field="html_path") from e
    data.setdefault("notes", []).append(f"HTML replay written to {html_path}")
    return data


def _frame_camera(meshcat, scene: HoldScene) -> None:
    """Aim at the object's centre of mass from beside and above, at three times its bounding radius."""
    import numpy as np
    import trimesh

    mesh = trimesh.load(str(scene.object.mesh_path), force="mesh")
    radius = max(0.5 * float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0])), 0.02)
    target = scene.object.com_W
    view_from = np.array([1.0, -1.0, 0.6]) / np.linalg.norm([1.0, -1.0, 0.6])
    meshcat.SetCameraPose(target + 3.0 * radius * view_from, target)
