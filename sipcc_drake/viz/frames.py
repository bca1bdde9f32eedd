"""One drawable moment of a grasp solve (pose, index points, forces, label) and where it comes from.

A GraspFrame is plain arrays in world W, so frames can be collected cheaply during a solve and
drawn later (live, or into a recording). Forces are those the robot applies to the object.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sipcc_drake.errors import InputError
from sipcc_drake.grasp.friction import force_directions

logger = logging.getLogger(__name__)

#: Index points with a normal force above this carry force, N (the brief's and schema's 1e-6 N).
CARRYING_THRESHOLD = 1e-6


@dataclass
class GraspFrame:
    """The robot at q with its index points and their forces, all in W (SI).

    q: (nq,) plant positions. points_W: (N, 3) index points, m. carrying: (N,) bool, normal
    force above the threshold. normal_forces_W, friction_forces_W: (N, 3) N, the normal and
    the friction part of the force at each point. label: text shown with the frame (lines
    separated by newlines). k: outer iteration (-1: the start; None: not an iteration).
    guards_W: (M, 3) m, the guard points of the iteration's MPCC (rows g >= 0 without force).
    """

    q: np.ndarray
    points_W: np.ndarray
    carrying: np.ndarray
    normal_forces_W: np.ndarray
    friction_forces_W: np.ndarray
    label: str = ""
    k: int | None = None
    guards_W: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.q = np.asarray(self.q, dtype=float).ravel()
        self.guards_W = np.zeros((0, 3)) if self.guards_W is None else (
            np.asarray(self.guards_W, dtype=float).reshape(-1, 3))
        self.points_W = np.asarray(self.points_W, dtype=float).reshape(-1, 3)
        n = len(self.points_W)
        self.carrying = np.asarray(self.carrying, dtype=bool).reshape(-1)
        self.normal_forces_W = np.asarray(self.normal_forces_W, dtype=float).reshape(-1, 3)
        self.friction_forces_W = np.asarray(self.friction_forces_W, dtype=float).reshape(-1, 3)
        for name in ("carrying", "normal_forces_W", "friction_forces_W"):
            if len(getattr(self, name)) != n:
                raise InputError(f"GraspFrame.{name} has {len(getattr(self, name))} rows; "
                                 f"points_W has {n}: one row per index point is required")

    @classmethod
    def pose_only(cls, q: np.ndarray, label: str = "", k: int | None = None) -> GraspFrame:
        """A frame with the robot at q and no index points."""
        empty = np.zeros((0, 3))
        return cls(q, empty, np.zeros(0, dtype=bool), empty, empty, label, k)


def _number(value: Any) -> str:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return "?"
    return f"{v:.2e}" if math.isfinite(v) else "nan"


def iteration_label(k: int | str, metrics: dict[str, Any]) -> str:
    """The metrics text of a frame: iteration, merit, penetration, gap, balance, carrying count.

    metrics may hold merit, penetration (m), gap (N*m), balance (N and N*m), carrying, index,
    guards (a count; shown when > 0).
    """
    head = f"K {k}" if isinstance(k, int) else str(k)
    if "merit" in metrics:
        head += f"  MERIT {_number(metrics['merit'])}"
    lines = [head]
    parts = []
    if "penetration" in metrics:
        parts.append(f"PEN {_number(metrics['penetration'])} M")
    if "gap" in metrics:
        parts.append(f"GAP {_number(metrics['gap'])} NM")
    if parts:
        lines.append("  ".join(parts))
    parts = []
    if "balance" in metrics:
        parts.append(f"BAL {_number(metrics['balance'])}")
    if "carrying" in metrics:
        total = f"/{metrics['index']}" if "index" in metrics else ""
        parts.append(f"LOADED {metrics['carrying']}{total}")
    if metrics.get("guards"):
        parts.append(f"GUARDS {metrics['guards']}")
    if parts:
        lines.append("  ".join(parts))
    return "\n".join(lines)


def frame_from_forces(setup, q: np.ndarray, Y: np.ndarray, Z: np.ndarray, *, label: str = "",
                      k: int | None = None, threshold: float = CARRYING_THRESHOLD,
                      guards: np.ndarray | None = None) -> GraspFrame:
    """A frame from a grasp iterate: index points Y (N, 2) [link, cloud point], forces Z (N, r),
    and optionally guard points (M, 2) of the same layout.

    Z holds the friction-edge magnitudes first and the normal magnitude last (GraspProblem's
    layout); force directions are recomputed from the cloud normals of ``setup`` (a GraspSetup).
    """
    Y = np.asarray(Y)
    points = Y[:, 1].astype(np.int64) if len(Y) else np.zeros(0, dtype=np.int64)
    edges = int(setup.settings.contact.num_friction_edges)
    # a robust grasp's Z (N, S r) holds S fields: the first, gravity's, is drawn
    Z = np.asarray(Z, dtype=float).reshape(len(points), -1)[:, : edges + 1] if len(points) else (
        np.zeros((0, edges + 1)))
    directions = force_directions(setup.cloud_W.normals[points], edges)  # (N, r, 3)
    normal = Z[:, edges, None] * directions[:, edges, :]
    friction = np.einsum("nj,njk->nk", Z[:, :edges], directions[:, :edges, :])
    carrying = Z[:, edges] > threshold
    guards_W = None
    if guards is not None and len(guards):
        guards_W = setup.cloud_W.points[np.asarray(guards)[:, 1].astype(np.int64)]
    return GraspFrame(q, setup.cloud_W.points[points], carrying, normal, friction, label, k, guards_W)


def frame_from_contacts(q: np.ndarray, contacts: list[dict], *, label: str = "", k: int | None = None,
                        threshold: float = CARRYING_THRESHOLD, where: str = "contacts") -> GraspFrame:
    """A frame from JSON contacts (docs/result_schema.md: point_W, normal_W, force_W, normal_force).

    The normal part is ``normal_force * -normal_W``, the friction part the rest of force_W.
    Raises InputError naming ``where`` for a contact missing a field or with a malformed one.
    """
    points, normals, forces, magnitudes = [], [], [], []
    for i, contact in enumerate(contacts):
        try:
            points.append([float(v) for v in contact["point_W"]])
            normals.append([float(v) for v in contact["normal_W"]])
            forces.append([float(v) for v in contact["force_W"]])
            magnitudes.append(float(contact["normal_force"]))
        except (KeyError, TypeError, ValueError) as e:
            raise InputError(f"{where}[{i}]: needs point_W, normal_W, force_W (3 numbers each) and "
                             f"normal_force (a number): {e!r}") from e
        if not (len(points[-1]) == len(normals[-1]) == len(forces[-1]) == 3):
            raise InputError(f"{where}[{i}]: point_W, normal_W and force_W must have 3 numbers each")
    n = len(points)
    normals_arr = np.asarray(normals, dtype=float).reshape(n, 3)
    forces_arr = np.asarray(forces, dtype=float).reshape(n, 3)
    magnitudes_arr = np.asarray(magnitudes, dtype=float).reshape(n)
    normal = -magnitudes_arr[:, None] * normals_arr
    return GraspFrame(q, np.asarray(points, dtype=float).reshape(n, 3), magnitudes_arr > threshold,
                      normal, forces_arr - normal, label, k)


class FrameRecorder:
    """A solve_grasp callback that keeps one GraspFrame per outer iteration, and never raises.

    ``frames`` can be drawn afterwards (write_result_html(result, path, frames=recorder.frames)).
    Each call copies q, Y and Z and does a few numpy operations on the index points. Under
    restarts the iterations count from 0 again in every attempt: from the second attempt on,
    the labels say which one ("TRY 2  K 0").
    """

    def __init__(self, setup, threshold: float = CARRYING_THRESHOLD) -> None:
        self.setup = setup
        self.threshold = threshold
        self.frames: list[GraspFrame] = []
        self.errors = 0
        self.attempt = 1
        self._last_k: int | None = None

    def frame(self, record, state) -> GraspFrame:
        """The frame of one outer iteration (record: IterationRecord, state: SipccState)."""
        k = int(state.k)
        if self._last_k is not None and k <= self._last_k:
            self.attempt += 1  # a fresh attempt has begun
        self._last_k = k
        frame = frame_from_forces(self.setup, state.x, state.Y, state.Z, k=k, threshold=self.threshold,
                                  guards=getattr(state, "guards", None))
        frame.label = iteration_label(k if self.attempt == 1 else f"TRY {self.attempt}  K {k}", {
            "merit": record.merit, "penetration": record.penetration, "gap": record.gap,
            "balance": record.balance_residual, "carrying": int(frame.carrying.sum()),
            "index": len(frame.points_W), "guards": len(frame.guards_W)})
        return frame

    def __call__(self, record, state) -> None:
        """Keep the frame of this outer iteration; log (once) and swallow any error; return None."""
        try:
            self.frames.append(self.frame(record, state))
        except Exception:  # a drawing problem must never stop the solver
            self.errors += 1
            if self.errors == 1:
                logger.exception("visualization: could not record outer iteration %s",
                                 getattr(state, "k", "?"))
        return None
