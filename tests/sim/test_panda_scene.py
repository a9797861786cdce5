"""The generated MuJoCo model against the published Panda kinematics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sim.panda import HOME_FLANGE_POS_BASE_M, HOME_Q_RAD, Q_MAX_RAD, Q_MIN_RAD, fk_dh
from sim.plan import default_plan
from sim.scene import FLANGE_TO_TIP_M, JOINT_NAMES, build_scene_xml, export_mjcf


@pytest.fixture(scope="module")
def model_data() -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = mujoco.MjModel.from_xml_string(build_scene_xml(None))
    return m, mujoco.MjData(m)


def test_home_flange_matches_published(model_data) -> None:
    m, d = model_data
    d.qpos[:] = HOME_Q_RAD
    mujoco.mj_kinematics(m, d)
    np.testing.assert_allclose(d.site("flange").xpos, HOME_FLANGE_POS_BASE_M, atol=1e-4)
    np.testing.assert_allclose(d.site("flange").xmat.reshape(3, 3)[:, 2], [0, 0, -1], atol=1e-9)
    np.testing.assert_allclose(fk_dh(HOME_Q_RAD)[:3, 3], HOME_FLANGE_POS_BASE_M, atol=1e-4)
    tip = d.site("needle_tip").xpos
    np.testing.assert_allclose(tip, HOME_FLANGE_POS_BASE_M - [0, 0, FLANGE_TO_TIP_M], atol=1e-4)


def test_model_fk_equals_dh_at_random_configurations(model_data) -> None:
    m, d = model_data
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(Q_MIN_RAD, Q_MAX_RAD)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        T = fk_dh(q)
        np.testing.assert_allclose(d.site("flange").xpos, T[:3, 3], atol=1e-9)
        np.testing.assert_allclose(d.site("flange").xmat.reshape(3, 3), T[:3, :3], atol=1e-9)


def test_exported_mjcf_loads_standalone(tmp_path) -> None:
    plan = default_plan()
    path = export_mjcf(tmp_path / "scene.xml", plan)
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.opt.timestep == pytest.approx(0.001)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for site in ("flange", "needle_tip"):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site) >= 0
    for i, name in enumerate(JOINT_NAMES):
        j = m.joint(name)
        np.testing.assert_allclose(j.range, [Q_MIN_RAD[i], Q_MAX_RAD[i]])
    for t in plan.targets:
        for kind in ("entry", "target"):
            sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"target/{t.name}/{kind}")
            assert sid >= 0
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(
        d.site("target/T1/target").xpos, plan.target("T1").target_base_m, atol=1e-9
    )
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)


def test_intvelocity_target_is_clamped_to_the_joint_range(model_data) -> None:
    m, _ = model_data
    d = mujoco.MjData(m)
    pos_act = [m.actuator_actadr[m.actuator(f"joint{i + 1}_pos").id] for i in range(7)]
    d.qpos[:] = HOME_Q_RAD
    d.act[pos_act] = HOME_Q_RAD
    d.ctrl[2:4] = 2.0  # joint2 at +2 rad/s for 1.5 s would pass its 1.7628 rad limit
    mujoco.mj_step(m, d, nstep=1500)
    assert d.act[pos_act[1]] <= Q_MAX_RAD[1] + 1e-9
