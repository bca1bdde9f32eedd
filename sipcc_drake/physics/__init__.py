"""Physics hold check: whether a grasp result holds in an independent simulation (issue 13).

The engine contract (what every engine's ``run_hold`` takes and returns) is in
sipcc_drake/physics/engine_contract.md.
"""

from sipcc_drake.physics.hold import ENGINES, hold_check
from sipcc_drake.physics.report import EngineRun, EngineVerdict, HoldReport, PushVerdict, SettleVerdict
from sipcc_drake.physics.scene import (
    HoldContact,
    HoldLink,
    HoldObject,
    HoldRobot,
    HoldScene,
    make_object,
    scene_from_result,
)
from sipcc_drake.physics.settings import HoldSettings
from sipcc_drake.physics.verify import hold_verifier, record_hold_check

__all__ = [
    "ENGINES",
    "EngineRun",
    "EngineVerdict",
    "HoldReport",
    "PushVerdict",
    "SettleVerdict",
    "hold_check",
    "hold_verifier",
    "record_hold_check",
    "HoldContact",
    "HoldLink",
    "HoldObject",
    "HoldRobot",
    "HoldScene",
    "HoldSettings",
    "make_object",
    "scene_from_result",
]
