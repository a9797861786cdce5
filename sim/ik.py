"""Differential IK for the needle tip: a hand-written damped-least-squares step.

Why hand-written and not mink, measured with `compare_ik_backends()` (`python -m
sim.bench`) on this model (2-core development VM, mujoco 4.0.1, mink 1.3.0 with daqp,
n = 2000; the VM is shared, figures vary by ~20 %):

    bare mj_step                  4.4 us
    ours, one DLS step           21 us   (mj_kinematics + mj_comPos + mj_jacSite + solve,
                                          6x6 eigen-decomposition by LAPACK dsyevd;
                                          converges to 0.1 mm in 2 iterations)
    mink, one solve_ik (daqp)    89 us   (FrameTask + configuration and velocity
                                          limits; 9 iterations, velocity-limited)

mink is ~4x our step. At the 50 Hz control rate its solve alone would cost ~4.5 ms per
simulated second, about a bare 1 kHz physics loop by itself, which leaves nothing of the
3x budget for reading and decoding frames. The DLS step also hands us sigma_min for the
singularity stop for free. Limits are handled in `sim.robot` after the step (uniform
speed scaling, per-tick acceleration limit, position-limit braking), which the QP would
otherwise do. mink stays an optional dependency (``pip install mink``, in the test
extras) used only by `compare_ik_backends`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt

from sim.errors import SimError

try:
    from scipy.linalg import lapack as _lapack

    _scipy_dsyevd = _lapack.dsyevd  # pyright: ignore[reportAttributeAccessIssue]

    def _dsyevd(a: npt.NDArray[np.float64]) -> tuple[Any, Any, int]:
        return _scipy_dsyevd(a)
except ImportError:  # pragma: no cover - scipy is a dependency

    def _dsyevd(a: npt.NDArray[np.float64]) -> tuple[Any, Any, int]:
        w, v = np.linalg.eigh(a)
        return w, v, 0


def so3_log(R: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Rotation vector of a rotation matrix.

    Args:
        R: (3, 3) rotation.

    Returns:
        (3,) axis * angle [rad], angle in [0, pi].
    """
    cos_a = (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) * 0.5
    cos_a = min(1.0, max(-1.0, cos_a))
    angle = math.acos(cos_a)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-7:
        return 0.5 * v
    s = math.sin(angle)
    if s > 1e-6:
        return v * (angle / (2.0 * s))
    # angle near pi: axis from the diagonal
    axis = np.sqrt(np.maximum((np.diag(R) + 1.0) * 0.5, 0.0))
    k = int(np.argmax(axis))
    for j in range(3):
        if j != k:
            axis[j] = math.copysign(axis[j], R[k, j] + R[j, k])
    return axis / np.linalg.norm(axis) * angle


def so3_exp(w: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Rotation matrix of a rotation vector (Rodrigues).

    Args:
        w: (3,) axis * angle [rad].

    Returns:
        (3, 3) rotation.
    """
    angle = math.sqrt(float(w @ w))
    if angle < 1e-12:
        return np.eye(3)
    k = w / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


@dataclass(frozen=True)
class DlsParams:
    """Parameters of the damped-least-squares step.

    Attributes:
        damping_max: largest damping lambda (units of the singular values: m/rad
            for the position rows, 1 for the rotation rows).
        sigma_damping_start: damping starts when the smallest singular value
            falls below this; lambda^2 = damping_max^2 (1 - (sigma_min/start)^2).
        nullspace_gain_1_s: gain pulling the joints toward the home posture in the
            null space of the task [1/s].
    """

    damping_max: float = 0.05
    sigma_damping_start: float = 0.06
    nullspace_gain_1_s: float = 2.0


class DlsIk:
    """6-D differential IK on one site: task twist -> joint velocities.

    The caller keeps `data` kinematics current (`mj_step1`, or `mj_kinematics` +
    `mj_comPos`) before `solve`.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        site_name: str,
        q_home_rad: npt.ArrayLike,
        params: DlsParams | None = None,
    ) -> None:
        site_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site_name)
        if site_id < 0:
            raise SimError(f"no site '{site_name}' in the model")
        self.model = model
        self.site_id = site_id
        self.params = params or DlsParams()
        self.q_home_rad = np.asarray(q_home_rad, dtype=np.float64).copy()
        nv = model.nv
        self._jac = np.zeros((6, nv))
        self.sigma_min = float("inf")

    def jacobian(self, data: mujoco.MjData) -> npt.NDArray[np.float64]:
        """(6, nv) site Jacobian, rows [linear; angular], base frame."""
        mujoco.mj_jacSite(self.model, data, self._jac[:3], self._jac[3:], self.site_id)
        return self._jac

    def solve(
        self,
        data: mujoco.MjData,
        twist_base: npt.NDArray[np.float64],
        jac: npt.NDArray[np.float64] | None = None,
        nullspace: bool = True,
    ) -> npt.NDArray[np.float64]:
        """Joint velocities realising a tip twist, with home-posture null-space motion.

        Args:
            data: state with current kinematics.
            twist_base: (6,) [v (m/s); w (rad/s)] of the site, base frame.
            jac: (6, nv) Jacobian from `jacobian(data)` if already computed.
            nullspace: pull toward the home posture in the null space (off: no internal
                motion, e.g. while holding still).

        Returns:
            (nv,) joint velocities [rad/s]. Also sets `sigma_min` (smallest singular
            value of the Jacobian).
        """
        J = self.jacobian(data) if jac is None else jac
        # Eigen-decomposition of J J^T (6x6) gives the squared singular values and the
        # left singular vectors; cheaper than an SVD of J for the same damped inverse
        # J+ = J^T U diag(1 / (s^2 + lambda^2)) U^T.
        # LAPACK's dsyevd directly: numpy's eigh wrapper costs 9 us here, dsyevd 3.6 us.
        S2, U, info = _dsyevd(J @ J.T)
        if info != 0:  # pragma: no cover - a 6x6 symmetric matrix always converges
            S2, U = np.linalg.eigh(J @ J.T)
        p = self.params
        s2_min = S2[0] if S2[0] > 0.0 else 0.0
        s_min = math.sqrt(s2_min)
        self.sigma_min = s_min
        if s_min < p.sigma_damping_start:
            lam2 = p.damping_max * p.damping_max * (1.0 - s2_min / (p.sigma_damping_start**2))
        else:
            lam2 = 0.0
        inv = 1.0 / (S2 + lam2) if lam2 > 0.0 else 1.0 / np.maximum(S2, 1e-12)
        if nullspace and p.nullspace_gain_1_s > 0.0:
            dq0 = p.nullspace_gain_1_s * (self.q_home_rad - data.qpos[: self.model.nv])
            # dq = J+ v + (I - J+ J) dq0 = dq0 + J+ (v - J dq0)
            return dq0 + J.T @ (U @ (inv * (U.T @ (twist_base - J @ dq0))))
        return J.T @ (U @ (inv * (U.T @ twist_base)))


def _time_per_call_us(fn: Any, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def compare_ik_backends(n: int = 2000, seed: int = 0) -> dict[str, float]:
    """Time one IK step of ours against mink's on the same model; check convergence.

    Timing: `n` steps each at a fixed configuration (home), Jacobian included.
    Convergence: from home, drive the tip to a pose 5 cm away and rotated 10 deg,
    integrating the returned velocities kinematically (dt = 10 ms, gain 1/dt on the
    pose error, at most 200 iterations); report iterations to 0.1 mm / 0.1 deg and
    the final errors.

    Args:
        n: timed steps per backend.
        seed: for the target offset direction.

    Returns:
        dict with ``ours_us_per_step``, ``mink_us_per_step``, ``bare_mj_step_us``,
        ``ours_iters``, ``mink_iters``, ``ours_final_pos_err_mm``,
        ``mink_final_pos_err_mm``, ``ours_final_rot_err_deg``, ``mink_final_rot_err_deg``.

    Raises:
        SimError: if mink (and daqp) is not installed.
    """
    try:
        import mink  # noqa: PLC0415  (optional dependency)
    except ImportError as exc:
        raise SimError(
            "compare_ik_backends needs mink: pip install mink (or contactless-console[bench])"
        ) from exc

    from sim.panda import DQ_MAX_RAD_S, HOME_Q_RAD  # noqa: PLC0415
    from sim.scene import JOINT_NAMES, TIP_SITE, build_scene_xml  # noqa: PLC0415

    model = mujoco.MjModel.from_xml_string(build_scene_xml(None))
    data = mujoco.MjData(model)
    data.qpos[:] = HOME_Q_RAD
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    site_id = model.site(TIP_SITE).id

    rng = np.random.default_rng(seed)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    p_goal = data.site_xpos[site_id] + 0.05 * d
    R_goal = so3_exp(np.radians(10.0) * np.array([1.0, 0.0, 0.0])) @ data.site_xmat[
        site_id
    ].reshape(3, 3)

    dt = 0.01
    out: dict[str, float] = {}

    # bare physics step on the same model, for scale
    sim_data = mujoco.MjData(model)
    sim_data.qpos[:] = HOME_Q_RAD
    sim_data.act[
        [model.actuator_actadr[model.actuator(f"joint{i + 1}_pos").id] for i in range(7)]
    ] = HOME_Q_RAD
    out["bare_mj_step_us"] = _time_per_call_us(lambda: mujoco.mj_step(model, sim_data), n)

    # --- ours
    ik = DlsIk(model, TIP_SITE, HOME_Q_RAD)

    def err6(dat: mujoco.MjData) -> npt.NDArray[np.float64]:
        e = np.empty(6)
        e[:3] = p_goal - dat.site_xpos[site_id]
        e[3:] = so3_log(R_goal @ dat.site_xmat[site_id].reshape(3, 3).T)
        return e

    def ours_step() -> npt.NDArray[np.float64]:
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        return ik.solve(data, err6(data) / dt)

    out["ours_us_per_step"] = _time_per_call_us(ours_step, n)
    data.qpos[:] = HOME_Q_RAD
    iters = -1
    for k in range(200):
        dq = ours_step()
        e = err6(data)
        if np.linalg.norm(e[:3]) < 1e-4 and np.linalg.norm(e[3:]) < np.radians(0.1):
            iters = k
            break
        data.qpos[:] += dq * dt
    mujoco.mj_kinematics(model, data)
    e = err6(data)
    out["ours_iters"] = float(iters)
    out["ours_final_pos_err_mm"] = float(np.linalg.norm(e[:3]) * 1e3)
    out["ours_final_rot_err_deg"] = float(np.degrees(np.linalg.norm(e[3:])))

    # --- mink
    configuration = mink.Configuration(model)
    configuration.update(HOME_Q_RAD.copy())
    task = mink.FrameTask(
        TIP_SITE, "site", position_cost=1.0, orientation_cost=1.0, lm_damping=1e-6
    )
    T_goal = np.eye(4)
    T_goal[:3, :3] = R_goal
    T_goal[:3, 3] = p_goal
    task.set_target(mink.SE3.from_matrix(T_goal))
    limits = [
        mink.ConfigurationLimit(model),
        mink.VelocityLimit(model, dict(zip(JOINT_NAMES, DQ_MAX_RAD_S, strict=True))),
    ]

    def mink_step() -> npt.NDArray[np.float64]:
        return mink.solve_ik(configuration, [task], dt, "daqp", damping=1e-3, limits=limits)

    out["mink_us_per_step"] = _time_per_call_us(mink_step, n)
    configuration.update(HOME_Q_RAD.copy())
    iters = -1
    for k in range(200):
        err = task.compute_error(configuration)
        if np.linalg.norm(err[:3]) < 1e-4 and np.linalg.norm(err[3:]) < np.radians(0.1):
            iters = k
            break
        configuration.integrate_inplace(mink_step(), dt)
    data.qpos[:] = configuration.q
    mujoco.mj_kinematics(model, data)
    e = err6(data)
    out["mink_iters"] = float(iters)
    out["mink_final_pos_err_mm"] = float(np.linalg.norm(e[:3]) * 1e3)
    out["mink_final_rot_err_deg"] = float(np.degrees(np.linalg.norm(e[3:])))
    return out
