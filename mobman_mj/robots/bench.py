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
    from mobman_mj.constraints import DriveGeometry, PlaneSurface
    from mobman_mj.nominal import NominalModel
    from mobman_mj.plant import Plant
    from mobman_mj.reduction import Reduction

    scene = resources.scene_file("scene_surface.xml")
    plant = Plant.from_mjcf(scene)
    red = Reduction(
        NominalModel.from_mjcf(scene), DriveGeometry.from_model(plant.model), PlaneSurface.from_model(plant.model)
    )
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


def main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    from mobman_mj.errors import MobmanError
    from mobman_mj.robots import get

    ap = argparse.ArgumentParser(description="one mj_step of a real robot against one of the 2-link robot")
    ap.add_argument("--robot", default="tiago", help="a robot of mobman_mj.robots (default tiago)")
    ap.add_argument("--steps", type=int, default=1000, help="mj_step calls per batch (default 1000)")
    ap.add_argument("--batches", type=int, default=9, help="batches of each plant (default 9; the median is given)")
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
