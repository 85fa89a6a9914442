"""The seed's Section IV scenario, as code (the scenarios issue turns it into a file).

``y_d = 1.5 sin t``, ``theta_d = sin t``, ``theta_1d = pi/4 (1 - cos t)``,
``lambda_hd = 10 N``; initial state per note E7 (x = 0, y = 0.4 m,
theta = 0.785 rad, theta_1 = 0.1 rad, theta_2 on the constraint, at rest);
disturbance per E11; 20 s at MuJoCo's dt = 1 ms; the horizontal surface; the
nominal model at 30 % error (inertial scale 0.7).
"""

from __future__ import annotations

from pathlib import Path

import controllers
from mobman_mj.constraints import DriveGeometry, PlaneSurface
from mobman_mj.loop import SEED_DISTURBANCE, Disturbance, Trajectory, initial_state, run
from mobman_mj.nominal import NominalModel
from mobman_mj.plant import Plant
from mobman_mj.reduction import Reduction
from mobman_mj.reference import SEED
from mobman_mj.variation import InertialVariation

MODELS = Path(__file__).resolve().parent.parent / "models"
SURFACE_SCENE = MODELS / "scene_surface.xml"
E7 = {"x": 0.0, "y": 0.4, "theta": 0.785, "theta1": 0.1}
DURATION_S = 20.0
MODEL_SCALE = 0.7


def run_paper(
    controller: str | controllers.Controller,
    *,
    model_scale: float = MODEL_SCALE,
    disturbance: Disturbance | None = SEED_DISTURBANCE,
    duration_s: float = DURATION_S,
    start: dict[str, float] | None = None,
    **controller_kwargs,
) -> tuple[Trajectory, Reduction]:
    """Run one law on the paper scenario; returns the trajectory and the nominal reduction used."""
    plant = Plant.from_mjcf(SURFACE_SCENE)
    nominal = NominalModel.from_mjcf(SURFACE_SCENE, variation=InertialVariation(scale=model_scale))
    red = Reduction(nominal, DriveGeometry.from_model(plant.model), PlaneSurface.from_model(plant.model))
    q0 = initial_state(red, **(start or E7))
    ctrl = controllers.make(controller, **controller_kwargs) if isinstance(controller, str) else controller
    traj = run(
        plant=plant, reduction=red, controller=ctrl, reference=SEED, q0=q0, duration_s=duration_s,
        disturbance=disturbance,
    )  # fmt: skip
    return traj, red
