"""Solving an instantiated MPCC with SNOPT or Ipopt (one backend module each); the step's endpoint.

The backend is MpccSettings.solver. Our options are set first, then MpccSettings.solver_options
verbatim (the one pass-through), so a name given there overrides ours.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
from pydrake.solvers import SolutionResult, SolverOptions

from sipcc_drake.errors import InputError, SipccError
from sipcc_drake.sipcc.clock import TimeUp
from sipcc_drake.sipcc.mpcc import ipopt, snopt
from sipcc_drake.sipcc.mpcc.evaluators import MpccDeadline
from sipcc_drake.sipcc.mpcc.program import MpccProgram
from sipcc_drake.sipcc.settings import SOLVER_NAMES, MpccSettings

logger = logging.getLogger(__name__)

#: MpccSettings.solver -> its backend module (make_solver, solver_options, solver_code).
BACKENDS: dict[str, ModuleType] = {snopt.NAME: snopt, ipopt.NAME: ipopt}
assert tuple(BACKENDS) == SOLVER_NAMES, "one backend module per name in settings.SOLVER_NAMES"


@dataclass(frozen=True)
class MpccStep:
    """The endpoint (x_d, Z_d) of one MPCC solve, whatever the solver's verdict.

    status: "solved", "iteration_limit", "infeasible" or "failed". info: the solver's code (SNOPT
    info, Ipopt status). success: the solver claimed a solution. time_s: wall-clock of the solve.
    evaluator_calls: Python evaluator calls during the solve.
    """

    x_d: np.ndarray
    Z_d: np.ndarray
    status: str
    info: int
    success: bool
    time_s: float
    evaluator_calls: int
    solver: str


def _status_of(result: Any) -> str:
    code = result.get_solution_result()
    if code == SolutionResult.kSolutionFound:
        return "solved"
    if code == SolutionResult.kIterationLimit:
        return "iteration_limit"
    if code in (SolutionResult.kInfeasibleConstraints, SolutionResult.kInfeasibleOrUnbounded):
        return "infeasible"
    return "failed"


def _solver_and_options(mpcc: MpccProgram, settings: MpccSettings) -> tuple[Any, SolverOptions]:
    backend = BACKENDS[settings.solver]
    solver = backend.make_solver()
    options = backend.solver_options(solver, mpcc.major_iterations, settings)
    if not solver.available():
        raise InputError(f"MpccSettings.solver: {settings.solver!r} is not available in this Drake build")
    sid = solver.solver_id()
    for name, value in settings.solver_options.items():
        options.SetOption(sid, name, value)
    return solver, options


class _DropIterationLimitWarning(logging.Filter):
    """Drake warns on every Ipopt iteration limit; the outer loop sets low limits on purpose."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "maximum iteration limit" not in record.getMessage()


_DRAKE_LOGGER = logging.getLogger("drake")
_ITERATION_LIMIT_FILTER = _DropIterationLimitWarning()


def solve_mpcc(mpcc: MpccProgram, settings: MpccSettings, deadline: float = math.inf) -> MpccStep:
    """Solve the MPCC; the endpoint is result.GetSolution even on iteration limit or infeasibility.

    deadline: a time.perf_counter() value; a solve still running then is stopped by its next
    evaluator call and TimeUp is raised (the run returns its best iterate as at any time limit).
    """
    solver, options = _solver_and_options(mpcc, settings)
    calls_before = mpcc.counter.total
    t0 = time.perf_counter()
    _DRAKE_LOGGER.addFilter(_ITERATION_LIMIT_FILTER)
    mpcc.counter.deadline = deadline
    try:
        result = solver.Solve(mpcc.prog, None, options)
    except MpccDeadline as e:  # Ipopt lets the evaluator's exception through as it is
        raise TimeUp from e
    except RuntimeError as e:  # SNOPT wraps it in a RuntimeError that names it
        if "KeyboardInterrupt" in str(e):  # Ctrl-C inside a Python evaluator, wrapped by Drake
            raise KeyboardInterrupt from e
        if MpccDeadline.__name__ in str(e):
            raise TimeUp from e
        raise SipccError(f"solve_mpcc: {settings.solver} raised while solving the MPCC: {e}") from e
    finally:
        mpcc.counter.deadline = math.inf
        _DRAKE_LOGGER.removeFilter(_ITERATION_LIMIT_FILTER)
    elapsed = time.perf_counter() - t0
    status = _status_of(result)
    x_d = np.asarray(result.GetSolution(mpcc.x_vars), dtype=float)
    N, r = mpcc.Z_vars.shape
    Z_d = mpcc.Z_k
    if N * r:
        Z_d = np.asarray(result.GetSolution(mpcc.Z_vars.ravel()), dtype=float).reshape(N, r)
    if not (np.all(np.isfinite(x_d)) and np.all(np.isfinite(Z_d))):
        logger.warning("MPCC solve returned non-finite values; the step is discarded")
        x_d, Z_d, status = mpcc.x_k.copy(), mpcc.Z_k.copy(), "failed"
    info = BACKENDS[settings.solver].solver_code(result.get_solver_details())
    logger.debug(
        "MPCC %s: N=%d status=%s info=%d time=%.3fs calls=%d",
        settings.solver, N, status, info, elapsed, mpcc.counter.total - calls_before,
    )
    return MpccStep(
        x_d=x_d,
        Z_d=Z_d,
        status=status,
        info=info,
        success=bool(result.is_success()),
        time_s=elapsed,
        evaluator_calls=mpcc.counter.total - calls_before,
        solver=settings.solver,
    )
