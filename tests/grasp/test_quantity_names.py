"""One name per quantity (issue 14): the cloud and SDF resolutions are cloud_res and sdf_res from
the command line down to the sampler, and a sidecar written with the older names still reads."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest

from sipcc_drake.errors import ModelError
from sipcc_drake.geometry import ObjectPointCloud, load_point_cloud, sample_point_cloud
from sipcc_drake.grasp import case, sidecar
from sipcc_drake.grasp.settings import DiscretizationSettings


def test_the_resolutions_have_the_cli_names_down_to_the_sampler():
    """GraspCase, DiscretizationSettings, the samplers and the cloud all say cloud_res."""
    assert {"cloud_res", "sdf_res"} <= set(case.GraspCase.__dataclass_fields__)
    assert set(DiscretizationSettings.__dataclass_fields__) == {"cloud_res", "sdf_res"}
    for function in (sample_point_cloud, load_point_cloud):
        assert "cloud_res" in inspect.signature(function).parameters
    assert "cloud_res" in ObjectPointCloud.__dataclass_fields__


@pytest.mark.parametrize("key", ["cloud_res", "sdf_res"])
def test_a_sidecar_with_the_older_name_still_reads(key):
    """A sidecar key under its older name (cloud_spacing, sdf_resolution) gives the same value."""
    old = sidecar.SIDECAR_OLD_NAMES[key]
    where = Path("robot.grasp.json")
    assert sidecar.sidecar_value({old: 2e-3}, key, where, 1e-3) == 2e-3
    assert sidecar.sidecar_value({key: 3e-3}, key, where, 1e-3) == 3e-3
    assert sidecar.sidecar_value({key: 3e-3, old: 3e-3}, key, where, 1e-3) == 3e-3
    assert sidecar.sidecar_value({}, key, where, 1e-3) == 1e-3


def test_a_sidecar_with_both_names_disagreeing_is_refused():
    """Both names with different values: a ModelError naming the file and both keys."""
    with pytest.raises(ModelError, match=r"robot\.grasp\.json.*cloud_res.*cloud_spacing"):
        sidecar.sidecar_value({"cloud_res": 1e-3, "cloud_spacing": 2e-3}, "cloud_res",
                            Path("robot.grasp.json"), 1e-3)
