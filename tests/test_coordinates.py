"""The state maps: MuJoCo <-> nominal coordinates <-> Pinocchio's configuration."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from helpers import SURFACE, random_robot_states

from mobman_mj.coordinates import (
    coords_to_mj,
    coords_to_pin,
    heading_from_quat,
    mj_to_coords,
    pin_to_coords,
    pin_velocity_map,
    tilt_from_quat,
)
from mobman_mj.dims import TWO_LINK
from mobman_mj.nominal import NominalModel
from mobman_mj.plant import Measurement, Plant

STATES = random_robot_states(11, 25)


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant.from_mjcf(SURFACE)


def test_set_state_then_measure_round_trip(plant):
    out = Measurement.of(TWO_LINK)
    for q, qd in STATES:
        assert -math.pi < q[2] < math.pi
        plant.set_state(q, qd)
        plant.measure(out)
        assert np.max(np.abs(out.q - q)) <= 1e-12
        assert np.max(np.abs(out.qd - qd)) <= 1e-12
        assert out.tilt <= 1e-12  # level
        # lateral slip of a level platform: the world velocity along the body x axis (cos th, sin th)
        assert out.slip == pytest.approx(math.cos(q[2]) * qd[0] + math.sin(q[2]) * qd[1], abs=1e-12)


def test_mj_to_coords_inverts_coords_to_mj(plant):
    lay, m = plant.layout, plant.model
    qpos, qvel = np.zeros(m.nq), np.zeros(m.nv)
    q_out, qd_out = np.zeros(7), np.zeros(7)
    for q, qd in STATES:
        coords_to_mj(lay, q, qd, qpos, qvel, height_m=1.0)
        mj_to_coords(lay, qpos, qvel, q_out, qd_out)
        assert np.max(np.abs(q_out - q)) <= 1e-12
        assert np.max(np.abs(qd_out - qd)) <= 1e-12
        assert qpos[lay.root_qpos + 2] == 1.0


def test_pin_round_trips():
    for q, qd in STATES:
        q_pin, v_pin = coords_to_pin(q, qd)
        assert q_pin.shape == (8,) and v_pin.shape == (7,)
        assert math.hypot(q_pin[2], q_pin[3]) == pytest.approx(1.0, abs=1e-15)
        q2, qd2 = pin_to_coords(q_pin, v_pin)
        assert np.max(np.abs(q2 - q)) <= 1e-12
        assert np.max(np.abs(qd2 - qd)) <= 1e-12
        q_pin2, v_pin2 = coords_to_pin(q2, qd2)
        assert np.max(np.abs(q_pin2 - q_pin)) <= 1e-12
        assert np.max(np.abs(v_pin2 - v_pin)) <= 1e-12


def test_pin_velocity_is_in_the_platform_frame():
    """v_pin[:2] = R(theta)^T (x', y'): forward motion along (-sin th, cos th) is v_b = (0, speed)."""
    for th in (-3.0, -1.0, 0.0, 0.4, 2.5):
        speed = 1.7
        qd = np.zeros(7)
        qd[0], qd[1] = -speed * math.sin(th), speed * math.cos(th)
        q = np.zeros(7)
        q[2] = th
        _, v_pin = coords_to_pin(q, qd)
        assert v_pin[0] == pytest.approx(0.0, abs=1e-15)
        assert v_pin[1] == pytest.approx(speed, rel=1e-15)


@pytest.mark.parametrize("theta", [-math.pi + 1e-9, -2.0, -0.3, 0.0, 1e-8, 1.2, 3.0, math.pi - 1e-9])
def test_heading_from_quat_of_a_yaw_quaternion(theta):
    quat = np.array([math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2)])
    assert heading_from_quat(quat) == pytest.approx(theta, abs=1e-14)
    assert tilt_from_quat(quat) == pytest.approx(0.0, abs=1e-7)
    # the heading of the platform's forward axis after MuJoCo rotates it
    fwd = np.zeros(3)
    mujoco.mju_rotVecQuat(fwd, np.array([0.0, 1.0, 0.0]), quat)
    assert fwd[0] == pytest.approx(-math.sin(theta), abs=1e-15)
    assert fwd[1] == pytest.approx(math.cos(theta), abs=1e-15)


def test_heading_wraps_and_ignores_tilt():
    # a yaw of 3*pi/2 reads as -pi/2
    th = 1.5 * math.pi
    assert heading_from_quat(np.array([math.cos(th / 2), 0, 0, math.sin(th / 2)])) == pytest.approx(-0.5 * math.pi)
    # yaw 0.7 then a 0.1 rad roll about the body's forward axis: heading unchanged, tilt 0.1
    yaw = np.array([math.cos(0.35), 0.0, 0.0, math.sin(0.35)])
    roll = np.array([math.cos(0.05), 0.0, math.sin(0.05), 0.0])
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, yaw, roll)
    assert heading_from_quat(quat) == pytest.approx(0.7, abs=1e-12)
    assert tilt_from_quat(quat) == pytest.approx(0.1, abs=1e-12)


def test_velocity_map_matches_coords_to_mj(plant):
    lay, m = plant.layout, plant.model
    qpos, qvel = np.zeros(m.nq), np.zeros(m.nv)
    for q, qd in STATES:
        coords_to_mj(lay, q, qd, qpos, qvel, height_m=1.0)
        _, v_pin = coords_to_pin(q, qd)
        assert np.max(np.abs(pin_velocity_map(q[2]) @ v_pin - qvel)) <= 1e-14


def test_pinocchio_platform_pose_matches_mujoco(plant):
    """The planar joint's placement puts the platform where MuJoCo's free joint puts it."""
    nm = NominalModel.from_mjcf(SURFACE)
    fid = nm.model.getFrameId("platform", pin.FrameType.BODY)
    body = plant.layout.root_body
    for q, qd in STATES:
        plant.set_state(q, qd)
        q_pin, _ = coords_to_pin(q, qd)
        pin.framesForwardKinematics(nm.model, nm.data, q_pin)
        oMf = nm.data.oMf[fid]
        assert np.max(np.abs(oMf.translation - plant.data.xpos[body])) <= 1e-12
        assert np.max(np.abs(oMf.rotation - plant.data.xmat[body].reshape(3, 3))) <= 1e-12
