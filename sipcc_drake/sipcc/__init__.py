"""The generic SIPCC solver: problem interface, MPCC step, exchange loop (paper Sec. III, Alg. 1).

Modules: problem (SipccProblem), settings, solver (the loop), exchange, line_search, mpcc/ (the
step), evaluation (v and the merit), result (metrics, history), run_record, clock, oracle,
polish (the force QP), parts/ (our departures from Algorithm 1, one module each).
"""

from sipcc_drake.sipcc.evaluation import (
    ExtraConstraints,
    PointEvaluation,
    evaluate_point,
    merit,
    violation_vector,
)
from sipcc_drake.sipcc.line_search import LineSearchOutcome, line_search
from sipcc_drake.sipcc.mpcc import MpccProgram, MpccStep, build_mpcc, prepare_mpcc, rewarm_mpcc, solve_mpcc
from sipcc_drake.sipcc.oracle import DeepestPointOracle, Oracle, OracleQuery
from sipcc_drake.sipcc.parts import LoopPart, loop_parts
from sipcc_drake.sipcc.polish import PolishedForces, polish_forces
from sipcc_drake.sipcc.problem import SipccProblem, SuccessCondition
from sipcc_drake.sipcc.result import (
    IterationRecord,
    PhaseTimings,
    SipccMetrics,
    SipccResult,
    SipccStatus,
    evaluate_success,
    metrics_from_evaluation,
)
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
from sipcc_drake.sipcc.solver import SipccState, solve_sipcc

__all__ = [
    "ComplementaritySchedule",
    "ContactApproachSettings",
    "DeepestPointOracle",
    "ElasticComplementaritySettings",
    "ForceSupportSettings",
    "FullStepQueueSettings",
    "LineSearchOutcome",
    "LoopPart",
    "ExchangeSettings",
    "ExtraConstraints",
    "ForcePolishSettings",
    "GuardSettings",
    "IterationRecord",
    "LineSearchSettings",
    "MeritWeights",
    "MpccProgram",
    "MpccSettings",
    "RefinementSettings",
    "MpccStep",
    "Oracle",
    "OracleQuery",
    "PolishedForces",
    "PhaseTimings",
    "PointEvaluation",
    "SipccMetrics",
    "SipccProblem",
    "SipccResult",
    "SipccSettings",
    "SipccState",
    "SipccStatus",
    "SuccessCondition",
    "TerminationSettings",
    "build_mpcc",
    "evaluate_point",
    "evaluate_success",
    "line_search",
    "loop_parts",
    "prepare_mpcc",
    "merit",
    "metrics_from_evaluation",
    "polish_forces",
    "rewarm_mpcc",
    "solve_mpcc",
    "solve_sipcc",
    "violation_vector",
]
