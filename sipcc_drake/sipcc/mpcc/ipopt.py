"""The Ipopt backend of the MPCC solve: the solver and our options for it.

Options by Ipopt's own names (see MpccSettings for units and defaults): max_iter (the build's
major-iteration limit), print_level 0, and, when set, constr_viol_tol and tol.
"""

from __future__ import annotations

from pydrake.solvers import IpoptSolver, SolverOptions

from sipcc_drake.sipcc.settings import MpccSettings

NAME = "ipopt"


def make_solver() -> IpoptSolver:
    """An Ipopt solver (check available(): not every Drake build has it)."""
    return IpoptSolver()


def solver_options(solver: IpoptSolver, major_iterations: int, settings: MpccSettings) -> SolverOptions:
    """Our Ipopt options for one solve with the given iteration limit."""
    options = SolverOptions()
    sid = solver.solver_id()
    options.SetOption(sid, "max_iter", major_iterations)
    options.SetOption(sid, "print_level", 0)
    if settings.feasibility_tolerance is not None:
        options.SetOption(sid, "constr_viol_tol", float(settings.feasibility_tolerance))
    if settings.optimality_tolerance is not None:
        options.SetOption(sid, "tol", float(settings.optimality_tolerance))
    return options


def solver_code(details: object) -> int:
    """Ipopt's SolverReturn code (0 success, 1 iteration limit; the others as in Ipopt's IpAlgTypes.hpp)."""
    return int(getattr(details, "status", -1))
