"""The floating base's reference frame: where its roll, pitch and yaw are measured from.

The scene's RpyFloatingJoint moves the base frame F (on the robot's root body) relative to a
parent frame P. By default P is world; with a base reference R_WP it is a frame fixed on
world at the origin, turned by R_WP. Then the base entries of q are

    [roll, pitch, yaw] = RollPitchYaw(R_WP^T R_WF),   [x, y, z] = R_WP^T p_WF,

so a start facing straight down or up (pitch +/-90 deg in world, the RPY singularity) gets
small base angles when R_WP is its own orientation. The pose in world is unchanged:
R_WF = R_WP RollPitchYaw(rpy), p_WF = R_WP [x, y, z].

A reference is a 3x3 rotation matrix (numpy); None means the identity (parent = world, the
scene exactly as without a reference). Results record it as ``base_reference_R_W``.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix

from sipcc_drake.errors import InputError

#: A start whose base pitch (in its own reference) is beyond this, rad, is re-expressed about
#: a reference equal to its own orientation: the RPY Jacobian's condition grows as
#: 1/cos(pitch) (2 at 60 deg, 11 at 85 deg) and pitch is bounded at +/-(90 - 2.9) deg.
STEEP_PITCH = math.radians(60.0)
#: How far a given reference may be from orthonormal (max |R^T R - I| entry).
ORTHONORMAL_TOLERANCE = 1e-6


def reference_matrix(value, where: str) -> np.ndarray | None:
    """A base reference from a 3x3 nested list (a result's ``base_reference_R_W``).

    Returns the matrix projected onto the rotations, or None for the identity (to within
    1e-12, as a result of the default scene records it). InputError naming ``where`` unless
    it is a finite 3x3 rotation (orthonormal within ORTHONORMAL_TOLERANCE, det +1).
    """
    accepted = "must be a 3x3 rotation matrix (rows of 3 finite numbers, orthonormal, det +1)"
    try:
        R = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise InputError(f"{where} {accepted}, got {str(value)[:80]!r}") from e
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InputError(f"{where} {accepted}, got {str(value)[:80]!r}")
    error = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if error > ORTHONORMAL_TOLERANCE or np.linalg.det(R) < 0:
        raise InputError(f"{where} {accepted}; it is off by {error:.2g} (det {np.linalg.det(R):.3g})")
    if np.max(np.abs(R - np.eye(3))) <= 1e-12:
        return None
    return RotationMatrix.ProjectToRotationMatrix(R).matrix()


def reference_or_identity(R_WP: np.ndarray | None) -> np.ndarray:
    """The reference as a 3x3 matrix (the identity for None)."""
    return np.eye(3) if R_WP is None else np.asarray(R_WP, dtype=float)


def base_pose_in_world(base_q: np.ndarray, R_WP: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(R_WF (3, 3), p_WF (3,) m) of the base frame for base entries [roll, pitch, yaw, x, y, z]."""
    base_q = np.asarray(base_q, dtype=float)
    R = reference_or_identity(R_WP)
    return R @ RollPitchYaw(base_q[:3]).ToRotationMatrix().matrix(), R @ base_q[3:6]


def base_entries(R_WF: np.ndarray, p_WF: np.ndarray, R_WP: np.ndarray | None) -> np.ndarray:
    """Base entries [roll, pitch, yaw, x, y, z] (rad, m) of the pose (R_WF, p_WF) about R_WP."""
    R = reference_or_identity(R_WP)
    rpy = RollPitchYaw(RotationMatrix.ProjectToRotationMatrix(R.T @ np.asarray(R_WF, dtype=float))).vector()
    return np.concatenate([rpy, R.T @ np.asarray(p_WF, dtype=float)])


def rebase(base_q: np.ndarray, R_from: np.ndarray | None, R_to: np.ndarray | None) -> np.ndarray:
    """Base entries about R_from turned into entries about R_to: the same pose in world.

    Returns base_q itself (unchanged, bit for bit) when the two references are the same.
    """
    base_q = np.asarray(base_q, dtype=float)
    same = (R_from is None and R_to is None) or (
        R_from is not None and R_to is not None and np.array_equal(R_from, R_to))
    if same:
        return base_q
    return base_entries(*base_pose_in_world(base_q, R_from), R_to)


def steep(base_q: np.ndarray) -> bool:
    """Whether the base pitch of these entries is beyond STEEP_PITCH (or not finite)."""
    pitch = float(np.asarray(base_q, dtype=float)[1])
    return not (abs(pitch) <= STEEP_PITCH)
