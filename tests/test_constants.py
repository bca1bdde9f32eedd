"""One home per repeated constant (issue 14): gravity, the solver and oracle names and the default
resolutions each have one definition that every other module reads."""

from __future__ import annotations

import numpy as np
import pytest

from sipcc_drake.errors import InputError


def test_gravity_has_one_value_for_grasp_scene_and_physics():
    """The grasp setup, the Drake scene and the physics scene all take sipcc_drake.gravity's vector,
    the paper's 9.8 m/s^2 along -z."""
    from sipcc_drake import models
    from sipcc_drake.grasp.setup import GraspSetup
    from sipcc_drake.gravity import GRAVITY_W
    from sipcc_drake.physics.scene import HoldScene

    assert GRAVITY_W == (0.0, 0.0, -9.8)
    assert models.GRAVITY_W is GRAVITY_W
    for dataclass in (GraspSetup, HoldScene):
        default = dataclass.__dataclass_fields__["gravity_W"].default_factory()
        np.testing.assert_array_equal(default, GRAVITY_W)  # exact: the same constant
        assert default is not dataclass.__dataclass_fields__["gravity_W"].default_factory()


def test_solver_names_are_the_backends_and_what_settings_accept():
    """SOLVER_NAMES lists the MPCC backends, and MpccSettings accepts exactly those solvers."""
    from sipcc_drake.sipcc.mpcc.solve import BACKENDS, SOLVER_NAMES
    from sipcc_drake.sipcc.settings import MpccSettings

    assert SOLVER_NAMES == tuple(BACKENDS) == ("snopt", "ipopt")
    for name in SOLVER_NAMES:
        assert MpccSettings(solver=name).solver == name
    with pytest.raises(InputError):
        MpccSettings(solver="gurobi")


def test_command_lines_offer_the_one_list_of_solvers_and_oracles():
    """sipcc-grasp and table1 offer SOLVER_NAMES; sipcc-grasp's oracles and the sweep's modes come
    from ORACLE_NAMES (the sweep's order unchanged: LSO, MVO, GSO, default)."""
    import argparse

    from apps import sipcc_grasp, sipcc_sweep, table1
    from sipcc_drake.grasp.oracles import DEFAULT_ORACLE, ORACLE_NAMES, ORACLES
    from sipcc_drake.sipcc.mpcc.solve import SOLVER_NAMES

    def choices(parser: argparse.ArgumentParser, flag: str):
        return next(a for a in parser._actions if flag in a.option_strings).choices

    assert ORACLE_NAMES == tuple(ORACLES) == ("LSO", "MVO", "GSO") and DEFAULT_ORACLE in ORACLE_NAMES
    assert list(choices(sipcc_grasp.build_parser(), "--solver")) == list(SOLVER_NAMES)
    assert sorted(choices(sipcc_grasp.build_parser(), "--oracle")) == sorted(ORACLE_NAMES)
    assert list(sipcc_sweep.MODES) == ["LSO", "MVO", "GSO", "default"]
    assert sipcc_sweep.MODES["default"][0] == DEFAULT_ORACLE
    assert list(choices(table1.build_parser(), "--solver")) == list(SOLVER_NAMES)


def test_default_resolutions_agree_between_geometry_and_grasp():
    """The samplers' own defaults (geometry cannot import the grasp settings) are the grasp's
    DiscretizationSettings defaults, the paper's 1 mm cloud and 0.8 mm SDF."""
    from sipcc_drake.geometry.point_cloud import DEFAULT_CLOUD_RES
    from sipcc_drake.geometry.sdf import DEFAULT_RESOLUTION
    from sipcc_drake.grasp.settings import DiscretizationSettings

    assert DiscretizationSettings().cloud_res == DEFAULT_CLOUD_RES == 1e-3
    assert DiscretizationSettings().sdf_res == DEFAULT_RESOLUTION == 8e-4
