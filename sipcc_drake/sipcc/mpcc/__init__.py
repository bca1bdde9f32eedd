"""The MPCC step (paper problem (3)): build the program, re-centre it, solve it with SNOPT or Ipopt.

Modules: autodiff (AutoDiffXd glue of the evaluators), evaluators (contact, aggregate and
objective evaluators), program (build_mpcc, rewarm_mpcc, prepare_mpcc), solve (solve_mpcc, MpccStep) over one
backend module per solver (snopt, ipopt).
"""

from sipcc_drake.sipcc.mpcc.program import MpccProgram, build_mpcc, prepare_mpcc, rewarm_mpcc
from sipcc_drake.sipcc.mpcc.solve import MpccStep, solve_mpcc

__all__ = ["MpccProgram", "MpccStep", "build_mpcc", "prepare_mpcc", "rewarm_mpcc", "solve_mpcc"]
