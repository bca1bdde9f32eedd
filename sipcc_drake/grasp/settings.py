"""Settings of the stable-grasp formulation (paper Sec. IV), one dataclass per concern, and the
solver preset for grasps (default_grasp_solver_settings)."""

from __future__ import annotations

from dataclasses import dataclass

from sipcc_drake.errors import InputError
from sipcc_drake.sipcc.settings import (
    ComplementaritySchedule,
    ContactApproachSettings,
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
from sipcc_drake.validation import check_fields


@dataclass(frozen=True)
class DiscretizationSettings:
    """Resolutions of the object point cloud and of the link signed distance fields.

    The names are those of the command line (``--cloud-res``, ``--sdf-res``), of GraspCase and
    of the robot's grasp sidecar, so one quantity has one name from the CLI to the sampler.
    """

    #: spacing of the object's surface samples (m). Paper: 1e-3 (gripper), 4e-3 (humanoid).
    cloud_res: float = 1e-3
    #: voxel size of the link SDF grids (m). Paper: 8e-4 (gripper), 4e-3 (humanoid).
    sdf_res: float = 8e-4

    def __post_init__(self) -> None:
        check_fields(self)
        for name in ("cloud_res", "sdf_res"):
            value = getattr(self, name)
            if not value > 0:
                raise InputError(f"{name} must be > 0 metres, got {value!r}")


@dataclass(frozen=True)
class ContactSettings:
    """Contact model."""

    #: Coulomb coefficient (dimensionless); None takes the object's. Paper: 0.7.
    friction: float | None = None
    #: edges of the friction pyramid (count). Paper: 6.
    num_friction_edges: int = 6
    #: fraction of the coefficient the solver leaves unused (dimensionless; ours, paper: 0): its
    #: pyramid uses (1 - margin) * mu, so no loaded contact ends at the edge of the true cone,
    #: where a physical contact creeps.
    friction_margin: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self)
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
    """Weights of the objective's terms (paper Sec. IV: stay near the start, small forces)."""

    #: weight of ||q - q_start||^2 (1/rad^2 and 1/m^2).
    start_weight: float = 1e-2
    #: weight of the sum of normal forces (1/N).
    force_weight: float = 1e-3

    def __post_init__(self) -> None:
        check_fields(self, non_negative=("start_weight", "force_weight"))


@dataclass(frozen=True)
class SelfCollisionSettings:
    """Robot self-collision through SceneGraph distance queries on the links' convex hulls."""

    #: add the constraint to every MPCC.
    enabled: bool = True
    #: least signed distance allowed between unfiltered link pairs (m).
    min_distance: float = 0.0
    #: pairs farther than min_distance + this are ignored (m).
    influence_distance: float = 0.01

    def __post_init__(self) -> None:
        check_fields(self, positive=("influence_distance",))


@dataclass(frozen=True)
class FeatureClearanceSettings:
    """The links' corners and sharp edges kept out of the object (grasp.feature_clearance): the
    cloud points, about cloud_res apart, let a box edge into a flat face between them.

    One smooth row per contact link on x: sum over its features of depth^2 / max_depth, at most
    max_depth (a single feature max_depth deep meets the bound); a feature outside the object
    adds nothing, so a link away from it adds a zero row. Depths come from an SDF grid of the
    object (built once, cached as the links' are).
    """

    #: add the rows to the MPCCs (see from_start).
    enabled: bool = True
    #: True: to every MPCC; False: once the success test has refused an iterate for its links'
    #: features alone, to that solve's later MPCCs (grasps that never go in that way, Table I's,
    #: are solved as without the rows).
    from_start: bool = False
    #: the bound, m: no feature deeper than this in the object (the success test allows 1 mm
    #: L1 over links).
    max_depth: float = 1e-4
    #: node spacing of the object's SDF grid, m.
    object_sdf_res: float = 1e-3
    #: the rows also sum the object's own corners and sharp edges inside each link (by its SDF),
    #: and join once the object's lattice in the links is refused too. Off: on the Talos gripper
    #: it slowed the wine glass far start past its 90 s and still did not hold the box (close).
    object_features: bool = False
    #: edges whose two faces fold by at least this are sharp (degrees).
    sharp_angle_deg: float = 20.0

    def __post_init__(self) -> None:
        check_fields(self, positive=("max_depth", "object_sdf_res"), non_negative=("sharp_angle_deg",))


@dataclass(frozen=True)
class EdgeContactSettings:
    """What a contact at an object's sharp edge can carry (grasp.edge_contact).

    A cloud point near a sharp edge carries its own face's normal, but a link touching the edge
    pushes along its own normal. Per index point within radius_spacings cloud spacings of a
    sharp edge, a load-gated MPCC row asks the link to lie flush on the point's face: its
    distance at a probe point probe_spacings spacings farther from the edge exceeds the point's
    by at most probe distance * sin(max_tilt_deg). A link touching only the edge, tilted by
    more, opens a gap over the face and may carry no force there. Those points' friction
    pyramid is narrowed to tan(atan(mu) - max_tilt_deg), so a force in it stays inside the
    cone about a link normal up to max_tilt_deg off the face's.
    """

    #: add the rows and narrow the pyramids (off: the points are treated as any other).
    enabled: bool = True
    #: True: in every MPCC; False: once the success test has refused an iterate for a push at an
    #: edge outside its link's cone (edge_force_angle), in that solve's later MPCCs. True: False
    #: took Table I's bowl close row from 14 to 38 iterations (True: 20), the wine glass far
    #: row from 13 to 19 (True: 12): the rows joining mid-solve change the merit under its feet.
    from_start: bool = True
    #: index points this many cloud spacings or less from a sharp edge are gated.
    radius_spacings: float = 1.5
    #: the probe's distance from its point, in cloud spacings.
    probe_spacings: float = 1.5
    #: the largest tilt (degrees) between the link's normal and the face's that may carry force.
    #: 20: the gripper's three default box grasps hold in both physics engines (at 10, two were
    #: equilibria at the friction limit and fell), and 24 of 30 real-hand glass and box runs converge
    #: (21 at 10); Table I's wine glass far row takes 43 iterations (12 at 10).
    max_tilt_deg: float = 20.0
    #: edges whose two faces fold by at least this are sharp (degrees).
    sharp_angle_deg: float = 20.0

    def __post_init__(self) -> None:
        check_fields(self, positive=("radius_spacings", "probe_spacings"),
                     non_negative=("max_tilt_deg", "sharp_angle_deg"))
        if not self.max_tilt_deg < 90.0:
            raise InputError(f"edge_contact.max_tilt_deg must be < 90 degrees, got {self.max_tilt_deg!r}")


@dataclass(frozen=True)
class OracleSettings:
    """The oracles of paper Sec. IV.D."""

    #: cloud points nearest the MVO point searched by LSO (count). Paper: 2000.
    lso_neighbourhood: int = 2000
    #: w1, weight of the balance score -s0 . s_z(x, y, 1) (per unit of s). Paper: 1.
    balance_weight: float = 1.0
    #: w2, weight of the contact score exp(-g / distance_scale) (dimensionless). Paper: 1.
    distance_weight: float = 1.0
    #: length that makes the contact score discriminate (m): the paper writes exp(-g) with g in
    #: metres, which is nearly flat at the millimetre scale.
    distance_scale: float = 0.01

    def __post_init__(self) -> None:
        check_fields(
            self, at_least_one=("lso_neighbourhood",), non_negative=("balance_weight", "distance_weight"),
            positive=("distance_scale",),
        )


@dataclass(frozen=True)
class GuardPointSettings:
    """Which cloud points guard the MPCC against a link passing through the object (ours).

    Used when the solver's SipccSettings.guards.enabled, and only for thin-walled objects
    (GraspSetup.wall_thickness below ``max_wall_thickness``): a link can pass a thin wall in one
    step, while one entering a solid is caught by its deepest point. Per link within
    ``distance`` of the object: the cloud thinned to one point per ``spacing`` cube, its points
    within ``distance`` of the link, the ``max_per_link`` closest of them. (What guards cost and
    save per object: benchmarks/baselines/README.md.)
    """

    #: objects with walls thinner than this get guards (m; bowl and wine glass 3 mm, sphere 42 mm).
    max_wall_thickness: float = 0.01
    #: reach of the guards around each link (m).
    distance: float = 0.03
    #: edge of the cubes that thin the cloud (m; a finger is about 20 mm thick).
    spacing: float = 0.008
    #: guard points per link at most (count).
    max_per_link: int = 24

    def __post_init__(self) -> None:
        check_fields(self, non_negative=("max_wall_thickness",), positive=("distance", "spacing"),
                     at_least_one=("max_per_link",))


@dataclass(frozen=True)
class SuccessSettings:
    """What "converged" promises beyond the paper's absolute tolerances (ours, not the paper's).

    The paper's balance test (1e-2, absolute) is a light object's weight 10 mm off balance, and
    its gap test lets 10 N stand 1 mm off; results that passed them fell out of the hand in a
    physics simulation. These conditions scale with the load and hold every loaded contact on
    its link's surface. m is the object's mass, g = |gravity|, L its bounding-box diagonal.
    """

    #: force residual ||sum f + m g||_2 at most this times m*g (dimensionless).
    relative_force: float = 1e-3
    #: torque residual ||sum (p - c) x f||_2 at most this times m*g*L (dimensionless).
    relative_torque: float = 1e-3
    #: largest |distance| of a loaded contact to its link's true surface (m; SceneGraph's exact
    #: point query on the registered collision geometry).
    contact_distance: float = 2e-4
    #: complementarity gap at most this times the total normal force (m).
    gap_per_newton: float = 2e-4
    #: and at most this (N*m), both on the exact distances: the paper's eps_gap, which the core
    #: tests on the SDF's distances; a squeeze of hundreds of newtons turns the SDF's error into
    #: a gap the exact distances do not meet. Paper: 1e-2.
    complementarity_gap: float = 1e-2
    #: a contact whose normal force exceeds this is loaded (N; the checker's 1e-6).
    loaded_force: float = 1e-6
    #: loaded contacts at least (count): a "grasp" without touching is none.
    min_loaded_contacts: int = 1
    #: deepest overlap allowed between unfiltered link pairs (m; convex hulls).
    self_penetration: float = 1e-3
    #: L1 over links of the deepest exact penetration into the object (m). Paper: eps_p = 1e-3.
    penetration: float = 1e-3
    #: cloud points the SDF puts within this times its resolution of a link are measured exactly
    #: for the penetration (dimensionless; the trilinear error is below half a cell).
    sdf_error_factor: float = 0.5

    def __post_init__(self) -> None:
        check_fields(
            self,
            positive=("relative_force", "relative_torque", "contact_distance", "gap_per_newton",
                      "complementarity_gap", "self_penetration", "penetration", "sdf_error_factor"),
            non_negative=("loaded_force", "min_loaded_contacts"),
        )


@dataclass(frozen=True)
class GraspSettings:
    """Everything that shapes the grasp problem (not the solver's own settings)."""

    discretization: DiscretizationSettings = DiscretizationSettings()
    contact: ContactSettings = ContactSettings()
    objective: ObjectiveSettings = ObjectiveSettings()
    self_collision: SelfCollisionSettings = SelfCollisionSettings()
    feature_clearance: FeatureClearanceSettings = FeatureClearanceSettings()
    edge_contact: EdgeContactSettings = EdgeContactSettings()
    oracle: OracleSettings = OracleSettings()
    guards: GuardPointSettings = GuardPointSettings()
    success: SuccessSettings = SuccessSettings()

    def __post_init__(self) -> None:
        check_fields(self)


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
      point (GuardPointSettings; the separation's measurements: benchmarks/baselines/README.md);
    - 150 outer iterations (paper: no figure), shared by the restarts: an attempt takes 15 to 40
      before it converges or stalls, so 100 reached three or four of the auto start candidates
      (the Psyonic hand on the box converged in its fourth, at iteration 95); a run that converges
      within 100 runs the same with 150;
    - contact approach: a run stalled with every index point over 2 mm away (a hand above the
      object whose nearest points cannot carry its weight) moves toward its index points instead
      of repeating one rejected step until the iteration limit (docs/table2_sweep.txt); not from
      over 0.3 m (about twice the gripper's size): a start that far off is a wrong start.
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
        termination=TerminationSettings(max_outer_iterations=150, penetration_tolerance=5e-4),
        force_support=ForceSupportSettings(distance=1.5e-4),
        polish=ForcePolishSettings(enabled=True, support_distance=1.5e-4),
        refinement=RefinementSettings(enabled=True),
        exchange=ExchangeSettings(distance_threshold=2e-3, force_threshold=1e-3),
        complementarity=ComplementaritySchedule(initial=1e-2, rate=0.5, minimum=1e-7),
        guards=GuardSettings(enabled=True, separation=6e-3),
        contact_approach=ContactApproachSettings(
            enabled=True, weight=1.0, contact_distance=2e-3, max_distance=0.3
        ),
    )
