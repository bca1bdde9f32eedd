"""Settings of the SIPCC solver (paper Sec. III.B-E, Algorithm 1), one frozen dataclass per concern.

The defaults live here and only here; apps read them from these classes. Units are SI; "paper"
gives the value used in the paper's experiments where there is one. The file is long (about 470
lines) because it is the one place every default of the solver is written down, the parts'
settings included (sipcc/parts/ modules hold the behaviour, this file their knobs): a reader
finds the paper's values and ours side by side, and nothing else lives here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from sipcc_drake.validation import check_fields, require

#: The accepted MpccSettings.solver names, the paper's SNOPT first (mpcc/solve.py has a backend
#: module for each; the command lines offer them as --solver choices).
SOLVER_NAMES: tuple[str, ...] = ("snopt", "ipopt")


@dataclass(frozen=True)
class TerminationSettings:
    """When the outer loop stops.

    Converged means the paper's success test (Sec. V), evaluated afresh at the returned iterate by
    :func:`sipcc_drake.sipcc.result.evaluate_success`:
    ``sum over groups of max(0, -g*) < penetration_tolerance`` and
    ``complementarity gap < complementarity_gap_tolerance`` and
    ``||s||_1 < balance_tolerance`` (the paper's code's norm), every condition of the problem's
    ``success_conditions`` (and, only if set finite, the extra-constraint violation
    below ``extra_constraint_tolerance`` and the accepted step ``alpha * ||dx||_2`` below
    ``step_tolerance``).

    How eps_x enters: Algorithm 1 line 29 also asks for a small step, but the paper's experiments
    stop on the success test alone, so ``step_tolerance`` defaults to inf (not tested). Set it
    finite to require, in addition, ``alpha * ||x_d - x_k||_2 <= step_tolerance``.
    """

    #: N_outer^max, outer iterations at most (count). Paper: not given; its runs took 8-24.
    max_outer_iterations: int = 50
    #: wall-clock budget of one solve_sipcc (s), checked between phases and, inside an MPCC solve,
    #: at every evaluator call (SNOPT's "Time limit" does not stop a CPU-bound solve); inf = none.
    #: A run overshoots by at most one phase other than the MPCC solve (an oracle, a line search).
    time_limit_s: float = math.inf
    #: eps_x, accepted step length alpha * ||dx||_2 (units of x); inf = not tested (paper's runs).
    step_tolerance: float = math.inf
    #: eps_gap, sum_i z_i[normal] * |g(x, y_i)| (units of z times units of g; grasp: N*m). Paper: 1e-2.
    complementarity_gap_tolerance: float = 1e-2
    #: eps_s, ||s(x, Y, Z)||_1 (units of s; grasp: N and N*m mixed). Paper: 1e-2, in the L1 norm
    #: of its code (vectorops.norm_L1).
    balance_tolerance: float = 1e-2
    #: eps_p, sum over groups of max(0, -min_y g(x, y)) (units of g; grasp: m). Paper: 1e-3.
    penetration_tolerance: float = 1e-3
    #: sum of violations of the problem's extra constraints (their own units); inf = not tested,
    #: as in the paper's success test. The grasp may want e.g. 1e-4 (self-collision, metres).
    extra_constraint_tolerance: float = math.inf
    #: stop with status "failed" after this many consecutive outer iterations whose MPCC reported
    #: infeasibility; None = never, as in the paper (the run ends on max_outer_iterations, and the
    #: reason counts the infeasible MPCCs). Ours, not the paper's.
    max_consecutive_infeasible: int | None = None

    def __post_init__(self) -> None:
        check_fields(self)
        require(self.max_outer_iterations >= 1, "TerminationSettings.max_outer_iterations", "must be >= 1")
        require(self.time_limit_s > 0, "TerminationSettings.time_limit_s", "must be > 0 (inf for none)")
        for name in (
            "step_tolerance",
            "complementarity_gap_tolerance",
            "balance_tolerance",
            "penetration_tolerance",
            "extra_constraint_tolerance",
        ):
            require(getattr(self, name) > 0, f"TerminationSettings.{name}", "must be > 0 (inf to disable)")
        require(
            self.max_consecutive_infeasible is None or self.max_consecutive_infeasible >= 1,
            "TerminationSettings.max_consecutive_infeasible",
            "must be None or >= 1",
        )


@dataclass(frozen=True)
class ComplementaritySchedule:
    """Relaxation g_i * z_i[normal] <= tau_k of the MPCC at outer iteration k (paper Sec. III.C).

    ``tau_k = max(initial * rate**k, minimum)``; paper e.g. 0.01 * 0.2^k floored at 1e-7.
    (Algorithm 1 line 9 writes tau_0 <- z^T g(x_k, Y); we use the schedule of Sec. III.C.)
    """

    #: tau_0 (units of z times units of g; grasp: N*m). Paper: 0.01.
    initial: float = 1e-2
    #: geometric rate per outer iteration (dimensionless, in (0, 1]). Paper: 0.2.
    rate: float = 0.2
    #: tau_min, the floor (same units as initial). Paper: 1e-7.
    minimum: float = 1e-7

    def __post_init__(self) -> None:
        check_fields(self)
        require(self.initial > 0, "ComplementaritySchedule.initial", "must be > 0")
        require(0 < self.rate <= 1, "ComplementaritySchedule.rate", "must be in (0, 1]")
        require(
            0 <= self.minimum <= self.initial, "ComplementaritySchedule.minimum", "must be in [0, initial]"
        )

    def tau(self, k: int) -> float:
        """tau_k for outer iteration k >= 0."""
        return max(self.initial * self.rate**k, self.minimum)


@dataclass(frozen=True)
class ExchangeSettings:
    """Which index points survive from one outer iteration to the next (paper Sec. III.B).

    A point is kept while it carries force or is near: ``z_i[normal] >= force_threshold`` OR
    ``g(x_k, y_i) <= distance_threshold``; it is dropped only when both far and unloaded. This is
    the paper's text ("we delete the index points whose distances to the robot are bigger than a
    threshold and the forces ... are smaller than some other threshold"); Algorithm 1 line 5
    writes AND for keeping, which would drop a touching but unloaded point or a loaded point that
    separated, and we read it as a typo.
    """

    #: z_min (units of z; grasp: N). Paper: not given.
    force_threshold: float = 1e-4
    #: g_max (units of g; grasp: m). Paper: not given.
    distance_threshold: float = 1e-2
    #: new points closer than this (problem.index_distance units; grasp: 1e-3 m) to a kept point
    #: or to an earlier new point are not added.
    min_index_separation: float = 1e-3

    def __post_init__(self) -> None:
        check_fields(self)
        require(self.force_threshold >= 0, "ExchangeSettings.force_threshold", "must be >= 0")
        require(self.min_index_separation >= 0, "ExchangeSettings.min_index_separation", "must be >= 0")


@dataclass(frozen=True)
class MeritWeights:
    """Weights of the violation families in v of the merit phi = f + mu * ||v||_1 (paper eq. (5)).

    The families are in different units (paper Sec. III.D allows a weight per entry).
    """

    #: min(g(x, y_i), 0) at the index points (per unit of g).
    constraint: float = 1.0
    #: min(A_i z_i, 0), the pointwise conic constraint (per unit of z).
    conic: float = 1.0
    #: |g(x, y_i) * z_i[normal]|, the complementarity term (per unit of g*z).
    complementarity: float = 1.0
    #: s(x, Y, Z), the aggregate (balance) equality (per unit of s).
    balance: float = 1.0
    #: sum over groups of min(g*, 0), the max-violation term (per unit of g).
    max_violation: float = 1.0
    #: violations of the problem's extra constraints on x, against their bounds.
    extra: float = 1.0

    def __post_init__(self) -> None:
        check_fields(self)
        for name in ("constraint", "conic", "complementarity", "balance", "max_violation", "extra"):
            value = getattr(self, name)
            require(math.isfinite(value) and value >= 0, f"MeritWeights.{name}",
                     f"must be finite and >= 0, got {value!r}")


@dataclass(frozen=True)
class LineSearchSettings:
    """Backtracking on the merit phi = f + mu_k * ||v||_1 (paper Sec. III.D).

    A step is accepted at the first alpha in 1, shrink, shrink^2, ... with
    phi(alpha) <= phi(0) (Algorithm 1 line 20). When none is accepted within max_backtracks,
    the last (smallest) trial is taken, as Algorithm 1 line 28 does.
    mu_k = max(mu_floor, 2 * (grad f . p) / ||v(x_k)||_1) (eq. (6), doubled); when
    ||v(x_k)||_1 <= violation_zero the ratio is undefined and mu_k = max(mu_floor, mu_{k-1}).
    """

    #: alpha <- shrink * alpha per backtrack (dimensionless). Paper: 0.8.
    shrink: float = 0.8
    #: N_inner^max, trial steps after the full one (count). Paper: not given.
    max_backtracks: int = 10
    #: g_min: when the accepted point has min_y g <= g_min, the deepest points of the groups at or
    #: below it join the next index set (units of g; grasp: m). Paper: -1e-3.
    penetration_limit: float = -1e-3
    #: weights of the violation families in v.
    weights: MeritWeights = field(default_factory=MeritWeights)
    #: when no trial decreases the merit: True keeps (x_k, Z_k) (ours: a step that makes things
    #: worse is not taken; the next MPCC has more points and iterations), False takes the last
    #: trial as Algorithm 1 line 28 does.
    stay_on_failure: bool = False
    #: lower bound on mu_k (units of f per unit of weighted violation).
    mu_floor: float = 1.0
    #: ||v||_1 at or below this counts as zero in eq. (6).
    violation_zero: float = 1e-12

    def __post_init__(self) -> None:
        check_fields(self)
        require(0 < self.shrink < 1, "LineSearchSettings.shrink", "must be in (0, 1)")
        require(self.max_backtracks >= 0, "LineSearchSettings.max_backtracks", "must be >= 0")
        require(self.mu_floor > 0, "LineSearchSettings.mu_floor", "must be > 0")
        require(self.violation_zero >= 0, "LineSearchSettings.violation_zero", "must be >= 0")
        require(self.penetration_limit <= 0, "LineSearchSettings.penetration_limit", "must be <= 0")


@dataclass(frozen=True)
class MpccSettings:
    """The inner MPCC solve (paper Sec. III.C, III.E).

    ``solver_options`` is the only pass-through: each (name, value) is set verbatim on the chosen
    solver (SNOPT names like "Major print level"; Ipopt names like "mu_strategy") after ours, so
    it overrides them.
    """

    #: "snopt" (paper) or "ipopt".
    solver: str = "snopt"
    #: major iterations of the first outer iteration (SNOPT "Major iterations limit", Ipopt
    #: max_iter) (count). Paper: e.g. 5.
    major_iterations_initial: int = 5
    #: added per outer iteration (count per iteration). Paper: "a few".
    major_iterations_growth: int = 2
    #: cap (count). Paper: 50.
    major_iterations_max: int = 50
    #: SNOPT "Iterations limit" (minor iterations, count); Ipopt ignores it.
    minor_iterations_limit: int = 10000
    #: SNOPT "Major step limit" (relative: a step is at most this times (1 + ||x||)). Paper: 0.02.
    #: None = SNOPT's default (2.0). Ipopt has no equivalent (use trust_region).
    major_step_limit: float | None = 0.02
    #: half-width of a box on x around x_k intersected with the bounds (units of x, one value for
    #: every entry); None = no box (paper). Ours: Ipopt's stand-in for SNOPT's major step limit.
    trust_region: float | None = None
    #: SNOPT "Major feasibility tolerance" / Ipopt constr_viol_tol; None = solver default.
    feasibility_tolerance: float | None = 1e-6
    #: SNOPT "Major optimality tolerance" / Ipopt tol; None = solver default.
    optimality_tolerance: float | None = 1e-6
    #: weight (units of f per unit of s) of an L1 elastic slack on the aggregate equality s = 0 in
    #: the MPCC; None = s = 0 exactly. Ours, not the paper's: a linear s = 0 that the current index
    #: set cannot meet makes SNOPT stop at once ("linear constraints infeasible") without moving x;
    #: with the slack it still moves x toward the points it would load. The outer loop's success
    #: test still asks ||s|| < balance_tolerance.
    aggregate_elastic_weight: float | None = None
    #: passed through verbatim to the solver (see class docstring).
    solver_options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_fields(self)
        require(self.solver in SOLVER_NAMES, "MpccSettings.solver",
                 f"got {self.solver!r}; accepted: {SOLVER_NAMES}")
        require(self.major_iterations_initial >= 1, "MpccSettings.major_iterations_initial", "must be >= 1")
        require(self.major_iterations_growth >= 0, "MpccSettings.major_iterations_growth", "must be >= 0")
        require(
            self.major_iterations_max >= self.major_iterations_initial,
            "MpccSettings.major_iterations_max",
            "must be >= major_iterations_initial",
        )
        require(
            self.major_step_limit is None or self.major_step_limit > 0,
            "MpccSettings.major_step_limit",
            "must be None or > 0",
        )
        require(
            self.trust_region is None or self.trust_region > 0,
            "MpccSettings.trust_region",
            "must be None or > 0",
        )
        require(self.minor_iterations_limit >= 1, "MpccSettings.minor_iterations_limit", "must be >= 1")
        require(
            self.aggregate_elastic_weight is None or self.aggregate_elastic_weight > 0,
            "MpccSettings.aggregate_elastic_weight",
            "must be None or > 0",
        )
        for name in ("feasibility_tolerance", "optimality_tolerance"):
            value = getattr(self, name)
            require(value is None or value > 0, f"MpccSettings.{name}", "must be None or > 0")
        require(isinstance(self.solver_options, dict), "MpccSettings.solver_options", "must be a dict")

    def major_iterations(self, k: int) -> int:
        """Major-iteration limit of outer iteration k >= 0."""
        grown = self.major_iterations_initial + self.major_iterations_growth * k
        return min(grown, self.major_iterations_max)


# ----- The departures from Algorithm 1 (ours, not the paper's), one class per part of
# sipcc_drake/sipcc/parts/. Each is off by default: SipccSettings() runs the paper's algorithm.


@dataclass(frozen=True)
class ElasticComplementaritySettings:
    """An L1 slack on the MPCC's relaxed complementarity (part: parts/elastic_complementarity.py).

    g_i * z_i[normal] <= tau + sigma_i with sigma_i >= 0 at a cost rho * sum(sigma): a force may
    appear at a point not yet touched, at a cost rho * g * z that pulls the robot onto the point,
    instead of being forbidden once tau is small. rho grows by ``growth`` per *stage*; the stage
    advances after every outer iteration (no gate) or only after one whose MPCC endpoint
    balances to within ``balance_gate``, a homotopy: while no balanced force set is in reach the
    slack lets the robot reach for one; once it is, complementarity tightens.
    """

    #: rho_0, the weight at stage 0 (units of f per unit of g*z); None = no slack (paper).
    initial: float | None = None
    #: rho at stage j is min(initial * growth**j, maximum) (dimensionless, >= 1).
    growth: float = 2.0
    #: cap of rho (units of initial).
    maximum: float = 1e6
    #: the stage advances only after an MPCC whose endpoint has ||s(x_d, Y, Z_d)||_2 <= this
    #: (units of s); None = after every outer iteration.
    balance_gate: float | None = None
    #: with a gate: after an MPCC whose endpoint misses it, the stage steps back by one (never
    #: below 0), so a robot stuck with contacts that cannot balance may reach for others again.
    relax: bool = False

    def __post_init__(self) -> None:
        check_fields(self)
        require(
            self.initial is None or self.initial > 0,
            "ElasticComplementaritySettings.initial",
            "must be None or > 0",
        )
        require(self.growth >= 1, "ElasticComplementaritySettings.growth", "must be >= 1")
        require(
            self.initial is None or self.maximum >= self.initial,
            "ElasticComplementaritySettings.maximum",
            "must be >= initial",
        )
        require(
            self.balance_gate is None or self.balance_gate > 0,
            "ElasticComplementaritySettings.balance_gate",
            "must be None or > 0",
        )

    @property
    def enabled(self) -> bool:
        """Whether the MPCC has the slack at all."""
        return self.initial is not None

    def weight(self, stage: int) -> float | None:
        """rho at the given stage (None: no elastic complementarity)."""
        if self.initial is None:
            return None
        return min(self.initial * self.growth**stage, self.maximum)


@dataclass(frozen=True)
class FullStepQueueSettings:
    """Queue the deepest points of the MPCC's full step too (part: parts/full_step_queue.py).

    The paper queues (the g_min rule) the deepest points of the accepted point only. Where the
    full step (alpha = 1) went too deep is where the next MPCC needs index points: even a shallow
    violation the MPCC cannot see makes the line search fail again and again.
    """

    #: queue them at all.
    enabled: bool = False
    #: the full step's points with g at or below this are queued (units of g; 0 = any violation).
    threshold: float = 0.0
    #: at most this many per group (problem.violating_points) (count).
    max_per_group: int = 8

    def __post_init__(self) -> None:
        check_fields(self)
        require(self.threshold <= 0, "FullStepQueueSettings.threshold", "must be <= 0")
        require(self.max_per_group >= 1, "FullStepQueueSettings.max_per_group", "must be >= 1")


@dataclass(frozen=True)
class ContactApproachSettings:
    """Approach the domain when the loop is stuck apart from it (ours; part:
    parts/contact_approach.py).

    With no index point within ``contact_distance`` no contact force is admissible, so the merit
    f + mu ||v||_1 is flat or rising along a step toward contact: the MPCC's step is zero (its
    index set cannot balance) or the line search rejects it, and with stay_on_failure the same
    iteration repeats until the iteration limit. Once it has repeated (two iterations in a row at
    the same x with the same index set, all of it apart), the next MPCCs also minimise
    ``weight`` * sum_i g(x, y_i), the index points' distances, and their step is taken when the
    line search rejects it but it neither penetrates nor worsens the extra constraints, until an
    index point is within contact_distance. A run that never stalls apart is unchanged.
    """

    #: approach at all.
    enabled: bool = False
    #: weight of sum_i g(x, y_i) in the MPCC's objective while approaching (units of f per unit
    #: of g; grasp: per metre).
    weight: float = 1.0
    #: the approach ends once an index point has g <= this (units of g; grasp: m).
    contact_distance: float = 2e-3
    #: no approach starts while every index point is farther than this (units of g; grasp: m): a
    #: start that far off is a wrong start, not a stall; inf = no such limit.
    max_distance: float = math.inf
    #: a step of alpha * ||x_d - x_k|| at most this counts as none (units of x).
    min_step: float = 1e-12

    def __post_init__(self) -> None:
        check_fields(self)
        require(self.weight > 0, "ContactApproachSettings.weight", "must be > 0")
        require(self.contact_distance >= 0, "ContactApproachSettings.contact_distance", "must be >= 0")
        require(self.max_distance > self.contact_distance, "ContactApproachSettings.max_distance",
                "must be > contact_distance")
        require(self.min_step >= 0, "ContactApproachSettings.min_step", "must be >= 0")


@dataclass(frozen=True)
class ForceSupportSettings:
    """Forces only on contacts (part: parts/force_support.py).

    The relaxed complementarity leaves small forces at points still apart; they are no contact
    force. On acceptance they are zeroed, so the success test and the result see forces on
    contacts only.
    """

    #: accepted iterates carry force only at index points with g <= this (units of g; grasp: m);
    #: inf = keep every force (paper).
    distance: float = math.inf

    def __post_init__(self) -> None:
        check_fields(self)
        require(self.distance >= 0, "ForceSupportSettings.distance", "must be >= 0 (inf for off)")

    @property
    def enabled(self) -> bool:
        """Whether any force is ever zeroed."""
        return math.isfinite(self.distance)


@dataclass(frozen=True)
class ForcePolishSettings:
    """Re-solve the forces of an accepted iterate by a convex QP at its fixed x (part:
    parts/force_polish.py; the QP: sipcc/polish.py).

    Used only when the aggregate is linear, and adopted only when the polished iterate passes the
    success test.
    """

    #: polish at all.
    enabled: bool = False
    #: only points with g <= this may carry force (units of g; grasp: m).
    support_distance: float = 1e-3
    #: weight of the complementarity gap sum_i z_i[normal] |g_i| against ||s||^2 (units of s^2 per
    #: unit of g*z).
    gap_weight: float = 1e-2

    def __post_init__(self) -> None:
        check_fields(self)
        require(self.support_distance >= 0, "ForcePolishSettings.support_distance", "must be >= 0")
        require(self.gap_weight >= 0, "ForcePolishSettings.gap_weight", "must be >= 0")


@dataclass(frozen=True)
class RefinementSettings:
    """Ask the problem for a nearby x that meets its own success conditions better, with the
    index set and forces kept (part: parts/refinement.py; see SipccProblem.refine).

    Tried on an accepted iterate (after force polishing) that passes the paper's three tests
    but not all of the problem's conditions; adopted only when the refined iterate passes the
    whole success test.
    """

    #: refine at all.
    enabled: bool = False

    def __post_init__(self) -> None:
        check_fields(self)
        require(isinstance(self.enabled, bool), "RefinementSettings.enabled", "must be True or False")


@dataclass(frozen=True)
class GuardSettings:
    """Guard points in the MPCC (part: parts/guards.py; see SipccProblem.guard_points).

    A guard point is a domain point where the MPCC asks g(x, y) >= 0 without a force
    variable: the step cannot push a link through parts of the domain that hold no index
    point (a thin wall), which the line search would reject only after the solve.
    """

    #: ask the problem for guard points every outer iteration.
    enabled: bool = False
    #: guard points nearer than this to an index point or to an earlier guard are dropped: the
    #: index point's own row guards there, and nearly equal active rows make the MPCC
    #: degenerate (units of problem.index_distance; grasp: m).
    separation: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self)
        require(self.separation >= 0, "GuardSettings.separation", "must be >= 0")


@dataclass(frozen=True)
class SipccSettings:
    """Everything solve_sipcc needs, grouped by concern. The defaults are the paper's algorithm:
    every departure (the fields after ``mpcc``) is off."""

    termination: TerminationSettings = field(default_factory=TerminationSettings)
    complementarity: ComplementaritySchedule = field(default_factory=ComplementaritySchedule)
    exchange: ExchangeSettings = field(default_factory=ExchangeSettings)
    line_search: LineSearchSettings = field(default_factory=LineSearchSettings)
    mpcc: MpccSettings = field(default_factory=MpccSettings)
    polish: ForcePolishSettings = field(default_factory=ForcePolishSettings)
    guards: GuardSettings = field(default_factory=GuardSettings)
    refinement: RefinementSettings = field(default_factory=RefinementSettings)
    elastic_complementarity: ElasticComplementaritySettings = field(
        default_factory=ElasticComplementaritySettings
    )
    full_step_queue: FullStepQueueSettings = field(default_factory=FullStepQueueSettings)
    force_support: ForceSupportSettings = field(default_factory=ForceSupportSettings)
    contact_approach: ContactApproachSettings = field(default_factory=ContactApproachSettings)

    def __post_init__(self) -> None:
        check_fields(self)
