"""Checks of results that are independent of the solver's own success test.

grasp_checker: recomputes a sipcc-grasp result's physics from its JSON alone (numpy, scipy,
trimesh; nothing else from sipcc_drake).
"""

from sipcc_drake.checking.grasp_checker import CheckReport, ContactCheck, check_grasp_result

__all__ = ["CheckReport", "ContactCheck", "check_grasp_result"]
