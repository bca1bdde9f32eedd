"""Guard points of the grasp: near links only, capped per link, from the thinned cloud, thin walls only."""

import dataclasses

import numpy as np
import pytest
from tolerances import DISTANCE_ATOL

from sipcc_drake.errors import InputError
from sipcc_drake.geometry.mesh_io import load_mesh_volume_and_area
from sipcc_drake.grasp.problem import GraspProblem
from sipcc_drake.grasp.settings import GuardPointSettings


def _with_guards(prepared, **fields):
    """A GraspProblem of the prepared case with its guard settings replaced."""
    setup = dataclasses.replace(
        prepared.setup,
        settings=dataclasses.replace(prepared.setup.settings, guards=GuardPointSettings(**fields)),
    )
    return GraspProblem(setup, prepared.q_start)


def test_wall_thickness_tells_thin_walls_from_solids(coarse_glass, coarse_sphere):
    """2 V / A: a solid ball of radius r gives 2r/3 (the sphere: r = 63 mm);
    the wine glass's wall, a few mm."""
    assert coarse_sphere[0].setup.wall_thickness == pytest.approx(2 * 0.063 / 3, rel=0.01)
    assert 1e-3 < coarse_glass[0].setup.wall_thickness < 5e-3


def test_volume_and_area_of_a_box_mesh(tmp_path):
    """A 0.1 x 0.2 x 0.3 m box: volume 6e-3 m^3, area 0.22 m^2,
    from the file and again from its cache entry."""
    import trimesh

    path = tmp_path / "box.obj"
    trimesh.creation.box(extents=(0.1, 0.2, 0.3)).export(path)
    for _ in range(2):
        volume, area = load_mesh_volume_and_area(path, cache_dir=tmp_path / "cache")
        assert volume == pytest.approx(6e-3, rel=1e-9)
        assert area == pytest.approx(0.22, rel=1e-9)


def test_guards_are_near_capped_closest_and_one_per_cube(coarse_glass):
    """Every guard is within the reach of its link, a link has at most max_per_link, they are the
    link's closest points of the thinned cloud, and no two share a spacing-sized cube.

    Distances are compared up to DISTANCE_ATOL (1e-15 m): guard_points and constraint_values
    change frames in batches of other sizes, which round differently on some CPUs (a guard was
    then nearer than itself, by an ulp)."""
    prepared, _ = coarse_glass
    settings = dict(distance=0.03, spacing=0.008, max_per_link=6)
    problem = _with_guards(prepared, **settings)
    q = prepared.q_start
    Y = problem.guard_points(q)
    links, points = problem.split(Y)
    assert len(Y) > 0
    g = problem.constraint_values(q, Y)
    assert np.all(g <= settings["distance"] + DISTANCE_ATOL)
    _, g_star = problem.deepest_points(q)
    assert set(np.unique(links)) <= set(np.flatnonzero(g_star <= settings["distance"]))
    thinned = problem._thinned_cloud(settings["spacing"])
    cloud = prepared.setup.cloud_W.points
    for link in np.unique(links):
        mine = points[links == link]
        assert len(mine) <= settings["max_per_link"] and len(np.unique(mine)) == len(mine)
        assert np.all(np.isin(mine, thinned))
        # no other point of the thinned cloud is closer to the link than the farthest guard when
        # the link has max_per_link of them, or within reach when it has fewer
        everything = problem.constraint_values(q, problem.join(np.full(len(thinned), link), thinned))
        others = everything[~np.isin(thinned, mine)]
        full = len(mine) == settings["max_per_link"]
        bound = g[links == link].max() if full else settings["distance"]
        assert others.min() >= bound - DISTANCE_ATOL
    cells = np.floor((cloud[thinned] - cloud.min(axis=0)) / settings["spacing"]).astype(int)
    assert len(np.unique(cells, axis=0)) == len(thinned)


def test_no_guards_for_a_solid_or_a_robot_out_of_reach(coarse_sphere, coarse_glass):
    """The sphere is no thin wall: no guards; a gripper 0.5 m from the glass has no link within reach."""
    prepared, problem = coarse_sphere
    assert len(problem.guard_points(prepared.q_start)) == 0
    prepared, problem = coarse_glass
    q = prepared.q_start.copy()
    q[prepared.setup.scene.q_names().index("base_x")] -= 0.5
    assert len(problem.guard_points(q)) == 0


def test_guard_settings_are_checked():
    """Bad guard settings name the field."""
    with pytest.raises(InputError, match="spacing"):
        GuardPointSettings(spacing=0.0)
    with pytest.raises(InputError, match="max_per_link"):
        GuardPointSettings(max_per_link=0)
    with pytest.raises(InputError, match="max_wall_thickness"):
        GuardPointSettings(max_wall_thickness=-1.0)
