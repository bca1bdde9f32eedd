"""Solve a stable grasp: the grasp SIPCC handed to the generic solver."""

from __future__ import annotations

import dataclasses
import logging
from typing import Callable

import numpy as np

from sipcc_drake.errors import InputError
from sipcc_drake.grasp.oracles import make_oracle
from sipcc_drake.grasp.problem import GraspProblem
from sipcc_drake.grasp.result import GraspResult, grasp_metrics
from sipcc_drake.grasp.setup import GraspSetup
from sipcc_drake.sipcc.settings import (
    ComplementaritySchedule,
    ExchangeSettings,
    ForcePolishSettings,
    GuardSettings,
    LineSearchSettings,
    MeritWeights,
    MpccSettings,
    RefinementSettings,
    SipccSettings,
    TerminationSettings,
)
from sipcc_drake.sipcc.solver import solve_sipcc

logger = logging.getLogger(__name__)


def default_grasp_solver_settings() -> SipccSettings:
    """Solver settings tuned for grasps (units: metres and newtons)."""
    return SipccSettings(
        mpcc=MpccSettings(
            aggregate_elastic_weight=100.0,
            complementarity_elastic_initial=30.0,
            complementarity_elastic_growth=2.0,
            complementarity_elastic_balance_gate=0.01,
            complementarity_elastic_relax=True,
            # late MPCCs (high rho) need more than 50 majors to find a balanced set of real
            # contacts; with 50 they stop unbalanced and rho cycles up and down
            major_iterations_max=100,
        ),
        line_search=LineSearchSettings(
            # metres of penetration weigh like newtons of imbalance at the millimetre scale
            weights=MeritWeights(constraint=1e3, max_violation=1e3, extra=1e3),
            stay_on_failure=True,
            queue_full_step_penetration=True,
            # down to alpha = 0.8**20 ~ 0.01: a stalled grasp (balance just above the test, the
            # MPCC's full step rejected again and again) often still gains on a short step
            max_backtracks=20,
        ),
        # Penetration is tested at 0.5 mm, stricter than the paper's 1 mm: the solver sees the
        # object at its cloud points through trilinear SDFs, the independent check sees exact
        # mesh distances, and they differ by up to a few tenths of a millimetre.
        # Forces only at points within 0.15 mm (SDF) of their link: the success test asks every
        # loaded contact to lie within 0.2 mm of the link's true surface (SuccessSettings), and
        # the SDF and the exact distance differ by a few hundredths of a millimetre.
        termination=TerminationSettings(
            max_outer_iterations=100, force_support_distance=1.5e-4, penetration_tolerance=5e-4
        ),
        polish=ForcePolishSettings(enabled=True, support_distance=1.5e-4),
        # loaded contacts moved onto the links' true surfaces when only the SDF's error keeps
        # an otherwise balanced iterate from the success test (GraspProblem.refine)
        refinement=RefinementSettings(enabled=True),
        exchange=ExchangeSettings(distance_threshold=2e-3, force_threshold=1e-3),
        complementarity=ComplementaritySchedule(initial=1e-2, rate=0.5, minimum=1e-7),
        # guards keep the MPCC's step from passing links through walls where it has no index
        # point (thin-walled objects only, GuardPointSettings). Separation: over the bowl and
        # wine glass rows at cloud seeds 0-9 (40 runs), 6 mm took 73 s in all, 4/5/7/8 mm
        # 89/94/78/99 s, no guards 3 failures in the 16 runs of seeds 6-9 alone (151 s).
        guards=GuardSettings(enabled=True, separation=6e-3),
    )


def solve_grasp(
    setup: GraspSetup,
    q_start: np.ndarray,
    *,
    oracle: str = "LSO",
    settings: SipccSettings | None = None,
    callback: Callable | None = None,
    x0: np.ndarray | None = None,
    robust=None,
    warm_start: tuple[np.ndarray, np.ndarray] | None = None,
) -> GraspResult:
    """Find q holding the object of ``setup`` in balance, starting from ``q_start``.

    x0: the first iterate when it is not q_start itself (restarts perturb it); q_start stays
    the reference of the objective's distance term. Raises InputError for a start that is not
    finite, of the wrong size or outside the joint limits; non-convergence is a status in the
    result. robust: a grasp.scenarios.RobustSettings for a robust grasp (grasp/robust.py), or None.
    warm_start: (index points (M, 2), forces (M, force_dim)) of the first iterate, with x0.
    """
    settings = settings or default_grasp_solver_settings()
    if robust is None:
        problem = GraspProblem(setup, q_start)
    else:
        from sipcc_drake.grasp.robust import RobustGraspProblem, robust_solver_settings

        problem = RobustGraspProblem(setup, q_start, robust)
        settings = robust_solver_settings(settings, problem.num_scenarios)
    lower, upper = problem.variable_bounds()
    q_start = problem.q_start
    tol = 1e-9
    outside = np.flatnonzero((q_start < lower - tol) | (q_start > upper + tol))
    if outside.size:
        names = setup.scene.q_names()
        detail = ", ".join(
            f"{names[i]}={q_start[i]:.4g} not in [{lower[i]:.4g}, {upper[i]:.4g}]" for i in outside[:5]
        )
        raise InputError(f"start configuration outside the joint limits: {detail}")
    chosen = make_oracle(oracle, setup.settings.oracle)
    iterates: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def record(rec, state):
        iterates.append((state.x.copy(), state.Y.copy(), state.Z.copy()))
        return callback(rec, state) if callback is not None else None

    first = q_start if x0 is None else np.clip(np.asarray(x0, dtype=float), lower, upper)
    warm = {} if warm_start is None else {
        "initial_index_points": warm_start[0], "initial_forces": warm_start[1]}
    sipcc = solve_sipcc(problem, first, chosen, settings, callback=record, **warm)
    metrics, contacts = grasp_metrics(
        problem, sipcc.x, sipcc.index_points, sipcc.forces, settings.termination
    )
    record_settings = {
        "oracle": chosen.name,
        "grasp": dataclasses.asdict(setup.settings),
        "sipcc": dataclasses.asdict(settings),
        **({"robust": robust.describe()} if robust is not None else {}),
    }
    return GraspResult(
        problem=problem,
        sipcc=sipcc,
        q=np.asarray(sipcc.x, dtype=float),
        metrics=metrics,
        contacts=contacts,
        settings=record_settings,
        iterates=iterates,
    )
