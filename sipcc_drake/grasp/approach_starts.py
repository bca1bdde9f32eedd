"""Starts from any approach direction: ``approach:AZIMUTH_DEG:ELEVATION_DEG:ROLL_DEG:GAP_M``.

The circle starts (grasp.sweep_starts) sweep the palm around the object in the vertical x-z
plane; these place it on any side. The palm sits on the side of the object's centre of mass c
given by the unit vector

    d(az, el) = (cos el cos az, cos el sin az, sin el)      (world; az about +z from +x, el up)

and faces c along u = -d. Its lone finger (the palm's closing axis) points along w: at roll 0,
world +z made perpendicular to u (world +x when u is vertical), then turned about u by ROLL_DEG
(right-handed). The palm is backed off along u until the nearest link is GAP_M off the object,
exactly as a circle start (sweep_starts.start_facing), and the floating base's angles are
measured about the start's own orientation (so every approach start has base angles 0, far from
the RPY singularity).

``approach:180:0:0:GAP`` is ``circle:0:GAP`` (palm on the -x side facing +x, lone finger on
top); ``approach:0:90:0:GAP`` is ``circle:90:GAP`` (palm above facing down).

random_approaches draws such starts with a seed: d uniform on the unit sphere, roll uniform in
[0, 360) degrees, each rounded to 0.01 degree so that the start's text (and a batch run's id)
is the same on every machine.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RollPitchYaw

from sipcc_drake.errors import InputError
from sipcc_drake.grasp.starts import PalmSpec
from sipcc_drake.grasp.sweep_starts import MAX_GAP_M, facing_rotation, start_facing

#: Digits after the point of the angles random_approaches writes, degrees.
ANGLE_DECIMALS = 2

ACCEPTED = (f"approach:AZIMUTH_DEG:ELEVATION_DEG:ROLL_DEG:GAP_M, four finite numbers: the palm's side "
            f"of the object (azimuth about +z from +x, elevation up from the horizontal, within +/-90 "
            f"degrees), the lone finger's roll about the approach, degrees, and the gap from the object "
            f"to the nearest link in metres, 0 <= GAP_M <= {MAX_GAP_M:g} (e.g. approach:180:0:0:0.005)")


def parse_approach_start(text: str) -> tuple[float, float, float, float] | None:
    """(azimuth_deg, elevation_deg, roll_deg, gap_m) of ``approach:...``; None if it is not one.

    InputError (field ``start``) naming what is accepted when it starts with ``approach`` but is
    not four finite numbers with |elevation| <= 90 and 0 <= GAP_M <= MAX_GAP_M.
    """
    text = str(text).strip()
    if text.split(":", 1)[0].strip().lower() != "approach":
        return None
    parts = text.split(":")
    try:
        if len(parts) != 5:
            raise ValueError(text)
        azimuth, elevation, roll, gap = (float(x) for x in parts[1:])
    except ValueError as e:
        raise InputError(f"{text!r} is not {ACCEPTED}", field="start") from e
    values = (azimuth, elevation, roll, gap)
    if not (all(math.isfinite(v) for v in values) and abs(elevation) <= 90.0 and 0.0 <= gap <= MAX_GAP_M):
        raise InputError(f"{text!r} is not {ACCEPTED}", field="start")
    return values


def side_direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """d(az, el): the unit vector from the object's centre toward the palm, world."""
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def approach_frame(azimuth_deg: float, elevation_deg: float,
                   roll_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """(u, w): the unit approach (palm normal) and lone-finger directions of the start, world."""
    u = -side_direction(azimuth_deg, elevation_deg)
    up = np.array([0.0, 0.0, 1.0]) if abs(u[2]) < 1.0 - 1e-9 else np.array([1.0, 0.0, 0.0])
    w0 = up - (up @ u) * u
    w0 /= np.linalg.norm(w0)
    r = math.radians(roll_deg)
    w = math.cos(r) * w0 + math.sin(r) * np.cross(u, w0)  # w0 turned about u by the roll
    return u, w / np.linalg.norm(w)


def approach_reference(base_frame_rpy, palm: PalmSpec,
                       start: tuple[float, float, float, float]) -> np.ndarray:
    """(3, 3) R_WF of the floating joint's frame F at the start: its base reference.

    base_frame_rpy: the robot's RobotModel.base_frame_rpy (R_BF of F on the root body B);
    start: parse_approach_start's tuple.
    """
    u, w = approach_frame(*start[:3])
    R_BF = RollPitchYaw(np.asarray(base_frame_rpy, dtype=float)).ToRotationMatrix()
    return (facing_rotation(palm, u, w) @ R_BF).matrix()


def approach_start(setup, palm: PalmSpec, start: tuple[float, float, float, float],
                   joints: dict[str, float] | None = None) -> np.ndarray:
    """q of the approach start (parse_approach_start's tuple) on a GraspSetup; joints: the palm's
    ``close`` ones by default."""
    azimuth, elevation, roll, gap = start
    u, w = approach_frame(azimuth, elevation, roll)
    return start_facing(setup, palm, u, facing_rotation(palm, u, w), gap, joints,
                        label=f"approach start {azimuth:g}:{elevation:g}:{roll:g}")


def random_approaches(count: int, seed: int, gap_m: float) -> list[str]:
    """``count`` approach start texts at gap_m (m): sides uniform on the sphere, rolls uniform,
    drawn by numpy's default generator from ``seed`` and rounded to ANGLE_DECIMALS."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        d = rng.standard_normal(3)
        d /= np.linalg.norm(d)
        azimuth = math.degrees(math.atan2(d[1], d[0])) % 360.0
        elevation = math.degrees(math.asin(max(-1.0, min(1.0, d[2]))))
        roll = float(rng.uniform(0.0, 360.0))
        angles = [round(v, ANGLE_DECIMALS) + 0.0 for v in (azimuth, elevation, roll)]
        out.append("approach:" + ":".join(f"{v:.{ANGLE_DECIMALS}f}" for v in angles) + f":{gap_m:g}")
    return out
