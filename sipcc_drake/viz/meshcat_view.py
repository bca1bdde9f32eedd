"""A grasp drawn in Drake's Meshcat: robot, object, index points, force arrows, metrics text.

The robot is drawn from its own visual geometry (the scene graph's illustration shapes, one
Meshcat object per geometry under a group per body), posed with SetTransform per body, so a
pose is a handful of transforms that Meshcat's recording animates. Per frame, index points and
arrows are merged into one triangle mesh per colour. Meshcat animations cannot add or remove
objects, so in a recording every frame gets its own group and the frames are switched by the
groups' "visible" property; outside a recording the single current frame is replaced.

Drake's Meshcat has no text primitive; the iteration and metrics are written in 3D with a
stroke font (sipcc_drake.viz.stroke_font), in a plane facing the camera set here.

Meshcat paths (prefix "/sipcc"): robot/<body>/<geometry>, object, frames/<nnnn>/ (recording)
or frame/ (live), each holding guard_points, idle_points, carrying_points, normal_forces,
friction_forces, label. Forces are those the robot applies to the object: a normal arrow starts at its point
(so it points into the object), the friction arrow starts at the normal arrow's tip (Fig. 1).
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
import trimesh
from pydrake.geometry import Box, Capsule, Cylinder, Ellipsoid, Mesh, Meshcat, Rgba, Sphere

from sipcc_drake.errors import InputError
from sipcc_drake.viz.frames import FrameRecorder, GraspFrame, frame_from_forces, iteration_label
from sipcc_drake.viz.result_json import check_result_json, final_frame_from_json, frames_from_result_json
from sipcc_drake.viz.settings import ViewerSettings
from sipcc_drake.viz.shapes import arrows, spheres
from sipcc_drake.viz.stroke_font import text_mesh

logger = logging.getLogger(__name__)

#: Meshcat's default perspective camera: vertical field of view, degrees.
CAMERA_FOV_DEG = 75.0


def _scene_and_setup(setup_or_scene: Any):
    """(Scene, GraspSetup or None) from a GraspSetup, a GraspProblem, a GraspResult or a Scene."""
    candidate = setup_or_scene
    for attribute in ("problem", "setup"):
        if hasattr(candidate, attribute) and not hasattr(candidate, "cloud_W"):
            candidate = getattr(candidate, attribute)
    if hasattr(candidate, "cloud_W") and hasattr(candidate, "scene"):
        return candidate.scene, candidate
    if hasattr(candidate, "plant") and hasattr(candidate, "scene_graph") and hasattr(candidate, "X_WO"):
        return candidate, None
    raise InputError(f"GraspViewer needs a Scene, GraspSetup, GraspProblem or GraspResult, "
                     f"got {type(setup_or_scene).__name__}")


def _rgba(values) -> Rgba:
    r, g, b, a = (float(v) for v in values)
    return Rgba(r, g, b, a)


def _shape_corners(shape) -> np.ndarray:
    """(8, 3) corners of a shape's bounding box in its own frame, m (empty if unknown)."""
    if isinstance(shape, Mesh):
        try:
            bounds = trimesh.load(shape.source().path(), force="mesh").bounds * shape.scale()
        except Exception:  # a mesh Meshcat can draw but trimesh cannot read: no extent
            return np.zeros((0, 3))
    elif isinstance(shape, Box):
        half = 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
        bounds = np.array([-half, half])
    elif isinstance(shape, Sphere):
        bounds = np.array([[-shape.radius()] * 3, [shape.radius()] * 3])
    elif isinstance(shape, (Cylinder, Capsule)):
        r, h = shape.radius(), 0.5 * shape.length() + (shape.radius() if isinstance(shape, Capsule) else 0)
        bounds = np.array([[-r, -r, -h], [r, r, h]])
    elif isinstance(shape, Ellipsoid):
        half = np.array([shape.a(), shape.b(), shape.c()])
        bounds = np.array([-half, half])
    else:
        return np.zeros((0, 3))
    lo, hi = bounds
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


class GraspViewer:
    """Draws a grasp problem's robot and object in Meshcat and updates it frame by frame.

    setup_or_scene: a GraspSetup (or GraspProblem / GraspResult) for callback(); a bare Scene
    can draw frames given in world coordinates (draw_frame, draw_result_json) but not solver
    iterates. meshcat: an existing Meshcat, else a new one on localhost (see ``url``).
    """

    def __init__(self, setup_or_scene: Any, meshcat: Meshcat | None = None,
                 settings: ViewerSettings | None = None, prefix: str = "/sipcc") -> None:
        self.scene, self.setup = _scene_and_setup(setup_or_scene)
        self.settings = settings or ViewerSettings()
        self.meshcat = meshcat if meshcat is not None else Meshcat()
        self.prefix = prefix.rstrip("/")
        self.frames: list[GraspFrame] = []
        self._recorder = FrameRecorder(self.setup, self.settings.carrying_threshold) if self.setup else None
        self._plant = self.scene.plant
        self._context = self._plant.CreateDefaultContext()
        self._recording = False
        self._recorded = 0
        self._camera: tuple[np.ndarray, np.ndarray] | None = None
        self._force_scale: float | None = None
        self._callback_errors = 0
        self._bodies, self._corners_B = self._robot_geometry()
        self._object_corners_W, self._object_extent = self._object_geometry()
        self._draw_static()

    # ----- static geometry ----------------------------------------------------------------
    def _robot_geometry(self):
        """[(body, path, [(shape, X_BG, rgba)])] and per body (8k, 3) bounding-box corners in B."""
        inspector = self.scene.scene_graph.model_inspector()
        plant = self._plant
        bodies, corners = [], []
        for index in plant.GetBodyIndices(self.scene.robot_instance):
            body = plant.get_body(index)
            geometries, body_corners = [], [np.zeros((1, 3))]
            for geometry_id in plant.GetVisualGeometriesForBody(body):
                shape = inspector.GetShape(geometry_id)
                X_BG = inspector.GetPoseInFrame(geometry_id)
                properties = inspector.GetIllustrationProperties(geometry_id)
                rgba = Rgba(0.6, 0.6, 0.6, 1.0)
                if properties is not None and properties.HasProperty("phong", "diffuse"):
                    rgba = properties.GetProperty("phong", "diffuse")
                if self.settings.robot_rgba is not None:
                    rgba = _rgba(self.settings.robot_rgba)
                geometries.append((shape, X_BG, rgba))
                local = _shape_corners(shape)
                if len(local):
                    body_corners.append(X_BG.multiply(local.T).T)
            if geometries:
                bodies.append((body, f"{self.prefix}/robot/{body.name()}", geometries))
                corners.append(np.concatenate(body_corners))
        return bodies, corners

    def _object_geometry(self) -> tuple[np.ndarray, float]:
        mesh = trimesh.load(str(self.scene.object.mesh_path), force="mesh")
        lo, hi = mesh.bounds
        corners_O = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                              for z in (lo[2], hi[2])])
        return self.scene.X_WO.multiply(corners_O.T).T, float(np.max(hi - lo))

    def _draw_static(self) -> None:
        meshcat = self.meshcat
        meshcat.Delete(self.prefix)
        meshcat.SetProperty("/Grid", "visible", False)
        meshcat.SetProperty("/Axes", "visible", False)
        for _, path, geometries in self._bodies:
            for i, (shape, X_BG, rgba) in enumerate(geometries):
                meshcat.SetObject(f"{path}/{i}", shape, rgba)
                meshcat.SetTransform(f"{path}/{i}", X_BG)
        meshcat.SetObject(f"{self.prefix}/object", Mesh(str(self.scene.object.mesh_path)),
                          _rgba(self.settings.object_rgba))
        meshcat.SetTransform(f"{self.prefix}/object", self.scene.X_WO)

    # ----- scales ----------------------------------------------------------------------
    @property
    def force_scale(self) -> float | None:
        """Arrow length per newton, m/N: settings.force_scale, else fitted (fit_force_scale) or None."""
        if self.settings.force_scale is not None:
            return float(self.settings.force_scale)
        return self._force_scale

    def fit_force_scale(self, frames: list[GraspFrame]) -> float | None:
        """Fit the arrow scale to ``frames``, unless settings.force_scale is set; return the scale.

        The largest force in ``frames`` is drawn 40 % as long as the object's largest extent
        (None while the frames carry no force).
        """
        if self.settings.force_scale is not None:
            return self.force_scale
        largest = 0.0
        for frame in frames:
            if frame.carrying.any():
                total = frame.normal_forces_W[frame.carrying] + frame.friction_forces_W[frame.carrying]
                largest = max(largest, float(np.max(np.linalg.norm(total, axis=1))))
        if largest > 0.0 and math.isfinite(largest):
            self._force_scale = 0.4 * self._object_extent / largest
        return self._force_scale

    def _length(self, value: float | None, fraction: float) -> float:
        return float(value) if value is not None else fraction * self._object_extent

    @property
    def url(self) -> str:
        """The Meshcat page's address (http://localhost:<port>)."""
        return self.meshcat.web_url()

    # ----- camera -----------------------------------------------------------------------
    def scene_points_W(self, q: np.ndarray) -> np.ndarray:
        """(M, 3) bounding-box corners of the object and of every robot body at q, m."""
        self._plant.SetPositions(self._context, np.asarray(q, dtype=float))
        points = [self._object_corners_W]
        for (body, _, _), corners in zip(self._bodies, self._corners_B):
            points.append(self._plant.EvalBodyPoseInWorld(self._context, body).multiply(corners.T).T)
        return np.concatenate(points)

    def set_camera(self, position_W: np.ndarray, target_W: np.ndarray) -> None:
        """Place the camera at position_W looking at target_W (m, z up); text faces it from now on."""
        position_W = np.asarray(position_W, dtype=float).reshape(3)
        target_W = np.asarray(target_W, dtype=float).reshape(3)
        self._camera = (position_W, target_W)
        self.meshcat.SetCameraPose(position_W, target_W)

    def frame_camera(self, q: np.ndarray) -> None:
        """Point the camera at the robot (at q) and the object, seen from beside the approach, a bit above.

        The approach is the horizontal direction from the robot's bodies to the object; the view is
        perpendicular to it, 20 degrees above horizontal, aimed at the scene's centre moved 30 %
        toward the object, at a distance that fits the scene's bounding sphere into the view.
        """
        points = self.scene_points_W(q)
        lo, hi = points.min(axis=0), points.max(axis=0)
        radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)
        object_center = self._object_corners_W.mean(axis=0)
        target = 0.7 * (0.5 * (lo + hi)) + 0.3 * object_center
        approach = object_center - points[len(self._object_corners_W):].mean(axis=0)
        approach[2] = 0.0
        if np.linalg.norm(approach) < 1e-6:
            approach = np.array([1.0, 0.0, 0.0])
        approach /= np.linalg.norm(approach)
        view_from = np.cross(np.array([0.0, 0.0, 1.0]), approach) + np.array([0.0, 0.0, 0.35])
        view_from /= np.linalg.norm(view_from)
        distance = 0.92 * radius / math.sin(math.radians(CAMERA_FOV_DEG) / 2.0)
        self.set_camera(target + distance * view_from, target)

    def _text_axes(self) -> tuple[np.ndarray, np.ndarray]:
        position, target = self._camera
        view = target - position
        view /= np.linalg.norm(view)
        right = np.cross(view, np.array([0.0, 0.0, 1.0]))
        if np.linalg.norm(right) < 1e-6:
            right = np.array([1.0, 0.0, 0.0])
        right /= np.linalg.norm(right)
        return right, np.cross(right, view)

    # ----- frames -----------------------------------------------------------------------
    def draw_frame(self, q: np.ndarray, points_W: np.ndarray, carrying: np.ndarray,
                   normal_forces_W: np.ndarray, friction_forces_W: np.ndarray, label: str = "") -> None:
        """Draw the robot at q (nq,) with index points (N, 3) m, carrying (N,) bool, forces (N, 3) N."""
        self.draw(GraspFrame(q, points_W, carrying, normal_forces_W, friction_forces_W, label))

    def draw(self, frame: GraspFrame) -> None:
        """Draw one frame: replaces the current one, or becomes the next frame of the recording."""
        if self._camera is None:
            self.frame_camera(frame.q)
        if self.force_scale is None:
            self.fit_force_scale([frame])
        meshcat = self.meshcat
        time = self._recorded * self.settings.seconds_per_frame
        self._plant.SetPositions(self._context, frame.q)
        for body, path, _ in self._bodies:
            meshcat.SetTransform(path, self._plant.EvalBodyPoseInWorld(self._context, body), time)
        if self._recording:
            group = f"{self.prefix}/frames/{self._recorded:04d}"
            if self._recorded > 0:
                meshcat.SetProperty(group, "visible", False, 0.0)
                previous = f"{self.prefix}/frames/{self._recorded - 1:04d}"
                meshcat.SetProperty(previous, "visible", False, time)
            meshcat.SetProperty(group, "visible", True, time)
            self._recorded += 1
        else:
            group = f"{self.prefix}/frame"
            meshcat.Delete(group)
        self._draw_contents(group, frame)

    def _mesh(self, path: str, mesh, rgba) -> None:
        vertices, faces = mesh
        if len(faces):
            self.meshcat.SetTriangleMesh(path, np.asfortranarray(vertices.T), np.asfortranarray(faces.T),
                                         _rgba(rgba))

    def _draw_contents(self, group: str, frame: GraspFrame) -> None:
        s = self.settings
        radius = self._length(s.point_radius, 0.02)
        shaft = self._length(s.shaft_radius, 0.009)
        scale = self.force_scale or 0.0
        self._mesh(f"{group}/guard_points", spheres(frame.guards_W, 0.5 * radius), s.guard_rgba)
        self._mesh(f"{group}/idle_points", spheres(frame.points_W[~frame.carrying], radius), s.idle_rgba)
        self._mesh(f"{group}/carrying_points", spheres(frame.points_W[frame.carrying], 1.25 * radius),
                   s.carrying_rgba)
        tails = frame.points_W[frame.carrying]
        normal = scale * frame.normal_forces_W[frame.carrying]
        friction = scale * frame.friction_forces_W[frame.carrying]
        self._mesh(f"{group}/normal_forces", arrows(tails, normal, shaft, s.min_arrow_length),
                   s.normal_force_rgba)
        self._mesh(f"{group}/friction_forces",
                   arrows(tails + normal, friction, 0.8 * shaft, s.min_arrow_length), s.friction_force_rgba)
        label = frame.label
        if label:
            if scale > 0.0:
                label += f"\nARROWS: 1 N = {1000.0 * scale:.3g} MM"
            self._draw_label(f"{group}/label", label)

    def _draw_label(self, path: str, text: str) -> None:
        """Text at the top left of the camera's view, in the plane through the target facing it."""
        right, up = self._text_axes()
        position, target = self._camera
        distance = float(np.linalg.norm(position - target))
        half_height = distance * math.tan(math.radians(CAMERA_FOV_DEG) / 2.0)  # of the view at the target
        height = self.settings.text_height if self.settings.text_height is not None else 0.05 * half_height
        origin = target + up * (0.9 * half_height - height) - right * 1.25 * half_height
        self._mesh(path, text_mesh(text, origin, right, up, height), self.settings.text_rgba)

    # ----- solver hook ------------------------------------------------------------------
    def callback(self, record, state) -> None:
        """solve_grasp's callback: draws outer iteration ``state.k``; logs and swallows any error.

        Returns None, so it never asks the solver to stop.
        """
        try:
            if self._recorder is None:
                raise InputError("GraspViewer.callback needs a GraspSetup (got a bare Scene)")
            frame = self._recorder.frame(record, state)
            self.frames.append(frame)
            self.draw(frame)
        except Exception:  # visualization must never break a solve
            self._callback_errors += 1
            if self._callback_errors == 1:
                logger.exception("visualization failed at outer iteration %s (later failures counted only)",
                                 getattr(state, "k", "?"))
        return None

    def draw_start(self, q_start: np.ndarray) -> None:
        """Draw the start configuration, with no index points."""
        self.draw(GraspFrame.pose_only(q_start, label="START", k=-1))

    def final_frame(self, result) -> GraspFrame:
        """The frame of a GraspResult's returned iterate, labelled with its status and metrics."""
        if self.setup is None:
            raise InputError("GraspViewer.final_frame needs a GraspSetup (got a bare Scene)")
        sip = result.sipcc
        frame = frame_from_forces(self.setup, result.q, sip.index_points, sip.forces,
                                  threshold=self.settings.carrying_threshold)
        m = result.metrics
        frame.label = iteration_label(f"FINAL {result.status.upper()}", {
            "penetration": m.penetration_m, "gap": m.complementarity_gap, "balance": m.balance_residual,
            "carrying": int(frame.carrying.sum()), "index": len(frame.points_W)})
        return frame

    def draw_result(self, result) -> None:
        """Draw a GraspResult's final pose with its index points and forces."""
        self.draw(self.final_frame(result))

    def draw_result_json(self, data: dict) -> None:
        """Draw a saved JSON result: every frame it holds while recording, else its final pose."""
        check_result_json(data)
        if len(data["q_vector"]) != self._plant.num_positions():
            raise InputError(f"result has {len(data['q_vector'])} positions; this viewer's robot has "
                             f"{self._plant.num_positions()}")
        frames = frames_from_result_json(data) if self._recording else [final_frame_from_json(data)]
        if self._camera is None:
            self.frame_camera(frames[-1].q)
        if self.force_scale is None and self.fit_force_scale(frames[-1:]) is None:
            self.fit_force_scale(frames)
        for frame in frames:
            self.draw(frame)

    # ----- recording --------------------------------------------------------------------
    def start_recording(self) -> None:
        """From now on each drawn frame is kept as the next step of an animation."""
        self.meshcat.DeleteRecording()
        self.meshcat.Delete(f"{self.prefix}/frames")
        self.meshcat.Delete(f"{self.prefix}/frame")
        fps = 1.0 / self.settings.seconds_per_frame
        self.meshcat.StartRecording(frames_per_second=fps, set_visualizations_while_recording=True)
        self._recording = True
        self._recorded = 0

    def stop_and_publish_recording(self) -> None:
        """Stop recording and send the animation (plays once, then holds the last frame)."""
        if not self._recording:
            return
        self.meshcat.StopRecording()
        self._recording = False
        animation = self.meshcat.get_mutable_recording()
        animation.set_autoplay(True)
        animation.set_loop_mode(animation.LoopMode.kLoopOnce)
        animation.set_repetitions(1)
        animation.set_clamp_when_finished(True)
        self.meshcat.PublishRecording()

    def static_html(self) -> str:
        """The current scene (and published animation) as one self-contained HTML page."""
        return self.meshcat.StaticHtml()

    @property
    def num_recorded_frames(self) -> int:
        """Frames drawn since start_recording()."""
        return self._recorded

