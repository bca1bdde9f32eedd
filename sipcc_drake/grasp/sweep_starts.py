"""Starts of the paper's Table II sweep (Fig. 4): the palm on a circle around the object.

The circle lies in the vertical x-z plane of world through the object's centre of mass c and
is swept by turning about the world y axis (right-handed) by the angle a, in degrees:

* the palm faces c along the approach direction u(a) = R_y(a) x_W = (cos a, 0, -sin a),
  its face centre on the line through c along u;
* its lone finger (the palm's closing axis, see grasp.starts) points along
  w(a) = R_y(a) z_W = (sin a, 0, cos a).

So 0 deg is the ``close`` start's orientation (palm on the -x side facing +x, lone finger on
top), 90 deg the palm above the object facing down, 180 deg the palm on the +x side facing -x
with the lone finger underneath, 270 deg the palm below facing up; for a in (90, 270) the lone
finger is underneath (w has a negative z component). The root's orientation is
R_WB(a) = R_y(a) R_WB(0).

Joints. A circle start's joints are the grasp sidecar's ``joints_pregrasp`` (``circle_joints``;
the ``close`` start's when the sidecar has none): the hand open around the object, as the
paper's Fig. 4 starts have it (their palm plane 0.06 to 0.12 m from the sphere's centre, the
sphere between the fingers). The ``close`` joints curl the fingertips together in front of the
palm, so the hand meets the object with its fingertips first, all near the point facing the
palm: from above (45 to 135 deg) every link's closest points then lie on the sphere's upper half,
whose normal forces can only push it down, and the MPCC's best step is no step (LSO 16 and MVO
12 of the 24 angles at 25 mm converged so). The gripper's pre-grasp opens the fingers to their
proximal limit with the medial joints bent: the sphere sits between them, the distal links
reach past its middle and the palm stands about 0.1 m from its centre at the 5 mm gap.

Distance. The paper gives 0.06 to 0.12 m "from the centre to the palm plane", which would put
our palm face inside the 63 mm sphere (the fingers stand 0.06 m or more in front of the
face). Here a start is placed by its **gap**: the least exact distance from the object's
surface samples (its cloud) to any robot collision geometry (SceneGraph's point query, exact
for the convex links; ``StartGap``). The palm is brought in from beyond the robot's reach along
u, each step moving it by the current gap minus the target: a distance changes no faster than
the motion, so the steps never overshoot into the object and stop at the first pose along the
line with the target gap (a step back, if the gap is short, does not overshoot either). The
steps first use the links' signed distance fields (a lower bound beyond their grids, a few
millimetres round each link), then the exact gap. The sweep's four distances are
SWEEP_GAPS_M, 5 to 65 mm (the paper's 60 mm span).

Base reference. The floating base's roll, pitch and yaw are measured about the start's own
orientation (``circle_reference``, models.base_reference), so every circle start has base
angles 0, far from the RPY singularity at pitch +/-90 deg that the 90 and 270 deg starts would
hit in world angles.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from sipcc_drake.errors import InputError, ModelError
from sipcc_drake.grasp.starts import PalmSpec, configuration_from

logger = logging.getLogger(__name__)

#: The sweep's angles, degrees: 0 to 345 in steps of 15 (the paper's 2 pi / 24).
SWEEP_ANGLES_DEG = tuple(range(0, 360, 15))
#: The sweep's gaps from the object to the nearest link, m.
SWEEP_GAPS_M = (0.005, 0.025, 0.045, 0.065)
#: Largest gap accepted, m.
MAX_GAP_M = 0.3
#: How close the placed gap is to the target, m.
GAP_TOLERANCE_M = 1e-5
#: The grasp sidecar's field with the circle starts' joint values ({joint name: rad or m}).
PREGRASP_FIELD = "joints_pregrasp"


def approach_direction(angle_deg: float) -> np.ndarray:
    """u(a) = (cos a, 0, -sin a): the way the palm faces the object at angle a (deg), world.

    The approach direction, as ``StartSettings.approach_W``: the palm moves toward the object along it.
    """
    a = math.radians(angle_deg)
    return np.array([math.cos(a), 0.0, -math.sin(a)])


def lone_finger_direction(angle_deg: float) -> np.ndarray:
    """w(a) = (sin a, 0, cos a): the way the palm's closing axis (lone finger) points, world."""
    a = math.radians(angle_deg)
    return np.array([math.sin(a), 0.0, math.cos(a)])


def circle_rotation(palm: PalmSpec, angle_deg: float) -> RotationMatrix:
    """R_WB of the robot's root at angle a (deg): palm normal along u(a), closing axis along w(a)."""
    return facing_rotation(palm, approach_direction(angle_deg), lone_finger_direction(angle_deg))


def facing_rotation(palm: PalmSpec, u: np.ndarray, w: np.ndarray) -> RotationMatrix:
    """R_WB of the robot's root with the palm normal along the unit u and the closing axis (lone
    finger) along the unit w, u perpendicular to w (both world)."""
    u, w = np.asarray(u, dtype=float), np.asarray(w, dtype=float)
    R_W_target = np.column_stack([u, w, np.cross(u, w)])
    R_B_source = np.column_stack([palm.normal_B, palm.closing_B, np.cross(palm.normal_B, palm.closing_B)])
    return RotationMatrix.ProjectToRotationMatrix(R_W_target @ R_B_source.T)


def circle_reference(base_frame_rpy, palm: PalmSpec, angle_deg: float) -> np.ndarray:
    """(3, 3) R_WF of the floating joint's frame F at angle a: the start's base reference.

    base_frame_rpy: the robot's RobotModel.base_frame_rpy (R_BF of F on the root body B).
    """
    R_BF = RollPitchYaw(np.asarray(base_frame_rpy, dtype=float)).ToRotationMatrix()
    return (circle_rotation(palm, angle_deg) @ R_BF).matrix()


def circle_joints(sidecar: dict, palm: PalmSpec, where: str = "grasp sidecar") -> dict[str, float]:
    """The joint values of the circle starts: the sidecar's ``joints_pregrasp`` (PREGRASP_FIELD),
    else the palm's ``close`` ones.

    sidecar: the parsed grasp sidecar; where: its name in errors. ModelError unless the field is
    a JSON object of joint names to finite numbers (unknown names fail when the start is built).
    """
    values = sidecar.get(PREGRASP_FIELD)
    if values is None:
        return dict(palm.joints["close"])
    if not isinstance(values, dict):
        raise ModelError(f"{where}: {PREGRASP_FIELD} must be a JSON object {{joint name: value}}, "
                         f"got {type(values).__name__}")
    out = {}
    for name, value in values.items():
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        if not ok:
            raise ModelError(f"{where}: {PREGRASP_FIELD}.{name} must be a finite number, got {value!r}")
        out[str(name)] = float(value)
    return out


def circle_start(setup, palm: PalmSpec, angle_deg: float, gap_m: float,
                 joints: dict[str, float] | None = None, max_steps: int = 200) -> np.ndarray:
    """q of the circle start at angle a (deg) with the nearest link gap_m (m) off the object.

    setup: a GraspSetup (its scene, cloud, centre of mass and distance queries); the base
    entries of q are measured about its scene's base reference. joints: joint values (default
    the palm's ``close`` ones; sipcc-grasp's ``circle:`` starts pass ``circle_joints``).
    InputError if the angle is not finite or the gap not in [0, MAX_GAP_M]; the target is met
    to GAP_TOLERANCE_M (a warning if max_steps did not do).
    """
    if not math.isfinite(angle_deg):
        raise InputError(f"must be a finite number of degrees, got {angle_deg!r}", field="angle_deg")
    return start_facing(setup, palm, approach_direction(angle_deg), circle_rotation(palm, angle_deg), gap_m,
                        joints, max_steps, label=f"circle start {angle_deg:g} deg")


def start_facing(setup, palm: PalmSpec, u: np.ndarray, R_WB: RotationMatrix, gap_m: float,
                 joints: dict[str, float] | None = None, max_steps: int = 200, *,
                 label: str = "start") -> np.ndarray:
    """q with the root at orientation R_WB, the palm facing the object's centre along the unit
    approach u (world), backed off until the nearest link is gap_m (m) off the object.

    The placement of circle_start for any approach (grasp.approach_starts uses it too); label
    names the start in the warning when max_steps did not meet the gap.
    """
    if not (0.0 <= gap_m <= MAX_GAP_M):
        raise InputError(f"must be a gap in metres in [0, {MAX_GAP_M:g}], got {gap_m!r}", field="gap_m")
    scene = setup.scene
    joints = palm.joints["close"] if joints is None else joints
    u = np.asarray(u, dtype=float)
    centre = np.asarray(setup.com_W, dtype=float)
    # the object's extent toward the palm, and the robot's beyond its palm face (link boxes)
    extent = float(np.max((centre - setup.cloud_W.points) @ u))
    face_W = centre - extent * u
    q = configuration_from(scene, RigidTransform(R_WB, face_W - palm.face_offset * (R_WB @ palm.normal_B)),
                           joints)
    reach = max(0.0, _reach_beyond(setup, q, face_W, u))
    names = scene.q_names()
    xyz = [names.index(n) for n in ("base_x", "base_y", "base_z")]
    R_WP = np.eye(3) if scene.base_reference_R_W is None else scene.base_reference_R_W
    u_P = R_WP.T @ u  # the approach in the frame the base's x, y, z are measured in
    q[xyz] -= (reach + gap_m + 0.01) * u_P  # every link beyond the object's extent
    exact = StartGap(setup)
    for measure in (lambda q: float(np.min(setup.distance.deepest_points(q)[1])), exact):
        for _ in range(max_steps):
            gap = measure(q)
            if abs(gap - gap_m) <= GAP_TOLERANCE_M:
                break
            q[xyz] += (gap - gap_m) * u_P
        else:
            logger.warning("%s: the gap is %.4g m after %d steps, not %.4g m", label, gap, max_steps, gap_m)
    return q


class StartGap:
    """The exact gap of a setup's robot at q: least distance, m, from the object's cloud points to
    any robot collision geometry (SceneGraph point queries; negative if a point is inside one).

    Cloud points are pruned with the links' signed distance fields: only those whose SDF value is
    within the best exact distance found plus one SDF voxel (the fields' interpolation error) are
    queried.
    """

    def __init__(self, setup) -> None:
        self.setup = setup
        scene = setup.scene
        self._plant, self._scene_graph = scene.plant, scene.scene_graph
        self._context = scene.diagram.CreateDefaultContext()
        self._plant_context = self._plant.GetMyMutableContextFromRoot(self._context)
        self._sg_context = self._scene_graph.GetMyContextFromRoot(self._context)
        self._robot = {geometry for index in self._plant.GetBodyIndices(scene.robot_instance)
                       for geometry in self._plant.GetCollisionGeometriesForBody(self._plant.get_body(index))}
        self._slack = float(setup.settings.discretization.sdf_res) + 1e-4

    def _nearest(self, query, p_W: np.ndarray, threshold: float) -> float:
        hits = query.ComputeSignedDistanceToPoint(np.asarray(p_W, dtype=float), threshold)
        return min((float(h.distance) for h in hits if h.id_G in self._robot), default=np.inf)

    def __call__(self, q: np.ndarray) -> float:
        """The exact gap, m, at q."""
        distance, points = self.setup.distance, self.setup.cloud_W.points
        self._plant.SetPositions(self._plant_context, np.asarray(q, dtype=float))
        query = self._scene_graph.get_query_output_port().Eval(self._sg_context)
        index, d = distance.deepest_points(q)
        best = self._nearest(query, points[index[np.argmin(d)]], np.inf)  # an upper bound
        found = distance.points_within_links(q, range(distance.num_links), best + self._slack)
        candidates = np.unique(np.concatenate([idx for idx, _ in found]))
        for i in candidates:
            best = min(best, self._nearest(query, points[i], best))
        return best


def _reach_beyond(setup, q: np.ndarray, face_W: np.ndarray, u: np.ndarray) -> float:
    """How far, m, the contact links' mesh boxes reach beyond the palm face along u at q."""
    reach = -np.inf
    for link, sdf in enumerate(setup.sdfs):
        X_WG = setup.distance.pose_of_link(q, link)
        lower, upper = np.asarray(sdf.mesh_lower), np.asarray(sdf.mesh_upper)
        corners_G = np.array([[x, y, z] for x in (lower[0], upper[0]) for y in (lower[1], upper[1])
                              for z in (lower[2], upper[2])])
        corners_W = X_WG.multiply(corners_G.T).T
        reach = max(reach, float(np.max((corners_W - face_W) @ u)))
    return reach
