"""Every settings class checks its fields: a wrong type or range is an InputError naming Class.field."""

import dataclasses

import pytest

from sipcc_drake.errors import InputError
from sipcc_drake.grasp import settings as grasp_settings
from sipcc_drake.physics.coacd_pieces import CoacdSettings
from sipcc_drake.physics.mujoco_settings import MujocoSettings
from sipcc_drake.physics.mujoco_surface_prisms import SurfacePrismSettings
from sipcc_drake.physics.settings import HoldSettings
from sipcc_drake.sipcc import settings as sipcc_settings
from sipcc_drake.viz.settings import ViewerSettings

SETTINGS_CLASSES = [
    cls for module in (sipcc_settings, grasp_settings) for cls in vars(module).values()
    if isinstance(cls, type) and dataclasses.is_dataclass(cls) and cls.__name__.endswith("Settings")
    and cls.__module__ == module.__name__
] + [HoldSettings, MujocoSettings, CoacdSettings, SurfacePrismSettings, ViewerSettings]


@pytest.mark.parametrize("cls", SETTINGS_CLASSES, ids=lambda c: c.__name__)
def test_defaults_validate_and_a_wrong_type_names_the_field(cls):
    cls()  # the defaults pass their own checks
    first = dataclasses.fields(cls)[0]
    with pytest.raises(InputError, match=rf"{cls.__name__}\.{first.name}: expected"):
        cls(**{first.name: object()})


@pytest.mark.parametrize("factory, message", [
    (lambda: HoldSettings(time_step_s=0.0), "HoldSettings.time_step_s: must be > 0"),
    (lambda: HoldSettings(push_scale=-0.5), "HoldSettings.push_scale: must be >= 0"),
    (lambda: MujocoSettings(friction_cone="round"), "MujocoSettings.friction_cone: got 'round'"),
    (lambda: MujocoSettings(solver_iterations=0), "MujocoSettings.solver_iterations: must be >= 1"),
    (lambda: CoacdSettings(convex_volume_ratio=1.5),
     r"CoacdSettings.convex_volume_ratio: must be in \[0, 1\]"),
    (lambda: grasp_settings.OracleSettings(lso_neighbourhood=0), "OracleSettings.lso_neighbourhood"),
    (lambda: grasp_settings.ObjectiveSettings(force_weight=-1.0), "ObjectiveSettings.force_weight"),
    (lambda: grasp_settings.SelfCollisionSettings(enabled=1), "SelfCollisionSettings.enabled: expected bool"),
    (lambda: ViewerSettings(object_rgba=(1.0, 0.0, 0.0)), "ViewerSettings.object_rgba"),
    (lambda: sipcc_settings.TerminationSettings(max_outer_iterations=2.5),
     "TerminationSettings.max_outer_iterations: expected int"),
    (lambda: sipcc_settings.SipccSettings(mpcc=None), "SipccSettings.mpcc: expected MpccSettings"),
])
def test_bad_values_name_class_and_field(factory, message):
    with pytest.raises(InputError, match=message):
        factory()
