"""Point clouds and SDFs too fine for memory are refused before they allocate (InputError).

SIPCC_DRAKE_MEMORY_LIMIT sets the budget here, so the tests do not depend on the machine.
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry_helpers import box_mesh

from sipcc_drake.errors import InputError
from sipcc_drake.geometry import point_cloud, sdf
from sipcc_drake.geometry.point_cloud import sample_point_cloud
from sipcc_drake.geometry.sdf import SignedDistanceField


def _finest(message: str, what: str) -> float:
    return float(message.split(f"the finest {what} that fits is ")[1].split(" m")[0])


def test_too_fine_a_cloud_is_refused_with_the_finest_that_fits(monkeypatch):
    """1 um on the sphere-sized surface would need ~50 TB: refused, naming the estimate, the
    budget and a spacing that does fit; that spacing then passes the check."""
    monkeypatch.setenv("SIPCC_DRAKE_MEMORY_LIMIT", "64M")
    mesh = box_mesh()  # 40 x 30 x 20 mm: area 5.2e-3 m^2
    with pytest.raises(InputError) as e:
        sample_point_cloud(mesh, 1e-6)
    message = str(e.value)
    assert "1e-06 m" in message and "67.1 MB" in message and "SIPCC_DRAKE_MEMORY_LIMIT" in message
    finest = _finest(message, "spacing")
    assert mesh.area / finest**2 * point_cloud.SAMPLING_BYTES_PER_POINT <= 64 << 20
    point_cloud.check_sampling_memory(mesh.area, finest)  # does not raise
    with pytest.raises(InputError):
        point_cloud.check_sampling_memory(mesh.area, finest * 0.9)


def test_cloud_within_budget_samples(monkeypatch):
    """A spacing whose estimate fits samples as before."""
    monkeypatch.setenv("SIPCC_DRAKE_MEMORY_LIMIT", "64M")
    assert len(sample_point_cloud(box_mesh(), 2e-3)) > 100


def test_too_fine_an_sdf_is_refused_with_the_finest_that_fits(monkeypatch):
    """A grid whose values and their saved copy exceed the budget is refused before any node is
    computed; the resolution the message offers builds."""
    monkeypatch.setenv("SIPCC_DRAKE_MEMORY_LIMIT", "2M")
    mesh = box_mesh()
    with pytest.raises(InputError) as e:
        SignedDistanceField.from_mesh(mesh, 2e-4)
    message = str(e.value)
    assert "SDF resolution 0.0002 m" in message and "nodes at 8 B each" in message
    finest = _finest(message, "resolution")
    field = SignedDistanceField.from_mesh(mesh, finest)
    assert field.values.size * sdf.SDF_BUILD_BYTES_PER_NODE <= 2 << 20
    assert np.isfinite(field.values).all()


def test_sdf_by_path_names_the_mesh(tmp_path, monkeypatch):
    """load_signed_distance_field says which mesh file was too fine."""
    from sipcc_drake.geometry.sdf import load_signed_distance_field

    path = tmp_path / "box.obj"
    box_mesh().export(path)
    monkeypatch.setenv("SIPCC_DRAKE_MEMORY_LIMIT", "2M")
    with pytest.raises(InputError, match="box.obj: SDF resolution"):
        load_signed_distance_field(path, 2e-4, cache_dir=tmp_path / "cache")
