"""Tests of what sipcc_drake.models caches (object mesh parse, object inertia):
same scene, fresh on change."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from pydrake.math import RigidTransform

from sipcc_drake.geometry import mesh_io
from sipcc_drake.models import ObjectModel, build_scene, central_inertia, resolve_object, resolve_robot


def _inertia_of(scene) -> np.ndarray:
    return scene.object_body.default_spatial_inertia().CalcRotationalInertia().CopyToFullMatrix3()


def _direct_inertia(mesh: trimesh.Trimesh, mass: float, com: np.ndarray) -> np.ndarray:
    """The uncached arithmetic (as build_scene always did it)."""
    m = mesh.copy()
    m.density = mass / m.volume
    d = com - np.array(m.center_mass)
    I_com = np.array(m.moment_inertia) + mass * (d @ d * np.eye(3) - np.outer(d, d))
    return 0.5 * (I_com + I_com.T)


def _assert_same_inertia(a: np.ndarray, b: np.ndarray) -> None:
    """Two computations of one inertia agree to 1e-12 of its largest entry: the library and
    _direct_inertia are separate code, and on some CPUs separate code rounds otherwise."""
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())


def test_cached_inertia_is_the_computed_one(tmp_path):
    """The object inertia from a warm cache is the one stored cold (the same bits, read back from
    the file), and agrees with the direct computation."""
    cache = tmp_path / "cache"
    robot = resolve_robot("gripper")
    obj = resolve_object("bowl", cache_dir=cache)
    cold = _inertia_of(build_scene(robot, obj, RigidTransform(), cache_dir=cache))
    assert len(list(cache.glob("inertia_*.npz"))) == 1
    warm = _inertia_of(build_scene(robot, obj, RigidTransform(), cache_dir=cache))
    assert np.array_equal(cold, warm)
    mesh = trimesh.load(str(obj.mesh_path), force="mesh", process=True)
    _assert_same_inertia(central_inertia(obj, cache), _direct_inertia(mesh, obj.mass, obj.com_O))


def test_inertia_entry_follows_mesh_mass_and_com(tmp_path):
    """Another mass, com or mesh content gets its own inertia, not a stale cached one."""
    cache = tmp_path / "cache"
    path = tmp_path / "box.obj"
    trimesh.creation.box(extents=[0.1, 0.2, 0.3]).export(path)
    base = ObjectModel(name="box", mesh_path=path, description_path=None, mass=1.0, com_O=np.zeros(3))
    first = central_inertia(base, cache)
    heavier = ObjectModel(name="box", mesh_path=path, description_path=None, mass=2.0, com_O=np.zeros(3))
    assert np.allclose(central_inertia(heavier, cache), 2.0 * first)
    shifted = ObjectModel(name="box", mesh_path=path, description_path=None, mass=1.0, com_O=[0.0, 0.0, 0.1])
    assert central_inertia(shifted, cache)[0, 0] == pytest.approx(first[0, 0] + 0.01)
    trimesh.creation.box(extents=[0.2, 0.2, 0.3]).export(path)  # the file changes
    wider = mesh_io.load_mesh(path, cache_dir=cache)
    _assert_same_inertia(central_inertia(base, cache), _direct_inertia(wider, 1.0, np.zeros(3)))
    assert not np.allclose(central_inertia(base, cache), first)


def test_edited_object_mesh_reaches_the_scene(tmp_path):
    """After an object's mesh file changes, resolve_object and build_scene see the new mesh."""
    cache = tmp_path / "cache"
    path = tmp_path / "ball.obj"
    trimesh.creation.icosphere(radius=0.05).export(path)
    robot = resolve_robot("gripper")
    small = build_scene(robot, resolve_object(path, mass=1.0, cache_dir=cache), cache_dir=cache)
    trimesh.creation.icosphere(radius=0.10).export(path)
    obj = resolve_object(path, mass=1.0, cache_dir=cache)
    big = build_scene(robot, obj, cache_dir=cache)
    # solid sphere: I = 2/5 m r^2 (icosphere slightly less)
    assert _inertia_of(big)[0, 0] == pytest.approx(4.0 * _inertia_of(small)[0, 0], rel=1e-6)
    assert _inertia_of(big)[0, 0] == pytest.approx(0.4 * 0.1**2, rel=0.02)
