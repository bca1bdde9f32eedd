"""Drawing grasps in Drake's Meshcat: live during a solve, from a saved result, or as standalone HTML."""

from sipcc_drake.viz.frames import (
    CARRYING_THRESHOLD,
    FrameRecorder,
    GraspFrame,
    frame_from_contacts,
    frame_from_forces,
    iteration_label,
)
from sipcc_drake.viz.html import write_result_html
from sipcc_drake.viz.meshcat_view import GraspViewer
from sipcc_drake.viz.result_json import (
    check_result_json,
    frames_from_result_json,
    load_result_json,
    scene_from_result_json,
)
from sipcc_drake.viz.settings import ViewerSettings

__all__ = [
    "CARRYING_THRESHOLD",
    "FrameRecorder",
    "GraspFrame",
    "GraspViewer",
    "ViewerSettings",
    "check_result_json",
    "frame_from_contacts",
    "frame_from_forces",
    "frames_from_result_json",
    "iteration_label",
    "load_result_json",
    "scene_from_result_json",
    "write_result_html",
]
