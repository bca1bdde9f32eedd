"""The stable-grasp formulation (paper Sec. IV) on a Drake MultibodyPlant."""

from sipcc_drake.grasp.oracles import (
    GlobalScoreOracle,
    LocalScoreOracle,
    MaximumViolationOracle,
    make_oracle,
)
from sipcc_drake.grasp.problem import GraspProblem, index_point_ids
from sipcc_drake.grasp.restarts import RestartSettings, solve_grasp_with_restarts
from sipcc_drake.grasp.result import Contact, GraspMetrics, GraspResult, grasp_metrics
from sipcc_drake.grasp.robust import RobustGraspProblem, solve_from_plain, warm_start_from
from sipcc_drake.grasp.scenarios import RobustSettings, RobustSolveSettings, parse_robust, read_wrench_file
from sipcc_drake.grasp.settings import (
    ContactSettings,
    DiscretizationSettings,
    GraspSettings,
    ObjectiveSettings,
    OracleSettings,
    SelfCollisionSettings,
)
from sipcc_drake.grasp.setup import GraspSetup, build_grasp_setup
from sipcc_drake.grasp.solve import solve_grasp
from sipcc_drake.grasp.squeeze import feed_forward_field
from sipcc_drake.grasp.starts import PalmSpec, StartSettings, start_configuration

__all__ = [
    "RestartSettings",
    "solve_grasp_with_restarts",
    "Contact",
    "ContactSettings",
    "DiscretizationSettings",
    "GlobalScoreOracle",
    "GraspMetrics",
    "GraspProblem",
    "GraspResult",
    "GraspSettings",
    "GraspSetup",
    "LocalScoreOracle",
    "MaximumViolationOracle",
    "ObjectiveSettings",
    "OracleSettings",
    "PalmSpec",
    "RobustGraspProblem",
    "RobustSettings",
    "RobustSolveSettings",
    "SelfCollisionSettings",
    "StartSettings",
    "build_grasp_setup",
    "feed_forward_field",
    "grasp_metrics",
    "index_point_ids",
    "make_oracle",
    "parse_robust",
    "read_wrench_file",
    "solve_grasp",
    "solve_from_plain",
    "start_configuration",
    "warm_start_from",
]
