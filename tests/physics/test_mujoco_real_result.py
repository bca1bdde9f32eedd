"""The MuJoCo hold engine on a real sipcc-grasp result: the gripper around the sphere, 3 mm geometry."""

from __future__ import annotations

import json

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco", reason="the MuJoCo engine needs pip mujoco (extra 'physics')")

from sipcc_drake.physics.mujoco_engine import feed_forward_torques, run_hold  # noqa: E402
from sipcc_drake.physics.mujoco_model import build_hold_model  # noqa: E402
from sipcc_drake.physics.mujoco_settings import MujocoSettings  # noqa: E402
from sipcc_drake.physics.scene import scene_from_result  # noqa: E402
from sipcc_drake.physics.settings import HoldSettings  # noqa: E402

COARSE = 3e-3


@pytest.fixture(scope="module")
def coarse_sphere_result(tmp_path_factory):
    """(result dict, cache dir): a converged LSO solve of the gripper's close start on the sphere."""
    from sipcc_drake.grasp.case import GraspCase, prepare_case
    from sipcc_drake.grasp.solve import solve_grasp

    cache = tmp_path_factory.mktemp("mujoco_real_cache")
    prepared = prepare_case(GraspCase(object="sphere", start="close", cloud_res=COARSE, sdf_res=COARSE),
                            cache_dir=cache)
    result = solve_grasp(prepared.setup, prepared.q_start, oracle="LSO", settings=prepared.solver_settings())
    data = json.loads(json.dumps(result.to_json()))  # as a reader of the JSON file sees it
    assert data["contacts"], "the coarse solve found no contacts"
    return data, cache


def test_mujoco_kinematics_match_the_result(coarse_sphere_result):
    """MuJoCo's gripper, welded at the result's base and set to its q, has every link at its X_WL.

    The mimic joint included: MuJoCo compiles the URDF's mimic tag as a joint equality.
    """
    result, cache = coarse_sphere_result
    hold = build_hold_model(scene_from_result(result), HoldSettings(), MujocoSettings(), cache_dir=cache)
    agree = [n for n in hold.notes if n.startswith("link poses at q agree")]
    assert agree, hold.notes


def test_feed_forward_is_the_virtual_work_of_the_contact_forces(coarse_sphere_result):
    """The feed-forward is the virtual work of the result's forces: tau_j = sum_i f_i . d p_i / d q_j.

    p_i fixed on its link, differentiated by central differences of MuJoCo's own forward
    kinematics (not its Jacobian).
    """
    result, cache = coarse_sphere_result
    scene = scene_from_result(result)
    hold = build_hold_model(scene, HoldSettings(), MujocoSettings(), cache_dir=cache)
    model = hold.model
    data = mujoco.MjData(model)
    data.qpos[:] = hold.qpos_start
    mujoco.mj_forward(model, data)
    tau = feed_forward_torques(hold, data, scene.robot.contacts)

    def points_W(qpos, p_B):
        d = mujoco.MjData(model)
        d.qpos[:] = qpos
        mujoco.mj_kinematics(model, d)
        return [d.xmat[b].reshape(3, 3) @ p + d.xpos[b] for b, p in p_B]

    p_B = []
    for c in scene.robot.contacts:
        b = hold.link_bodies[c.link]
        p_B.append((b, data.xmat[b].reshape(3, 3).T @ (c.point_W - data.xpos[b])))
    eps = 1e-6
    expected = np.zeros(model.nv)
    for dof in hold.robot_dofs:
        qpos_adr = model.jnt_qposadr[model.dof_jntid[dof]]  # hinge joints: one qpos per dof
        plus, minus = hold.qpos_start.copy(), hold.qpos_start.copy()
        plus[qpos_adr] += eps
        minus[qpos_adr] -= eps
        for c, a, b in zip(scene.robot.contacts, points_W(plus, p_B), points_W(minus, p_B)):
            expected[dof] += c.force_W @ (a - b) / (2 * eps)
    assert np.abs(expected).max() > 1e-3  # the forces load the fingers
    np.testing.assert_allclose(tau, expected, atol=1e-7)


def test_hold_of_a_real_result_runs_to_the_contract(coarse_sphere_result):
    """A result dict goes through the engine and comes back as the contract's dict.

    A settle of the full 2 s or a reported early stop, finite figures, and the notes of how the
    robot was modelled.
    """
    result, cache = coarse_sphere_result
    out = run_hold(result, HoldSettings(), feed_forward=True, push=False, cache_dir=cache)
    settle = out["settle"]
    assert out["engine"] == "mujoco" and out["feed_forward"] is True and out["pushes"] == []
    assert np.isfinite([settle["translation_m"], settle["rotation_deg"], settle["drift_translation_m"]]).all()
    assert settle["passed"] == (settle["translation_m"] < 5e-3 and settle["rotation_deg"] < 5.0)
    if settle["duration_s"] < 2.0 - 1e-9:
        assert any("settle stopped" in n for n in out["notes"]), out["notes"]
    assert any("URDF compiled by MuJoCo" in n for n in out["notes"])
    assert any("links given contact geometry" in n for n in out["notes"])
    assert out["wall_time_s"] < 60.0
