"""A grasp result as one standalone HTML page: the iterations as a scrubbable Meshcat animation.

The page is Meshcat's StaticHtml (viewer and assets inline, about 2 MB, works offline). Its
animation plays once on opening and holds the final pose with its forces; the Animations
panel of the Meshcat controls scrubs it frame by frame (one frame per outer iteration).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

from pydrake.geometry import Meshcat

from sipcc_drake.atomic import write_text_atomic
from sipcc_drake.errors import InputError
from sipcc_drake.viz.frames import GraspFrame
from sipcc_drake.viz.meshcat_view import GraspViewer
from sipcc_drake.viz.result_json import check_result_json, frames_from_result_json, scene_from_result_json
from sipcc_drake.viz.settings import ViewerSettings


def _quiet_meshcat() -> Meshcat:
    """A Meshcat only used to export HTML: its "listening at" notice would mislead, so it is muted."""
    drake_logger = logging.getLogger("drake")
    level = drake_logger.level
    drake_logger.setLevel(logging.WARNING)
    try:
        return Meshcat()
    finally:
        drake_logger.setLevel(level)


def record_frames(viewer: GraspViewer, frames: list[GraspFrame]) -> None:
    """Record ``frames`` on ``viewer`` as one published animation, the camera on the last frame."""
    if not frames:
        raise InputError("nothing to draw: no frames")
    viewer.frame_camera(frames[-1].q)
    if viewer.fit_force_scale(frames[-1:]) is None:
        viewer.fit_force_scale(frames)
    viewer.start_recording()
    for frame in frames:
        viewer.draw(frame)
    viewer.stop_and_publish_recording()


def result_frames(data_or_result: Any, viewer: GraspViewer,
                  frames: list[GraspFrame] | None) -> list[GraspFrame]:
    """Start, per-iteration and final frames of a JSON result (dict) or a GraspResult."""
    if isinstance(data_or_result, dict):
        found = frames_from_result_json(data_or_result)
        if frames:  # iterations recorded during the solve replace whatever the JSON holds
            start = [f for f in found if f.k == -1]
            return start + list(frames) + [found[-1]]
        return found
    problem = data_or_result.problem
    start = GraspFrame.pose_only(problem.q_start, label="START", k=-1)
    return [start, *(frames or []), viewer.final_frame(data_or_result)]


def write_result_html(data_or_result: Any, path: str | os.PathLike, *, frames: list[GraspFrame] | None = None,
                      settings: ViewerSettings | None = None, meshcat: Meshcat | None = None) -> Path:
    """Write the standalone HTML of a result (a JSON dict or a GraspResult) to ``path``; return it.

    frames: per-iteration frames collected during the solve (FrameRecorder.frames or
    GraspViewer.frames); without them the animation holds what the result itself has: the start
    (GraspResult, or a JSON with q_start), iterations whose history entries carry q_vector, and
    the final pose. meshcat: a Meshcat to draw into (its scene is replaced), else a fresh one,
    closed afterwards. Raises InputError for a JSON result missing fields.
    """
    if isinstance(data_or_result, dict):
        check_result_json(data_or_result)
        source = scene_from_result_json(data_or_result)
    else:
        source = data_or_result
    own = meshcat is None
    meshcat = _quiet_meshcat() if own else meshcat
    try:
        viewer = GraspViewer(source, meshcat=meshcat, settings=settings)
        record_frames(viewer, result_frames(data_or_result, viewer, frames))
        html = viewer.static_html()
    finally:
        if own:
            del meshcat
    return write_text_atomic(path, html)  # a failed write leaves an earlier page whole
