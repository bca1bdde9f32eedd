"""Settings of the stable-grasp formulation (paper Sec. IV), one dataclass per concern, and the
solver preset for grasps (default_grasp_solver_settings)."""

from __future__ import annotations

from dataclasses import dataclass

from sipcc_drake.errors import InputError
from sipcc_drake.sipcc.settings import (
    ComplementaritySchedule,
    ElasticComplementaritySettings,
    ExchangeSettings,
    ForcePolishSettings,
    ForceSupportSettings,
    FullStepQueueSettings,
    GuardSettings,
    LineSearchSettings,
    MeritWeights,
    MpccSettings,
    RefinementSettings,
    SipccSettings,
    TerminationSettings,
)


@dataclass(frozen=True)
class DiscretizationSettings:
    """Resolutions of the object point cloud and of the link signed distance fields.

    cloud_spacing: m, spacing of object surface samples (paper: 1e-3; 4e-3 humanoid).
    sdf_resolution: m, voxel size of the link SDF grids (paper: 8e-4; 4e-3 humanoid).
    """

    cloud_spacing: float = 1e-3
    sdf_resolution: float = 8e-4

    def __post_init__(self) -> None:
        for name in ("cloud_spacing", "sdf_resolution"):
            value = getattr(self, name)
            if not value > 0:
                raise InputError(f"{name} must be > 0 metres, got {value!r}")


@dataclass(frozen=True)
class ContactSettings:
    """Contact model.

    friction: Coulomb coefficient; None takes the object's default (paper: 0.7).
    num_friction_edges: edges of the friction pyramid (paper: 6).
    friction_margin: fraction of the coefficient the solver leaves unused (ours; paper: 0): its
        pyramid uses (1 - margin) * mu, so no loaded contact ends at the edge of the true cone,
        where a physical contact creeps.
    """

    friction: float | None = None
    num_friction_edges: int = 6
    friction_margin: float = 0.0

    def __post_init__(self) -> None:
        if self.friction is not None and not self.friction >= 0:
            raise InputError(f"friction must be >= 0, got {self.friction!r}")
        if not 0.0 <= self.friction_margin < 1.0:
            raise InputError(f"friction_margin must be in [0, 1), got {self.friction_margin!r}")
        if self.num_friction_edges < 3:
            raise InputError(
                f"num_friction_edges must be >= 3, got {self.num_friction_edges!r}"
            )


@dataclass(frozen=True)
class ObjectiveSettings:
    """Weights of the optional objective terms.

    start_weight: 1/rad^2 (and 1/m^2), weight of ||q - q_start||^2.
    force_weight: 1/N, weight of the sum of normal forces.
    """

    start_weight: float = 1e-2
    force_weight: float = 1e-3


@dataclass(frozen=True)
class SelfCollisionSettings:
    """Robot self-collision through SceneGraph distance queries on the links' convex hulls.

    enabled: add the constraint to every MPCC.
    min_distance: m, least signed distance allowed between unfiltered link pairs.
    influence_distance: m, pairs farther than min_distance + this are ignored.
    """

    enabled: bool = True
    min_distance: float = 0.0
    influence_distance: float = 0.01


@dataclass(frozen=True)
class OracleSettings:
    """The oracles of paper Sec. IV.D.

    lso_neighbourhood: number of cloud points nearest the MVO point searched by LSO (paper: 2000).
    balance_weight: w1, weight of the balance score -s0 . s_z(x, y, 1).
    distance_weight: w2, weight of the contact score exp(-g / distance_scale).
    distance_scale: m, length that makes the contact score discriminate (the paper
        writes exp(-g) with g in metres, which is nearly flat at millimetre scale).
    max_link_distance: m, links farther than this from the object get no new point.
    """

    lso_neighbourhood: int = 2000
    balance_weight: float = 1.0
    distance_weight: float = 1.0
    distance_scale: float = 0.01
    max_link_distance: float = float("inf")


@dataclass(frozen=True)
class GuardPointSettings:
    """Which cloud points guard the MPCC against a link passing through the object (ours).

    Used when the solver's SipccSettings.guards.enabled, and only for thin-walled objects
    (GraspSetup.wall_thickness below ``max_wall_thickness``): a link can pass a thin wall in one
    step, while one entering a solid is caught by its deepest point. Over cloud seeds 0-5 guards
    took the bowl rows from 88 to 42 s in all and the wine glass rows from 18 to 12 s, and the
    sphere's from 19 to 28 s. Per link within ``distance`` of the object: the cloud thinned to
    one point per ``spacing`` cube, its points within ``distance`` of the link, the
    ``max_per_link`` closest of them.

    max_wall_thickness: m (bowl and wine glass: 3 mm; sphere: 42 mm).
    distance: m, reach of the guards around each link.
    spacing: m, edge of the cubes that thin the cloud (a finger is about 20 mm thick).
    max_per_link: count.
    """

    max_wall_thickness: float = 0.01
    distance: float = 0.03
    spacing: float = 0.008
    max_per_link: int = 24

    def __post_init__(self) -> None:
        if not self.max_wall_thickness >= 0:
            raise InputError(
                f"GuardPointSettings.max_wall_thickness must be >= 0 metres, got {self.max_wall_thickness!r}"
            )
        for name in ("distance", "spacing"):
            value = getattr(self, name)
            if not value > 0:
                raise InputError(f"GuardPointSettings.{name} must be > 0 metres, got {value!r}")
        if self.max_per_link < 1:
            raise InputError(f"GuardPointSettings.max_per_link must be >= 1, got {self.max_per_link!r}")


@dataclass(frozen=True)
class SuccessSettings:
    """What "converged" promises beyond the paper's absolute tolerances (ours, not the paper's).

    The paper's balance test (1e-2, absolute) is a light object's weight 10 mm off balance, and
    its gap test lets 10 N stand 1 mm off; results that passed them fell out of the hand in a
    physics simulation. These conditions scale with the load and hold every loaded contact on
    its link's surface. m is the object's mass, g = |gravity|, L its bounding-box diagonal.

    relative_force: force residual ||sum f + m g||_2 at most this times m*g (dimensionless).
    relative_torque: torque residual ||sum (p - c) x f||_2 at most this times m*g*L.
    contact_distance: m, largest |distance| of a loaded contact to its link's true surface
        (SceneGraph's exact point query on the registered collision geometry).
    gap_per_newton: m, complementarity gap at most this times the total normal force.
    loaded_force: N, a contact whose normal force exceeds this is loaded (the checker's 1e-6).
    min_loaded_contacts: count; a "grasp" without touching is none.
    self_penetration: m, deepest overlap allowed between unfiltered link pairs (convex hulls).
    penetration: m, L1 over links of the deepest exact penetration into the object (paper's eps_p).
    sdf_error_factor: cloud points the SDF puts within this times its resolution of a link are
        measured exactly for the penetration (the trilinear error is below half a cell).
    """

    relative_force: float = 1e-3
    relative_torque: float = 1e-3
    contact_distance: float = 2e-4
    gap_per_newton: float = 2e-4
    loaded_force: float = 1e-6
    min_loaded_contacts: int = 1
    self_penetration: float = 1e-3
    penetration: float = 1e-3
    sdf_error_factor: float = 0.5

    def __post_init__(self) -> None:
        for name in ("relative_force", "relative_torque", "contact_distance", "gap_per_newton",
                     "self_penetration", "penetration", "sdf_error_factor"):
            value = getattr(self, name)
            if not value > 0:
                raise InputError(f"SuccessSettings.{name} must be > 0, got {value!r}")
        if not self.loaded_force >= 0:
            raise InputError(f"SuccessSettings.loaded_force must be >= 0 N, got {self.loaded_force!r}")
        if self.min_loaded_contacts < 0:
            raise InputError(
                f"SuccessSettings.min_loaded_contacts must be >= 0, got {self.min_loaded_contacts!r}"
            )


@dataclass(frozen=True)
class GraspSettings:
    """Everything that shapes the grasp problem (not the solver's own settings)."""

    discretization: DiscretizationSettings = DiscretizationSettings()
    contact: ContactSettings = ContactSettings()
    objective: ObjectiveSettings = ObjectiveSettings()
    self_collision: SelfCollisionSettings = SelfCollisionSettings()
    oracle: OracleSettings = OracleSettings()
    guards: GuardPointSettings = GuardPointSettings()
    success: SuccessSettings = SuccessSettings()


def default_grasp_solver_settings() -> SipccSettings:
    """The solver preset for grasps (metres and newtons): the paper's loop with every part on.

    Why each differs from the paper's defaults (SipccSettings()):
    - elastic balance and complementarity: an MPCC whose index set cannot balance yet stays
      feasible and still moves the robot toward the points it would load;
    - merit weights: metres of penetration weigh like newtons of imbalance at the millimetre scale;
    - stay_on_failure and 20 backtracks (alpha down to 0.8**20 ~ 0.01): a step that only makes
      things worse is not taken, and a stalled grasp often still gains on a short step;
    - the full-step queue: where the MPCC's step went too deep is where it needs index points;
    - penetration tested at 0.5 mm (paper 1 mm): the solver sees the object at its cloud points
      through trilinear SDFs, the independent check sees exact meshes, a few tenths of a mm apart;
    - forces only within 0.15 mm (SDF) of their link (force support and polish): the success
      test asks every loaded contact within 0.2 mm of the link's true surface (SuccessSettings);
    - refinement: loaded contacts moved onto the links' true surfaces when only the SDF's error
      keeps a balanced iterate from the success test (GraspProblem.refine);
    - guards 6 mm apart: links kept from passing through thin walls where the MPCC has no index
      point (GuardPointSettings; the separation's measurements are in benchmarks/baselines/).
    """
    return SipccSettings(
        mpcc=MpccSettings(
            aggregate_elastic_weight=100.0,
            # late MPCCs (high rho) need more than 50 majors to find a balanced set of real
            # contacts; with 50 they stop unbalanced and rho cycles up and down
            major_iterations_max=100,
        ),
        elastic_complementarity=ElasticComplementaritySettings(
            initial=30.0, growth=2.0, balance_gate=0.01, relax=True
        ),
        line_search=LineSearchSettings(
            weights=MeritWeights(constraint=1e3, max_violation=1e3, extra=1e3),
            stay_on_failure=True,
            max_backtracks=20,
        ),
        full_step_queue=FullStepQueueSettings(enabled=True),
        termination=TerminationSettings(max_outer_iterations=100, penetration_tolerance=5e-4),
        force_support=ForceSupportSettings(distance=1.5e-4),
        polish=ForcePolishSettings(enabled=True, support_distance=1.5e-4),
        refinement=RefinementSettings(enabled=True),
        exchange=ExchangeSettings(distance_threshold=2e-3, force_threshold=1e-3),
        complementarity=ComplementaritySchedule(initial=1e-2, rate=0.5, minimum=1e-7),
        guards=GuardSettings(enabled=True, separation=6e-3),
    )
