"""Compute the `close` and `far` starts for the big-sphere case: starts.json and humanoid.grasp.json.

Run: `.venv/bin/python models/humanoid/make_starts.py` (after make_humanoid.py).

The sphere (radius 0.15 m) sits 0.30 m in front of the torso axis at chest height, i.e. its
centre is p_TS = (0.30, 0, 0.10) in the torso frame, p_PS = (0.30, 0, 0.30) in the pelvis
(root) frame at waist_yaw = 0, 1.10 m above the soles. `base` gives the loader's
RpyFloatingJoint q = [roll, pitch, yaw, x, y, z] of the pelvis for a sphere centred at the
world origin.

close: arms reach forward on either side of the sphere, palms facing it about 1.5 cm off its
surface near the equator, fingers pointing forward and curled around its front, thumbs on
top; every link at least 5 mm clear of the sphere (fingers curled to 8 mm off it).
far: the hold opened up: palms 8 cm off the sphere, higher and further back, wrists turned
by a further 0.6 rad, hands open; every link at least 4 cm clear of the sphere.
Both are symmetric (the URDF mirrors the right side, so left and right take equal values).
Each start is checked with Drake (SceneGraph signed distances): no unfiltered self-collision,
and the distance from every link to the sphere is reported.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pydrake.geometry import Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
from pydrake.multibody.tree import RpyFloatingJoint
from pydrake.systems.framework import DiagramBuilder
from scipy.optimize import least_squares

HERE = Path(__file__).resolve().parent
URDF = HERE / "humanoid.urdf"
RADIUS = 0.15
P_PELVIS_SPHERE = np.array([0.30, 0.0, 0.30])  # sphere centre in the pelvis frame (waist at 0)
ARM = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow_pitch", "wrist_yaw", "wrist_pitch")
FINGERS = ("index", "middle", "ring", "little")

# Grasp sidecar (humanoid.grasp.json): resolutions and humanoid-specific solver settings.
CLOUD_RES = 1e-3  # m
SDF_RES = 1e-3  # m
RESOLUTION_NOTE = (
    "Defaults here: 1 mm cloud and 1 mm SDF (at 2 mm the SDF still errs by about 0.15 mm per "
    "fingertip, and one of three cloud seeds of the close case then failed the exact check); "
    "--cloud-res 4e-3 --sdf-res 4e-3 gives the paper's setting."
)
SOLVER_OVERRIDES = {
    "termination": {"penetration_tolerance": 5e-4, "complementarity_gap_tolerance": 5e-3},
    "mpcc": {"major_step_limit": 0.05},
}
OVERRIDES_NOTE = (
    "the success test asks half the paper's penetration (0.5 mm) and gap (5e-3 N*m), leaving "
    "the other half for the difference between the sampled geometry and the exact meshes; "
    "balance keeps the paper's 0.01. SNOPT's major step limit 0.05 (default 0.02, relative to "
    "1 + ||q||): 6-9 outer iterations instead of 10-14 over three cloud seeds, both starts "
    "(0.1 took up to 24)."
)


class Scene:
    """Humanoid on a floating base at the identity, plus the sphere as anchored geometry."""

    def __init__(self) -> None:
        builder = DiagramBuilder()
        self.plant, self.scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        Parser(self.plant).AddModels(str(URDF))
        pelvis = self.plant.GetBodyByName("pelvis")
        self.plant.AddJoint(RpyFloatingJoint("base", self.plant.world_frame(), pelvis.body_frame()))
        self.plant.RegisterCollisionGeometry(self.plant.world_body(), RigidTransform(P_PELVIS_SPHERE),
                                             Sphere(RADIUS), "big_sphere", CoulombFriction(0.7, 0.7))
        self.plant.Finalize()
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = self.plant.GetMyContextFromRoot(self.context)
        self.joint_names = [self.plant.get_joint(j).name() for j in self.plant.GetJointIndices()
                            if self.plant.get_joint(j).num_positions() == 1]

    def set(self, joints: dict[str, float]) -> None:
        """Base at the identity, the given joints (rad) set, all others 0."""
        q = np.zeros(self.plant.num_positions())
        self.plant.SetPositions(self.plant_context, q)
        for name, value in joints.items():
            self.plant.GetJointByName(name).set_angle(self.plant_context, value)

    def X_PL(self, link: str) -> RigidTransform:
        """Pose of a link in the pelvis frame P (= world here: the base is at the identity)."""
        return self.plant.EvalBodyPoseInWorld(self.plant_context, self.plant.GetBodyByName(link))

    def distances(self) -> tuple[dict[str, float], list[tuple[str, str, float]]]:
        """Per-link distance to the sphere (m, negative inside); unfiltered self pairs closer than 1 mm."""
        sg_context = self.scene_graph.GetMyContextFromRoot(self.context)
        query = self.scene_graph.get_query_output_port().Eval(sg_context)
        inspector = query.inspector()
        to_sphere, self_pairs = {}, []
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(1.0):
            names = []
            for gid in (pair.id_A, pair.id_B):
                names.append("big_sphere" if inspector.GetName(gid).endswith("big_sphere")
                             else self.plant.GetBodyFromFrameId(inspector.GetFrameId(gid)).name())
            if "big_sphere" in names:
                link = names[0] if names[1] == "big_sphere" else names[1]
                to_sphere[link] = min(to_sphere.get(link, np.inf), pair.distance)
            elif pair.distance < 1e-3:
                self_pairs.append((names[0], names[1], pair.distance))
        return to_sphere, self_pairs


def symmetric(joints: dict[str, float]) -> dict[str, float]:
    """Left-side values (keys without side prefix) -> both sides."""
    out = {}
    for k, v in joints.items():
        if k in ("waist_yaw", "neck_yaw", "neck_pitch"):
            out[k] = v
        else:
            out["l_" + k] = v
            out["r_" + k] = v
    return out


def hand_joints(flex: float, thumb_opposition: float, thumb_flex: float) -> dict[str, float]:
    """One hand's joint values (keys without side prefix): all finger joints equal, thumb separate."""
    out = {f"{f}_j{i}": flex for f in FINGERS for i in (1, 2, 3)}
    out.update({"thumb_j1": thumb_opposition, "thumb_j2": thumb_flex, "thumb_j3": thumb_flex})
    return out


def solve_arm(scene: Scene, fixed: dict[str, float], palm_gap: float, direction: np.ndarray,
              clearance: float, x0: np.ndarray) -> np.ndarray:
    """Left-arm angles putting the palm face `palm_gap` off the sphere along `direction` (pelvis frame),
    palm face toward the centre, fingers forward; other arm links kept `clearance` off the sphere."""
    direction = direction / np.linalg.norm(direction)
    target = P_PELVIS_SPHERE + (RADIUS + palm_gap + 0.014) * direction
    lo = np.array([scene.plant.GetJointByName("l_" + j).position_lower_limits()[0] for j in ARM])
    hi = np.array([scene.plant.GetJointByName("l_" + j).position_upper_limits()[0] for j in ARM])
    samples = {"l_upper_arm": ([0, 0, z] for z in np.linspace(-0.045, -0.16, 6)),
               "l_forearm": ([0, 0, z] for z in np.linspace(0.0, -0.1, 6))}
    samples = {k: np.array(list(v)) for k, v in samples.items()}
    radii = {"l_upper_arm": 0.035, "l_forearm": 0.030}

    def residual(x):
        scene.set(symmetric({**fixed, **dict(zip(ARM, x))}))
        X = scene.X_PL("l_palm")
        r = [X.multiply(np.array([0.0, -0.0, -0.03])) - target]  # palm centre
        r.append(0.05 * (X.rotation().col(1) - direction))  # palm face (-y) toward the centre
        r.append(0.05 * (X.rotation().col(2) + np.array([1.0, 0, 0])) * [1, 0, 0])  # fingers forward
        for link, pts in samples.items():
            Xl = scene.X_PL(link)
            d = np.linalg.norm(Xl.multiply(pts.T).T - P_PELVIS_SPHERE, axis=1) - RADIUS - radii[link]
            r.append(3.0 * np.minimum(d - clearance, 0.0))
        r.append(0.01 * (x - x0))  # stay near the natural guess (no wound-up yaw pairs)
        return np.concatenate(r)

    sol = least_squares(residual, x0, bounds=(lo, hi), xtol=1e-10, ftol=1e-10)
    return sol.x


def curl_fingers(scene: Scene, joints: dict[str, float], gap: float) -> dict[str, float]:
    """Flex each finger (its three joints equally) until its nearest link is `gap` off the sphere."""
    joints = dict(joints)
    for finger in (*FINGERS, "thumb"):
        indices = (2, 3) if finger == "thumb" else (1, 2, 3)
        names = [f"{s}_{finger}_j{i}" for s in ("l", "r") for i in indices]
        links = [f"l_{finger}_{p}" for p in ("proximal", "middle", "distal")]

        def clearance(a: float) -> float:
            scene.set({**joints, **{n: a for n in names}})
            to_sphere, _ = scene.distances()
            return min(to_sphere[k] for k in links) - gap

        lo, hi = 0.0, 1.6
        if clearance(lo) <= 0.0:
            a = lo
        elif clearance(hi) >= 0.0:
            a = hi
        else:
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if clearance(mid) > 0.0 else (lo, mid)
            a = lo
        joints.update({n: a for n in names})
    return joints


def main() -> None:
    """Compute, check and write starts.json."""
    scene = Scene()
    starts, report = {}, {}
    # close: hands on the sides of the sphere, slightly behind the equator, fingers curled round the
    # front to 8 mm off it, thumbs (half opposed) on top.
    close_fixed = hand_joints(flex=0.0, thumb_opposition=0.5, thumb_flex=0.0)
    arm = solve_arm(scene, close_fixed, palm_gap=0.012, direction=np.array([-0.15, 1.0, 0.0]), clearance=0.02,
                    x0=np.array([-1.3, 0.2, -0.3, -0.5, 0.3, 0.0]))
    starts["close"] = curl_fingers(scene, symmetric({**close_fixed, **dict(zip(ARM, arm))}), gap=0.008)
    # far: arms further out (palms 8 cm off, higher and further back), wrists turned 0.6 rad, hands open.
    far_fixed = hand_joints(flex=0.05, thumb_opposition=0.1, thumb_flex=0.0)
    far_arm = solve_arm(scene, far_fixed, palm_gap=0.08, direction=np.array([-0.3, 1.0, 0.25]),
                        clearance=0.06, x0=arm)
    far_arm[ARM.index("wrist_yaw")] += 0.6
    starts["far"] = symmetric({**far_fixed, **dict(zip(ARM, far_arm))})
    base = [0.0, 0.0, 0.0, *(-P_PELVIS_SPHERE)]
    for name, joints in starts.items():
        scene.set(joints)
        to_sphere, self_pairs = scene.distances()
        nearest = min(to_sphere, key=to_sphere.get)
        report[name] = {"min_distance_to_sphere": round(float(to_sphere[nearest]), 5),
                        "nearest_link": nearest, "self_collisions": [list(p) for p in self_pairs]}
        print(f"{name}: nearest link {nearest} at {to_sphere[nearest]:+.4f} m; "
              f"self pairs < 1 mm: {self_pairs}")
        for link in ("l_palm", "l_index_distal", "l_thumb_distal", "l_forearm", "l_upper_arm", "torso"):
            print(f"   {link:18s} {to_sphere[link]:+.4f}")
    full = {name: {j: round(float(joints.get(j, 0.0)), 6) for j in scene.joint_names}
            for name, joints in starts.items()}
    out = {
        "comment": ("Start configurations for the humanoid holding the big sphere (radius 0.15 m). "
                    "Generated by models/humanoid/make_starts.py. Joint values in radians for every "
                    "URDF joint; "
                    "'base' is the loader's RpyFloatingJoint q = [roll, pitch, yaw, x, y, z] of the pelvis "
                    "for a sphere centred at the world origin (the same for both starts)."),
        "sphere": {"radius": RADIUS, "p_PelvisSphere": P_PELVIS_SPHERE.tolist(),
                   "p_TorsoSphere_at_zero_waist": [0.30, 0.0, 0.10], "height_above_soles": 1.10},
        "base": [round(float(b), 6) for b in base],
        "close": full["close"],
        "far": full["far"],
        "checks": report,
    }
    (HERE / "starts.json").write_text(json.dumps(out, indent=2) + "\n")
    write_grasp_sidecar(out)


def write_grasp_sidecar(starts: dict) -> None:
    """Write humanoid.grasp.json, the grasp-side facts sipcc_drake.grasp.sidecar reads.

    starts: the content of starts.json. The named starts take the sidecar's format
    {"base": [roll, pitch, yaw, x, y, z], "joints": {name: rad}} for the big sphere at the world
    origin; contact_links come from humanoid.json (make_humanoid.py).
    """
    contact_links = json.loads((HERE / "humanoid.json").read_text())["contact_links"]
    sidecar = {
        "comment": (
            "Grasp-side facts of the humanoid (big-sphere case), generated by "
            "models/humanoid/make_starts.py. The starts put the big sphere (radius 0.15 m, at the "
            "world origin, X_WO = identity) 0.30 m in front of the torso axis at chest height. "
            "Resolutions: the paper used 4 mm for both; at 4 mm the fingertips (radius ~8 mm) sink "
            "up to ~0.8 mm each between cloud points and inside the interpolated SDF, so the exact "
            "check (tests/grasp_checker.py, 1 mm samples, L1 over links < 1 mm) fails. "
            + RESOLUTION_NOTE
            + " solver_overrides (applied by sipcc_drake.grasp.sidecar.apply_overrides): "
            + OVERRIDES_NOTE
        ),
        "cloud_res": CLOUD_RES,
        "sdf_res": SDF_RES,
        "contact_links": contact_links,
        "starts": {
            name: {"base": starts["base"], "joints": starts[name]} for name in ("close", "far")
        },
        "solver_overrides": SOLVER_OVERRIDES,
    }
    (HERE / "humanoid.grasp.json").write_text(json.dumps(sidecar, indent=1) + "\n")


if __name__ == "__main__":
    main()
