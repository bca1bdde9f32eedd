"""Physics hold check: does a grasp result hold in an independent simulation (issue 13)?

The engine contract (what every engine's ``run_hold`` takes and returns) is in
sipcc_drake/physics/engine_contract.md.
"""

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

__all__ = [
    "HoldContact",
    "HoldLink",
    "HoldObject",
    "HoldRobot",
    "HoldScene",
    "HoldSettings",
    "make_object",
    "scene_from_result",
]
