"""The generic SIPCC solver: problem interface, MPCC step, exchange loop."""

from sipcc_drake.sipcc.oracle import DeepestPointOracle, Oracle, OracleQuery
from sipcc_drake.sipcc.problem import SipccProblem

__all__ = ["DeepestPointOracle", "Oracle", "OracleQuery", "SipccProblem"]
