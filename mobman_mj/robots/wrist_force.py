"""The wrist force/torque sensor against the tip's contact force, with the tool pressing on the table.

What a real robot measures is the wrist sensor; what the seed's laws need is the constraint force
``lambda_h`` at the tip. Between the two lie the parts beyond the sensor (for TIAGo: the sensor's own
outer half and the tool disc, 0.2 kg). Newton for that subtree ``S`` (mass ``m``, centre-of-mass
acceleration ``a``, gravity ``g``)::

    F_parent->S + F_table->tip + m g = m a

MuJoCo's ``force`` sensor reads ``F_parent->S`` in the sensor site's frame. The contact force the wrist
reading implies, ``F_est = -F_parent->S``, therefore differs from the contact force by

    F_est - F_table->tip = m g - m a            (gravity term, inertial term)

and the wrist torque likewise by the moments of those terms about the sensor's origin. This module
presses the tip on the table (the arm held by a PD around ``press_configuration`` with the plant's own
gravity and Coriolis compensation, plus a feed-forward ``J^T`` push) and measures both sides; a second
phase drives the wheels so that the tool accelerates with the platform and the inertial term shows.
The contact force is MuJoCo's ``mj_contactForce`` of the tip-table contact; ``m a`` comes from MuJoCo's
body accelerations (``mj_objectAcceleration``, which includes ``-g``, as an accelerometer reads).
All forces in world axes (N), torques about the sensor site (N m).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mobman_mj.errors import InvalidParameterError
from mobman_mj.robots.description import RobotDescription
from mobman_mj.robots.mujoco_model import (
    FORCE_SENSOR,
    ROOT_JOINT,
    SENSOR_SITE,
    SURFACE_GEOM,
    TIP_GEOM,
    TIP_SITE,
    TORQUE_SENSOR,
    arm_dof_addresses,
    arm_qpos_addresses,
    build_model,
)

#: PD hold of the arm (N m/rad, N m s/rad) and the wheels' brake, and the drive of the second phase (N m)
ARM_KP, ARM_KD = 60.0, 6.0
WHEEL_KP, WHEEL_KD = 20.0, 4.0


@dataclass(frozen=True)
class WristPhase:
    """Means over one measurement window (world axes; forces N, torques N m about the sensor site).

    contact_force: the table's force on the tip (``mj_contactForce``).
    wrist_estimate: the contact force the wrist sensor implies, ``-F_parent->S``.
    gravity_term, inertial_term: ``m g`` and ``-m a`` of the parts beyond the sensor.
    contact_torque, wrist_torque_estimate: the same about the sensor's origin.
    gravity_torque, inertial_torque: the moments of the two terms about the sensor's origin.
    max_abs_platform_accel: the platform's largest horizontal acceleration in the window (m/s^2).
    steps, in_contact_steps, clipped_steps: the window's length, and how many steps had a tip
        contact, and a clipped torque.
    """

    contact_force: np.ndarray
    wrist_estimate: np.ndarray
    gravity_term: np.ndarray
    inertial_term: np.ndarray
    contact_torque: np.ndarray
    wrist_torque_estimate: np.ndarray
    gravity_torque: np.ndarray
    inertial_torque: np.ndarray
    max_abs_platform_accel: float
    steps: int
    in_contact_steps: int
    clipped_steps: int

    @property
    def difference(self) -> np.ndarray:
        """``wrist_estimate - contact_force`` (3,) (N)."""
        return self.wrist_estimate - self.contact_force

    @property
    def residual(self) -> np.ndarray:
        """What the gravity and inertial terms leave unexplained of ``difference`` (3,) (N)."""
        return self.difference - self.gravity_term - self.inertial_term

    @property
    def torque_residual(self) -> np.ndarray:
        """The same for the torques (3,) (N m)."""
        return self.wrist_torque_estimate - self.contact_torque - self.gravity_torque - self.inertial_torque


@dataclass(frozen=True)
class WristForceResult:
    """The pressing experiment: a static phase and a driving phase, and the subtree beyond the sensor."""

    push_n: float
    drive_nm: float
    mass_beyond_sensor_kg: float
    static: WristPhase
    driving: WristPhase


class _Accumulator:
    def __init__(self) -> None:
        self.rows: dict[str, list[np.ndarray]] = {}
        self.steps = self.contact = self.clipped = 0
        self.max_accel = 0.0

    def add(self, **vectors: np.ndarray) -> None:
        for k, v in vectors.items():
            self.rows.setdefault(k, []).append(np.array(v, dtype=float))

    def phase(self) -> WristPhase:
        mean = {k: np.mean(v, axis=0) for k, v in self.rows.items()}
        return WristPhase(
            **mean,
            max_abs_platform_accel=self.max_accel,
            steps=self.steps,
            in_contact_steps=self.contact,
            clipped_steps=self.clipped,
        )


class PressHold:
    """The experiment's arm and wheel torques: the arm held by a PD around ``press_configuration`` with the
    plant's own bias (gravity, Coriolis) compensated and a feed-forward push ``J_tip^T (0, 0, -push_n)``;
    the wheels braked by a PD on their angles, or driven with ``drive_nm`` (N m) each."""

    def __init__(self, m: mujoco.MjModel, desc: RobotDescription, push_n: float):
        self.m = m
        self.arm_q, self.arm_v = arm_qpos_addresses(m, desc), arm_dof_addresses(m, desc)
        self.wheel_q = np.array([m.jnt_qposadr[m.joint(n).id] for n in desc.wheel_joints])
        self.wheel_v = np.array([m.jnt_dofadr[m.joint(n).id] for n in desc.wheel_joints])
        act = {m.actuator(i).name: i for i in range(m.nu)}
        self.arm_act = np.array([act[n] for n in desc.arm_joints])
        self.wheel_act = np.array([act[n] for n in desc.wheel_joints])
        self.lo, self.hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
        self.q_ref = np.array(desc.press_configuration)
        self.push = np.array([0.0, 0.0, -push_n])
        self.tip_site = m.site(TIP_SITE).id
        self._jac = np.zeros((3, m.nv))

    def start(self, d: mujoco.MjData) -> None:
        """The robot at rest at its start pose, the arm at ``press_configuration`` (the tip touching)."""
        mujoco.mj_resetData(self.m, d)
        d.qpos[self.arm_q] = self.q_ref
        mujoco.mj_forward(self.m, d)

    def torque(self, d: mujoco.MjData, drive_nm: float | None = None) -> tuple[np.ndarray, bool]:
        """``(ctrl, clipped)``: the torques clipped to the motors' ranges, and whether any was clipped."""
        mujoco.mj_jacSite(self.m, d, self._jac, None, self.tip_site)
        tau = np.zeros(self.m.nu)
        tau[self.arm_act] = (
            d.qfrc_bias[self.arm_v]
            + self._jac[:, self.arm_v].T @ self.push
            + ARM_KP * (self.q_ref - d.qpos[self.arm_q])
            - ARM_KD * d.qvel[self.arm_v]
        )
        if drive_nm is None:
            tau[self.wheel_act] = -WHEEL_KP * d.qpos[self.wheel_q] - WHEEL_KD * d.qvel[self.wheel_v]
        else:
            tau[self.wheel_act] = drive_nm
        ctrl = np.clip(tau, self.lo, self.hi)
        return ctrl, bool(np.any(ctrl != tau))


def press_on_table(
    desc: RobotDescription,
    *,
    push_n: float = 10.0,
    drive_nm: float = 1.5,
    settle_s: float = 0.6,
    window_s: float = 0.3,
    model: mujoco.MjModel | None = None,
) -> WristForceResult:
    """Press the tip on the table with ``push_n`` (N), then drive both wheels with ``drive_nm`` (N m).

    Phase 1: ``settle_s`` to settle, then a ``window_s`` static window. Phase 2: the wheels' brake is
    released and both are driven forward with ``drive_nm`` for ``window_s`` (the tip slides on the
    frictionless table). Returns the means of each window.
    """
    for name, value in (("push_n", push_n), ("settle_s", settle_s), ("window_s", window_s)):
        if not (np.isfinite(value) and value > 0):
            raise InvalidParameterError(name, value, "must be a positive finite number")
    if not np.isfinite(drive_nm):
        raise InvalidParameterError("drive_nm", drive_nm, "must be finite")
    m = model if model is not None else build_model(desc)
    d = mujoco.MjData(m)
    hold = PressHold(m, desc, push_n)
    hold.start(d)
    site = m.site(SENSOR_SITE).id
    body = int(m.site_bodyid[site])
    subtree = [b for b in range(m.nbody) if _in_subtree(m, b, body)]
    mass = float(sum(m.body_mass[b] for b in subtree))
    tip_geom, surface = m.geom(TIP_GEOM).id, m.geom(SURFACE_GEOM).id
    f_adr = m.sensor_adr[m.sensor(FORCE_SENSOR).id]
    t_adr = m.sensor_adr[m.sensor(TORQUE_SENSOR).id]
    root_dof = m.jnt_dofadr[m.joint(ROOT_JOINT).id]
    g = np.array(m.opt.gravity)
    f6, acc6 = np.zeros(6), np.zeros(6)
    n_settle, n_window = round(settle_s / m.opt.timestep), round(window_s / m.opt.timestep)
    phases = []
    for phase in ("static", "driving"):
        acc = _Accumulator()
        skip = n_settle if phase == "static" else 0
        prev_v = d.qvel[root_dof : root_dof + 2].copy()
        for k in range(skip + n_window):
            d.ctrl[:], clipped = hold.torque(d, None if phase == "static" else drive_nm)
            mujoco.mj_step(m, d)
            if k < skip:
                continue
            # everything below is of the forward pass of the step just taken (positions before integration)
            acc.steps += 1
            acc.clipped += int(clipped)
            v_xy = d.qvel[root_dof : root_dof + 2]
            acc.max_accel = max(acc.max_accel, float(np.max(np.abs(v_xy - prev_v))) / m.opt.timestep)
            prev_v = v_xy.copy()
            origin = d.site_xpos[site]
            R = d.site_xmat[site].reshape(3, 3)
            f_contact, t_contact = np.zeros(3), np.zeros(3)
            for i in range(d.ncon):
                c = d.contact[i]
                if {int(c.geom[0]), int(c.geom[1])} != {tip_geom, surface}:
                    continue
                mujoco.mj_contactForce(m, d, i, f6)
                # the contact frame's rows are its axes; the force is geom 0's on geom 1
                f = c.frame.reshape(3, 3).T @ f6[:3] * (1.0 if c.geom[1] == tip_geom else -1.0)
                f_contact += f
                t_contact += np.cross(c.pos - origin, f)
                acc.contact += 1
            gravity, inertial = np.zeros(3), np.zeros(3)
            t_gravity, t_inertial = np.zeros(3), np.zeros(3)
            for b in subtree:
                mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_BODY, b, acc6, 0)
                # MuJoCo's body acceleration is at the body's centre of mass and includes -g
                a_true = acc6[3:] + g
                r = d.xipos[b] - origin
                gravity += m.body_mass[b] * g
                inertial -= m.body_mass[b] * a_true
                t_gravity += np.cross(r, m.body_mass[b] * g)
                t_inertial -= np.cross(r, m.body_mass[b] * a_true)
                # rotational inertia's share of the moment: -(I alpha + omega x I omega), about the com
                t_inertial -= _rotational_rate_of_momentum(m, d, b, acc6[:3])
            acc.add(
                contact_force=f_contact,
                wrist_estimate=-(R @ d.sensordata[f_adr : f_adr + 3]),
                gravity_term=gravity,
                inertial_term=inertial,
                contact_torque=t_contact,
                wrist_torque_estimate=-(R @ d.sensordata[t_adr : t_adr + 3]),
                gravity_torque=t_gravity,
                inertial_torque=t_inertial,
            )
        phases.append(acc.phase())
    return WristForceResult(push_n, drive_nm, mass, *phases)


def _in_subtree(m: mujoco.MjModel, b: int, root: int) -> bool:
    while b > 0:
        if b == root:
            return True
        b = int(m.body_parentid[b])
    return root == 0


def _rotational_rate_of_momentum(m: mujoco.MjModel, d: mujoco.MjData, b: int, alpha: np.ndarray) -> np.ndarray:
    """``I alpha + omega x (I omega)`` of body ``b`` about its centre of mass, world axes (N m)."""
    R = d.ximat[b].reshape(3, 3)
    inertia = R @ np.diag(m.body_inertia[b]) @ R.T
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
    omega = vel[:3]
    return inertia @ alpha + np.cross(omega, inertia @ omega)


def format_result(r: WristForceResult) -> str:
    """The experiment's numbers as text, one line per quantity."""
    weight = float(np.linalg.norm(r.static.gravity_term))
    lines = [
        f"tip pressed with {r.push_n:g} N (feed-forward); parts beyond the wrist sensor: "
        f"{r.mass_beyond_sensor_kg:.4f} kg (weight {weight:.4f} N)",
    ]
    for name, p in (("static", r.static), (f"driving ({r.drive_nm:g} N m per wheel)", r.driving)):
        lines += [
            f"{name}: {p.steps} steps, tip in contact in {p.in_contact_steps}, torques clipped in {p.clipped_steps}, "
            f"max platform acceleration {p.max_abs_platform_accel:.3f} m/s^2",
            f"  contact force (N)           {_vec(p.contact_force)}",
            f"  wrist estimate (N)          {_vec(p.wrist_estimate)}",
            f"  difference (N)              {_vec(p.difference)}",
            f"  gravity term m g (N)        {_vec(p.gravity_term)}",
            f"  inertial term -m a (N)      {_vec(p.inertial_term)}",
            f"  unexplained (N)             {_vec(p.residual)}",
            f"  contact torque (N m)        {_vec(p.contact_torque)}",
            f"  wrist torque estimate (N m) {_vec(p.wrist_torque_estimate)}",
            f"  difference (N m)            {_vec(p.wrist_torque_estimate - p.contact_torque)}",
            f"  gravity, inertial (N m)     {_vec(p.gravity_torque)}, {_vec(p.inertial_torque)}",
            f"  unexplained (N m)           {_vec(p.torque_residual)}",
        ]
    return "\n".join(lines)


def _vec(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:+.6f}" for x in v) + "]"


def main(argv: list[str] | None = None) -> int:
    """``python -m mobman_mj.robots.wrist_force [--robot tiago] [--push 10] [--drive 1.5]``: print the numbers."""
    import argparse
    import sys

    from mobman_mj.errors import MobmanError
    from mobman_mj.robots import get

    ap = argparse.ArgumentParser(description="the wrist F/T sensor against the tip's contact force, pressing")
    ap.add_argument("--robot", default="tiago", help="a robot of mobman_mj.robots (default tiago)")
    ap.add_argument("--push", type=float, default=10.0, help="the feed-forward push on the table (N, default 10)")
    ap.add_argument("--drive", type=float, default=1.5, help="wheel torque of the driving phase (N m, default 1.5)")
    args = ap.parse_args(argv)
    try:
        print(format_result(press_on_table(get(args.robot), push_n=args.push, drive_nm=args.drive)))
    except MobmanError as exc:
        print(f"wrist_force: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
