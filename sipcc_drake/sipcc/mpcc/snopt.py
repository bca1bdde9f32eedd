"""The SNOPT backend of the MPCC solve: the solver and our options for it.

Options by SNOPT's own names (see MpccSettings for units and defaults): the major-iteration limit
of this build, the minor "Iterations limit", and, when set, "Major step limit" and the major
feasibility and optimality tolerances. "Verify level" -1: SNOPT's default (0) checks the
gradients by finite differences at the start of every solve, extra evaluations whose verdict
only goes to its print file; the iterates are the same without it.
"""

from __future__ import annotations

from pydrake.solvers import SnoptSolver, SolverOptions

from sipcc_drake.sipcc.settings import MpccSettings

NAME = "snopt"


def make_solver() -> SnoptSolver:
    """A SNOPT solver (check available(): not every Drake build has it)."""
    return SnoptSolver()


def solver_options(solver: SnoptSolver, major_iterations: int, settings: MpccSettings) -> SolverOptions:
    """Our SNOPT options for one solve with the given major-iteration limit."""
    options = SolverOptions()
    sid = solver.solver_id()
    options.SetOption(sid, "Major iterations limit", major_iterations)
    options.SetOption(sid, "Iterations limit", settings.minor_iterations_limit)
    options.SetOption(sid, "Verify level", -1)
    if settings.major_step_limit is not None:
        options.SetOption(sid, "Major step limit", float(settings.major_step_limit))
    if settings.feasibility_tolerance is not None:
        options.SetOption(sid, "Major feasibility tolerance", float(settings.feasibility_tolerance))
    if settings.optimality_tolerance is not None:
        options.SetOption(sid, "Major optimality tolerance", float(settings.optimality_tolerance))
    return options


def solver_code(details: object) -> int:
    """SNOPT's info code (1-6 solved, 11-16 infeasible, 30-32 iteration limit)."""
    return int(getattr(details, "info", -1))
