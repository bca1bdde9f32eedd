"""The MuJoCo engine's own knobs (the hold test itself is HoldSettings', shared with Drake)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from sipcc_drake.physics.coacd_pieces import CoacdSettings
from sipcc_drake.physics.mujoco_surface_prisms import SurfacePrismSettings
from sipcc_drake.physics.settings import HoldSettings
from sipcc_drake.validation import check_fields


@dataclass(frozen=True)
class MujocoSettings:
    """How the MuJoCo engine (mujoco_engine.py) models contact and integrates (SI units).

    The time step, the joint PD gains and the test durations and limits come from HoldSettings.
    A HoldSettings that carries a field ``mujoco_<name>`` overrides ``<name>`` here
    (from_hold_settings), so these can move into HoldSettings without changing callers.

    Contact (MuJoCo's soft constraints, one set for every robot-object pair):
    contact_time_constant_s: solref[0], the time constant of the contact's spring-damper, s
        (0.005 here, MuJoCo's default 0.02; raised to 2 time steps when smaller, as MuJoCo
        advises). It sets how far a pressed contact sinks: at 1 ms steps and 0.005 s, the 1 kg
        sphere resting on a plate sinks 0.013 mm.
    contact_damping_ratio: solref[1] (1: critical).
    contact_solimp: solimp (d0, dwidth, width m, midpoint, power): impedance 0.95 at zero
        penetration rising to 0.99 at 1 mm (MuJoCo's default is 0.9 -> 0.95).
    friction_cone: "elliptic" (the true Coulomb cone, as the solver's result assumes with its
        inscribed pyramid) or "pyramidal" (MuJoCo's default).
    impratio: ratio of frictional to normal constraint impedance (1: MuJoCo's default; larger
        values make friction stiffer, less creep under a sustained tangential load, and are
        recommended for grasping with the elliptic cone). 10 here.
    condim: 3 (sliding friction) or 4 (plus torsional friction about the normal; no rolling).
    torsional_friction_m: friction[1] when condim >= 4, m (MuJoCo's default 0.005).
    multiccd: several contact points per pair of convex geoms (MuJoCo's multiccd flag): a pad
        flat on a face gets a patch of points instead of one, so it resists tilting.

    Solver and integrator:
    integrator: "discrete" (MuJoCo >= 3.13: the velocity update implicit in damping AND stiffness,
        the position actuators' kp included, merged with the constraint solve), "implicitfast"
        (implicit in damping only), "implicit", "Euler" or "RK4". "discrete" because the joint PD
        is stiff: with implicitfast at 1 ms, kp = 4e4 blew the humanoid's fingers up, and the
        verdicts of the wine glass (close) and the humanoid (close, no feed-forward) differed from
        those at 0.25 ms steps, which "discrete" at 1 ms reproduces.
    solver_iterations, solver_tolerance: MuJoCo's Newton solver iterations and tolerance.
    noslip_iterations: MuJoCo's post-solve no-slip iterations (0: off, the default).
    joint_armature: added to every robot joint's armature, kg*m^2 (0: the URDF's inertia only).

    Object geometry (a convex object is always its own mesh):
    object_pieces: how a non-convex object becomes convex pieces: "coacd" (CoACD,
        coacd_pieces.py; ~150-200 pieces for the bowl or the glass, standing up to 2.7 mm proud of
        their 3 mm walls), "prisms" (one thin prism under each triangle,
        mujoco_surface_prisms.py: the exact surface, 15-18 thousand geoms, several times slower), or
        "auto" (the default): prisms for a thin-walled object (2 volume / area under 1 cm), CoACD
        otherwise. On Table I's bowl close grasp CoACD's pieces, proud of the wall, dropped the
        bowl (50 mm) where prisms and Drake's exact mesh hold it (0.36 and 0.30 mm).
    coacd: the CoACD parameters (object_pieces "coacd").
    allow_decompose: False: a non-convex object without cached CoACD pieces is an error, not a
        15-min CoACD run.
    prisms: the prism depths (object_pieces "prisms").

    Run:
    lost_factor: the settle stops early when the object has moved more than this many times
        the settle's translation limit (it fell); None: always the full duration.
    max_contacts_reported: at most this many contacts at the end of the settle are listed in
        the result's "mujoco" diagnostics.
    unstable_deflection: a joint this far from its q at the end of the settle (rad or m) gets a
        warning note (0.1; a held joint deflects by about 1e-4).
    """

    contact_time_constant_s: float = 0.005
    contact_damping_ratio: float = 1.0
    contact_solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    friction_cone: str = "elliptic"
    impratio: float = 10.0
    condim: int = 3
    torsional_friction_m: float = 0.005
    multiccd: bool = True
    integrator: str = "discrete"
    solver_iterations: int = 100
    solver_tolerance: float = 1e-10
    noslip_iterations: int = 0
    joint_armature: float = 0.0
    object_pieces: str = "auto"
    coacd: CoacdSettings = field(default_factory=CoacdSettings)
    allow_decompose: bool = True
    prisms: SurfacePrismSettings = field(default_factory=SurfacePrismSettings)
    lost_factor: float | None = 10.0
    max_contacts_reported: int = 40
    unstable_deflection: float = 0.1

    def __post_init__(self) -> None:
        check_fields(
            self,
            positive=("contact_time_constant_s", "impratio", "torsional_friction_m", "solver_tolerance",
                      "lost_factor", "unstable_deflection"),
            non_negative=("contact_damping_ratio", "noslip_iterations", "joint_armature",
                          "max_contacts_reported"),
            at_least_one=("solver_iterations",),
            choices={"friction_cone": ("elliptic", "pyramidal"), "condim": (3, 4),
                     "integrator": ("discrete", "implicitfast", "implicit", "Euler", "RK4"),
                     "object_pieces": ("auto", "coacd", "prisms")},
        )

    @classmethod
    def from_hold_settings(cls, settings: HoldSettings) -> MujocoSettings:
        """These defaults, with any ``mujoco_<name>`` field of settings taking ``<name>``'s place."""
        overrides = {}
        for f in dataclasses.fields(cls):
            name = f"mujoco_{f.name}"
            if hasattr(settings, name):
                overrides[f.name] = getattr(settings, name)
        return cls(**overrides)
