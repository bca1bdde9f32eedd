"""Load scenarios of a robust grasp: gravity alone, then gravity plus each disturbance wrench.

A robust grasp (``--robust``) must hold, at one pose and one set of contacts, a force field for
every scenario. Scenario 0 is the paper's: the object's weight alone. Scenario j >= 1 adds the
disturbance wrench w_j = (force (3,) N, torque about the centre of mass (3,) N*m), world frame.

The default disturbance set is SCALE * m * g along +x, -x, +y, -y, +z, -z as forces at the centre
of mass, without torques: the same six pushes as the hold check's push test (sipcc-hold --push),
so that a robust grasp is solved for what it is tested on. Pure torques are a different
disturbance (a twist of the object in the hand) with no natural scale from the weight alone;
a user list can hold them.

A wrench file is JSON: ``{"wrenches": [[fx, fy, fz], [fx, fy, fz, tx, ty, tz], ...]}`` or that
list alone; 3 numbers are a force at the centre of mass, 6 a force and a torque (N, N*m, world).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sipcc_drake.errors import InputError
from sipcc_drake.json_file import json_type, read_json_file

#: the names of the default disturbances, in their order
AXIS_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")
#: the default SCALE of --robust: pushes of half the object's weight (the issue's target)
DEFAULT_SCALE = 0.5


@dataclass(frozen=True)
class RobustSolveSettings:
    """How a robust grasp is solved (grasp/robust.py, solve_from_plain). The first way, a cold
    robust solve from the start with a plain grasp's force weight, is
    ``RobustSolveSettings(from_plain=False, force_weight_factor=1)``.

    from_plain: solve the plain grasp first and start the robust solve from its pose, index points
        and gravity field (every scenario's field; the pushes' balance is then off by their wrench
        alone). Cold, the gripper's robust solves on the sphere and the bowl stalled (balance about
        0.16, SNOPT 41). direct_iterations and ramp apply only with from_plain.
    direct_iterations: outer iterations the robust solve at the full disturbances gets, from the
        plain grasp, before the ramp is tried (count; 15). The gripper's wine glass and the
        humanoid's big sphere converge within it (10 and 1 iterations); the bowl's stalled.
    ramp: when the direct solve did not converge (or direct_iterations is 0), the robust grasp is
        solved again from the plain grasp with the disturbances scaled by each of these fractions
        in turn, each stage from the last (dimensionless, increasing, ending at 1; (0.2, 0.5, 1):
        the bowl converges through it). Empty: no ramp, the direct solve gets every iteration.
    force_weight_factor: the robust objective weighs the mean normal force over the scenarios by
        this times the plain grasp's force weight (dimensionless; 10). At 1 the glass's cold
        solve held the +x push with 38 N of normal force for a 1 N glass, its foot wedged between
        palm and knuckles: forces a position-held hand cannot press (the knuckle force passes
        through the joint axes); and the bowl's ramp failed at its 0.5 stage.
    friction_margin: fraction of the friction coefficient every field of the robust solve leaves
        unused, on top of ContactSettings.friction_margin (dimensionless, in [0, 1); 0.1, 0: off).
        The robust objective drives normal forces down, so at 0 its fields sit at the edge of their
        cones (the bowl's at 0.87 to 1.0 of mu at every loaded contact); the physics produces a
        field of its own, and at the edge it slips. Session 8, with margin_ramp (0.2,): the wine
        glass passed 6 / 5 pushes (Drake / MuJoCo) instead of 6 / 4 (README "Robust grasps").
    margin_ramp: friction margins tried once a robust stage has converged (at friction_margin),
        each stage at the full disturbances, started from the last converged one and given at most
        direct_iterations outer iterations (or the limit's when direct_iterations is 0); the first
        that does not converge ends the ramp, and the last converged stage is returned
        (dimensionless, increasing, in (0, 1); (0.2,); empty: off; margins not above
        friction_margin are skipped).
        Solved through the ramp at 0.2 from the plain grasp, the glass did not converge; from its
        grasp at 0.1 the 0.2 stage converged in 10 iterations. From its grasp at 0 no margin
        stage converged (0.05 and 0.1; 15 and 30 iterations).
    margin_time_factor: a margin stage may take at most this times the seconds of the stages
        before it (dimensionless, > 0; 1). It is an extra: without a bound the humanoid's 0.2
        stage ran 15 iterations of about 60 s each and failed (985 s against its plain 24 s),
        while the glass's and the bowl's 0.2 stages took 26 s and 11 s after 169 s and 34 s.
    other_plain_starts: when the plain grasp's contacts cannot hold the disturbances (the check of
        grasp/contact_capacity.py), plain grasps from at most this many other starts
        (RobustSettings.other_starts: a pinch of a thin wall, grasp/pinch_starts.py, then the far
        start, then the auto start candidates) are solved in turn, and the robust stages start
        from the first that converges with contacts that can; when none can, from the first plain
        grasp (count; 3; 0: off). The gripper's close-start sphere grasp, a cradle on the palm and
        finger b, cannot (0.22, L1 of N and N*m, left of the +y push at 0.5 m g) and its robust
        stages never converged; the far start's three-finger grasp can.
    capacity_distance: cloud points within this of a contact link count as the plain grasp's
        contacts for that check (m; 1e-3: the wine glass's close-start grasp holds the pushes
        there, the sphere's and the bowl's do not).
    capacity_tolerance: the check passes when every scenario's best field balances to within this
        fraction of the object's weight (L1 over force and torque, N and N*m; 0.01).
    other_starts_time_factor: the other starts' plain stages together may take at most this times
        the seconds of the first plain stage (dimensionless, > 0; 1). The bowl's close-start grasp
        fails the check too (0.037 of +y left for a 0.98 N bowl); its rim pinch converges within
        the bound (13 iterations, 5 s against its 9 s plain stage), where before neither its far
        start's plain grasp nor the first candidate's did (60 iterations, 7 s and 45 s against
        its 12 s plain stage); bounded, they cost it at most one more plain solve.
    """

    from_plain: bool = True
    direct_iterations: int = 15
    ramp: tuple[float, ...] = (0.2, 0.5, 1.0)
    force_weight_factor: float = 10.0
    friction_margin: float = 0.1
    margin_ramp: tuple[float, ...] = (0.2,)
    margin_time_factor: float = 1.0
    other_plain_starts: int = 3
    capacity_distance: float = 1e-3
    capacity_tolerance: float = 0.01
    other_starts_time_factor: float = 1.0

    def __post_init__(self) -> None:
        k = self.other_plain_starts
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise InputError(f"must be a whole number >= 0, got {k!r}", field="robust.other_plain_starts")
        for name in ("capacity_distance", "capacity_tolerance", "other_starts_time_factor"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise InputError(f"must be a finite number > 0, got {v!r}", field=f"robust.{name}")
        f = self.force_weight_factor
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not (math.isfinite(f) and f >= 0):
            raise InputError(f"must be a finite number >= 0, got {f!r}", field="robust.force_weight_factor")
        m = self.friction_margin
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not 0.0 <= m < 1.0:
            raise InputError(f"must be a number in [0, 1), got {m!r}", field="robust.friction_margin")
        t = self.margin_time_factor
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not (math.isfinite(t) and t > 0):
            raise InputError(f"must be a finite number > 0, got {t!r}", field="robust.margin_time_factor")
        n = self.direct_iterations
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise InputError(f"must be a whole number >= 0, got {n!r}", field="robust.direct_iterations")
        ramp = tuple(self.ramp)
        ok = all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in ramp)
        increasing = ok and all(0.0 < b and a < b for a, b in zip((0.0,) + ramp, ramp))
        if not ok or (ramp and (ramp[-1] != 1.0 or not increasing)):
            raise InputError(
                f"must be increasing fractions in (0, 1] ending at 1, or empty; got {self.ramp!r}",
                field="robust.ramp")
        margins = tuple(self.margin_ramp)
        ok = all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                 for v in margins)
        if not ok or not all(a < b < 1.0 for a, b in zip((0.0,) + margins, margins)):
            raise InputError(f"must be increasing margins in (0, 1), or empty; got {self.margin_ramp!r}",
                             field="robust.margin_ramp")
        if n == 0 and not ramp:
            raise InputError("of 0 needs a ramp (got an empty one)", field="robust.direct_iterations")

    def describe(self) -> dict:
        """The settings as plain JSON values."""
        return {"from_plain": bool(self.from_plain), "direct_iterations": int(self.direct_iterations),
                "ramp": [float(v) for v in self.ramp], "force_weight_factor": float(self.force_weight_factor),
                "friction_margin": float(self.friction_margin),
                "margin_ramp": [float(v) for v in self.margin_ramp],
                "margin_time_factor": float(self.margin_time_factor),
                "other_plain_starts": int(self.other_plain_starts),
                "capacity_distance": float(self.capacity_distance),
                "capacity_tolerance": float(self.capacity_tolerance),
                "other_starts_time_factor": float(self.other_starts_time_factor)}


@dataclass(frozen=True)
class RobustSettings:
    """What a robust grasp must resist besides gravity.

    scale: the default disturbances' magnitude as a fraction of the object's weight m*g
        (dimensionless; 0.5 = half the weight). Ignored when wrenches is given.
    wrenches: the disturbance wrenches, each (fx, fy, fz, tx, ty, tz) in N and N*m, world frame,
        torque about the centre of mass; None: the six axis forces of scale * m * g.
    names: a label per wrench (None: "+x".."-z" for the default set, "w1".. for a list).
    solve: how the robust grasp is solved (RobustSolveSettings).
    other_starts: not a setting but the caller's source of other starts for
        RobustSolveSettings.other_plain_starts: other_starts(i) for i = 1, 2, ... gives (setup,
        q_start, label) or None when there are no more (grasp.robust_starts.other_starts_of; the
        grasp.restarts NextStart shape). None: there are none. Carried here so that every path to
        the robust solve (the restarts' attempts included) gets it; not compared, not described.
    """

    scale: float = DEFAULT_SCALE
    wrenches: tuple[tuple[float, ...], ...] | None = None
    names: tuple[str, ...] | None = None
    solve: RobustSolveSettings = RobustSolveSettings()
    other_starts: Callable | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.wrenches is None:
            if isinstance(self.scale, bool) or not isinstance(self.scale, (int, float)) or not (
                    math.isfinite(self.scale) and self.scale > 0):
                raise InputError(
                    f"must be a finite number > 0 (a fraction of the weight), got {self.scale!r}",
                    field="robust")
            return
        if not len(self.wrenches):
            raise InputError("wrenches is empty; expected at least one disturbance wrench", field="robust")
        for i, w in enumerate(self.wrenches):
            if len(w) != 6 or not all(math.isfinite(float(v)) for v in w):
                raise InputError(
                    f"wrenches[{i}] must be 6 finite numbers (fx, fy, fz, tx, ty, tz), got {w!r}",
                    field="robust")
        if self.names is not None and len(self.names) != len(self.wrenches):
            raise InputError(f"has {len(self.names)} names for {len(self.wrenches)} wrenches", field="robust")

    def disturbances(self, weight: float) -> tuple[np.ndarray, tuple[str, ...]]:
        """((D, 6) wrenches in N and N*m, their D names) for an object of weight m*g (N)."""
        if self.wrenches is None:
            W = np.zeros((6, 6))
            for k in range(3):
                W[2 * k, k] = self.scale * weight
                W[2 * k + 1, k] = -self.scale * weight
            return W, AXIS_NAMES
        W = np.asarray(self.wrenches, dtype=float).reshape(-1, 6)
        names = self.names or tuple(f"w{i + 1}" for i in range(len(W)))
        return W, tuple(names)

    def scaled(self, fraction: float) -> "RobustSettings":
        """These settings with every disturbance times fraction (a stage of the ramp)."""
        if self.wrenches is None:
            return dataclasses.replace(self, scale=self.scale * fraction)
        wrenches = tuple(tuple(v * fraction for v in w) for w in self.wrenches)
        return dataclasses.replace(self, wrenches=wrenches)

    def describe(self) -> dict:
        """The settings as plain JSON values (the result's settings.robust)."""
        return {
            "scale": None if self.wrenches is not None else float(self.scale),
            "wrenches": None if self.wrenches is None else [list(map(float, w)) for w in self.wrenches],
            "names": None if self.names is None else list(self.names),
            "solve": self.solve.describe(),
        }


def read_wrench_file(path: str | Path) -> RobustSettings:
    """RobustSettings from a wrench file (module docstring); InputError naming the file and entry."""
    data = read_json_file(path, "wrench file")
    name = f"wrench file {str(path)!r}"
    if isinstance(data, dict):
        if "wrenches" not in data:
            raise InputError(f"{name}: expected an object with a 'wrenches' list, or a list; "
                             f"got an object with keys {sorted(data)}")
        data = data["wrenches"]
    if not isinstance(data, list) or not data:
        raise InputError(f"{name}: 'wrenches' must be a non-empty list of [fx, fy, fz] or "
                         f"[fx, fy, fz, tx, ty, tz]; got {json_type(data)}")
    wrenches = []
    for i, entry in enumerate(data):
        ok = isinstance(entry, list) and len(entry) in (3, 6) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in entry)
        if not ok:
            raise InputError(f"{name}: wrenches[{i}] must be 3 or 6 finite numbers (N, N*m), got {entry!r}")
        wrenches.append(tuple(float(v) for v in entry) + (0.0,) * (6 - len(entry)))
    return RobustSettings(wrenches=tuple(wrenches))


def parse_robust(text: str) -> RobustSettings:
    """--robust's value: a SCALE (fraction of the weight) or the path of a wrench file."""
    try:
        scale = float(text)
    except ValueError:
        return read_wrench_file(text)
    return RobustSettings(scale=scale)


def stack_scenarios(
    s0: np.ndarray, B: np.ndarray, offsets: np.ndarray, force_dim: int
) -> tuple[np.ndarray, np.ndarray]:
    """The aggregate of S force fields from that of one: (s0 (6S,), B (6S, N S r)).

    s0 (m,), B (m, N r): one field's s = s0 + B vec(Z) (columns i*r + c). offsets (S, m): what
    each scenario adds to s0. The stacked Z is (N, S r), point i's field j at columns j*r + c,
    so vec(Z) column i*S*r + j*r + c; scenario j's rows are j*m .. j*m + m - 1 and see field j only.
    """
    s0 = np.asarray(s0, dtype=float).ravel()
    B = np.asarray(B, dtype=float)
    offsets = np.asarray(offsets, dtype=float)
    S, m, r = len(offsets), len(s0), int(force_dim)
    N = B.shape[1] // r
    stacked = np.zeros((S, m, N, S, r))
    block = B.reshape(m, N, r)
    for j in range(S):
        stacked[j, :, :, j, :] = block
    return (s0[None, :] + offsets).ravel(), stacked.reshape(S * m, N * S * r)


def stack_cones(A: np.ndarray, num_scenarios: int) -> np.ndarray:
    """(m_h, r) one field's conic rows to the (S m_h, S r) block diagonal of S fields."""
    A = np.asarray(A, dtype=float)
    m_h, r = A.shape
    out = np.zeros((num_scenarios, m_h, num_scenarios, r))
    for j in range(num_scenarios):
        out[j, :, j, :] = A
    return out.reshape(num_scenarios * m_h, num_scenarios * r)
