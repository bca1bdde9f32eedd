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
from sipcc_drake.grasp.settings import default_grasp_solver_settings
from sipcc_drake.grasp.setup import GraspSetup
from sipcc_drake.sipcc.settings import SipccSettings
from sipcc_drake.sipcc.solver import solve_sipcc

logger = logging.getLogger(__name__)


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

    Converged here means the success test (the paper's and our conditions) only: no physics is
    simulated. sipcc-grasp, sipcc-batch and table1 also check the hold by default
    (solve_grasp_with_restarts' verify= with sipcc_drake.physics.hold_verifier).
    x0: the first iterate when it is not q_start itself (restarts perturb it); q_start stays
    the reference of the objective's distance term. Raises InputError for a start that is not
    finite, of the wrong size or outside the joint limits; non-convergence is a status in the
    result. robust: a grasp.scenarios.RobustSettings for a robust grasp (grasp/robust.py), or None.
    warm_start: (index points (M, 2), forces (M, force_dim)) of the first iterate, with x0.
    A robust grasp without warm_start is solved from the plain grasp by default
    (grasp.robust.solve_from_plain, RobustSolveSettings.from_plain).
    """
    settings = settings or default_grasp_solver_settings()
    if robust is not None and robust.solve.from_plain and warm_start is None:
        from sipcc_drake.grasp.robust import solve_from_plain

        return solve_from_plain(setup, q_start, robust, oracle=oracle, settings=settings,
                                callback=callback, x0=x0)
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
