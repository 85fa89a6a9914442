"""What one ``mj_step`` of a real robot costs against one of the testbed's 2-link robot, measured in one run.

Both plants settled in the same kind of state: at rest on their wheels and casters, the tip pressing
about 10 N on the surface, the torques held constant (seven contacts each: two wheels, four casters,
the tip). The 2-link robot: the paper scene at ``q = [0, 0.4, 0.785, 0, 0, 0.1, theta_2]`` with
``theta_2`` on the surface and the reduction's torque for 10 N; the robot: ``wrist_force.PressHold``
after 0.6 s. Each batch restarts from the settled state (``mj_setState``); the batches of the two
alternate, so that a change of the machine's load hits both alike; the figure is the median over
batches of the mean time per step, and the ratio is also given per pair of batches.

    python scripts/bench_robot.py [--robot tiago] [--steps 1000] [--batches 9]
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from mobman_mj import resources
from mobman_mj.robots.description import RobotDescription
from mobman_mj.robots.mujoco_model import build_model
from mobman_mj.robots.wrist_force import PressHold

SETTLE_STEPS = 600


@dataclass(frozen=True)
class StepCost:
    """Median us per ``mj_step`` of each plant, their ratio, the ratio's spread, and the plants' sizes."""

    robot: str
    robot_us: float
    two_link_us: float
    ratio_per_batch: tuple[float, ...]
    robot_size: tuple[int, int, int]  # nv, ncon, nbody
    two_link_size: tuple[int, int, int]

    @property
    def ratio(self) -> float:
        return self.robot_us / self.two_link_us


def _settled_two_link() -> tuple[mujoco.MjModel, mujoco.MjData]:
    from mobman_mj.reduction_checks import seed_scene
    from mobman_mj.robots import SEED_ROBOT, get
    from mobman_mj.robots.pinocchio_model import build_nominal

    scene = resources.scene_file("scene_surface.xml")
    plant, red = seed_scene(scene, build_nominal(get(SEED_ROBOT), scene=scene))
    q = np.array([0.0, 0.4, 0.785, 0.0, 0.0, 0.1, 0.0])
    q[6] = red.solve_dependent(q)
    o = red.evaluate(q, np.zeros(3))
    plant.set_state(q, np.zeros(7))
    plant.apply(o.B1inv @ (o.h1 - o.J1 * 10.0))
    for _ in range(SETTLE_STEPS):
        plant.step()
    return plant.model, plant.data


def _settled_robot(desc: RobotDescription) -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = build_model(desc)
    d = mujoco.MjData(m)
    hold = PressHold(m, desc, 10.0)
    hold.start(d)
    for _ in range(SETTLE_STEPS):
        d.ctrl[:], _clipped = hold.torque(d)
        mujoco.mj_step(m, d)
    return m, d


def step_cost(desc: RobotDescription, *, steps: int = 1000, batches: int = 9) -> StepCost:
    """Time ``steps`` ``mj_step`` calls of each plant, ``batches`` times, alternating (see the module docstring)."""
    plants = {"robot": _settled_robot(desc), "two_link": _settled_two_link()}
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    states, sizes = {}, {}
    for key, (m, d) in plants.items():
        mujoco.mj_forward(m, d)
        states[key] = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, states[key], spec)
        sizes[key] = (int(m.nv), int(d.ncon), int(m.nbody))

    def batch(key: str) -> float:
        m, d = plants[key]
        mujoco.mj_setState(m, d, states[key], spec)
        t0 = time.perf_counter_ns()
        for _ in range(steps):
            mujoco.mj_step(m, d)
        return (time.perf_counter_ns() - t0) / steps / 1e3

    for key in plants:  # warm up
        batch(key)
    times: dict[str, list[float]] = {"robot": [], "two_link": []}
    for _ in range(batches):
        for key in plants:
            times[key].append(batch(key))
    per_batch = tuple(r / t for r, t in zip(times["robot"], times["two_link"], strict=True))
    return StepCost(
        desc.name,
        float(np.median(times["robot"])),
        float(np.median(times["two_link"])),
        per_batch,
        sizes["robot"],
        sizes["two_link"],
    )


def with_arm(desc: RobotDescription, n: int) -> RobotDescription:
    """``desc`` with only its first ``n`` arm joints; the others held at their ``press_configuration`` values."""
    import dataclasses

    held = tuple(zip(desc.arm_joints[n:], desc.press_configuration[n:], strict=True))
    return dataclasses.replace(
        desc, arm_joints=desc.arm_joints[:n], press_configuration=desc.press_configuration[:n],
        held_joints=desc.held_joints + held,
    )  # fmt: skip


def reduction_cost(desc: RobotDescription, ns: tuple[int, ...], *, calls: int = 2000, batches: int = 5) -> dict:
    """us per ``Reduction.evaluate`` of ``desc`` with its first n arm joints (the rest held), for each n of ``ns``,
    at its start on the table with a random zeta'; the median over ``batches`` of ``calls`` calls, the robots'
    batches alternating. Also the part spent in Pinocchio's calls alone (``computeJointJacobians``, ``crba``, the
    Coriolis matrix, gravity, the tip's Jacobian and its time variation, as ``evaluate`` makes them)."""
    import pinocchio as pin

    from mobman_mj.robots.setup import build_robot

    setups = {n: build_robot(with_arm(desc, n)) for n in ns}
    rng = np.random.default_rng(0)
    args = {n: (s.q0, rng.uniform(-0.2, 0.2, s.dims.nz)) for n, s in setups.items()}

    def whole(n: int) -> float:
        red, (q, zd) = setups[n].reduction, args[n]
        t0 = time.perf_counter_ns()
        for _ in range(calls):
            red.evaluate(q, zd)
        return (time.perf_counter_ns() - t0) / calls / 1e3

    def pinocchio_part(n: int) -> float:
        red, (q, _zd) = setups[n].reduction, args[n]
        nom, qp, v = red.nominal, red.pinocchio_configuration(q), red.out.v.copy()
        model, data, fid, world = nom.model, nom.data, nom.tip_frame, pin.LOCAL_WORLD_ALIGNED
        t0 = time.perf_counter_ns()
        for _ in range(calls):
            pin.computeJointJacobians(model, data, qp)
            pin.getFrameJacobian(model, data, fid, world)
            pin.crba(model, data, qp)
            pin.computeCoriolisMatrix(model, data, qp, v)
            pin.computeGeneralizedGravity(model, data, qp)
            pin.getFrameJacobianTimeVariation(model, data, fid, world)
        return (time.perf_counter_ns() - t0) / calls / 1e3

    for n in ns:
        whole(n)
    t: dict[int, list[float]] = {n: [] for n in ns}
    p: dict[int, list[float]] = {n: [] for n in ns}
    for _ in range(batches):
        for n in ns:
            t[n].append(whole(n))
            p[n].append(pinocchio_part(n))
    return {n: (float(np.median(t[n])), float(np.median(p[n])), setups[n].reduction.nominal.model.nv) for n in ns}


def main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    from mobman_mj.errors import MobmanError
    from mobman_mj.robots import get

    ap = argparse.ArgumentParser(description="one mj_step of a real robot against one of the 2-link robot")
    ap.add_argument("--robot", default="tiago", help="a robot of mobman_mj.robots (default tiago)")
    ap.add_argument("--steps", type=int, default=1000, help="mj_step calls per batch (default 1000)")
    ap.add_argument("--batches", type=int, default=9, help="batches of each plant (default 9; the median is given)")
    ap.add_argument(
        "--reduction",
        action="store_true",
        help="also the cost of Reduction.evaluate for 2 to all of the robot's arm joints (the rest held)",
    )
    args = ap.parse_args(argv)
    try:
        if args.steps < 1 or args.batches < 1:
            from mobman_mj.errors import InvalidParameterError

            raise InvalidParameterError("--steps/--batches", (args.steps, args.batches), "must be positive")
        c = step_cost(get(args.robot), steps=args.steps, batches=args.batches)
    except MobmanError as exc:
        print(f"bench_robot: error: {exc}", file=sys.stderr)
        return 2
    (nv_r, ncon_r, nb_r), (nv_t, ncon_t, nb_t) = c.robot_size, c.two_link_size
    print(f"{args.batches} batches x {args.steps} mj_step, alternating; median of the per-step mean:")
    print(f"  {c.robot:<10} {c.robot_us:8.2f} us   (nv {nv_r}, {ncon_r} contacts, {nb_r} bodies)")
    print(f"  {'2-link':<10} {c.two_link_us:8.2f} us   (nv {nv_t}, {ncon_t} contacts, {nb_t} bodies)")
    lo, hi = min(c.ratio_per_batch), max(c.ratio_per_batch)
    paired = float(np.median(c.ratio_per_batch))
    print(f"  ratio {c.robot} / 2-link = {c.ratio:.2f}   (pairs of batches: median {paired:.2f}, {lo:.2f}..{hi:.2f})")
    if args.reduction:
        desc = get(args.robot)
        cost = reduction_cost(desc, tuple(range(2, len(desc.arm_joints) + 1)), batches=args.batches)
        print(f"Reduction.evaluate of {c.robot} with n arm joints (the rest held), median of {args.batches} batches:")
        for n, (us, pin_us, nv) in cost.items():
            rest = us - pin_us
            print(f"  n = {n}  nv = {nv:2d}  {us:7.2f} us  (Pinocchio {pin_us:6.2f} us, the rest {rest:6.2f} us)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
