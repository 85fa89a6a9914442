"""The seed's Section IV scenario for code and tests: ``scenarios/paper.toml`` with a few knobs.

``y_d = 1.5 sin t``, ``theta_d = sin t``, ``theta_1d = pi/4 (1 - cos t)``,
``lambda_hd = 10 N``; initial state per note E7; disturbance per E11; 20 s at
MuJoCo's dt = 1 ms; the horizontal surface; the nominal model at 30 % error
(inertial scale 0.7). The file is the one source of these numbers.
"""

from __future__ import annotations

from mobman_mj import controllers
from mobman_mj import scenario as scn
from mobman_mj.loop import Disturbance, Trajectory, initial_state, run
from mobman_mj.reduction import Reduction

SURFACE_SCENE = scn.SCENES["surface"]


def run_paper(
    controller: str | controllers.Controller,
    *,
    model_scale: float | None = None,
    disturbance: Disturbance | str | None = "scenario",
    duration_s: float | None = None,
    start: dict[str, float] | None = None,
    **controller_kwargs,
) -> tuple[Trajectory, Reduction]:
    """Run one law on the paper scenario; returns the trajectory and the nominal reduction used.

    model_scale: the nominal model's inertial scale (default: the file's 0.7); disturbance: a Disturbance,
    None for none, or "scenario" for the file's (E11); duration_s: default the file's 20 s; start: the
    initial x, y, theta, theta1 (default E7); controller_kwargs: gains by key for ``controllers.make``.
    """
    from mobman_mj.runner import build

    sc = scn.resolve("paper")
    changes = {}
    if model_scale is not None:
        changes["nominal"] = {**scn.to_dict(sc)["nominal"], "scale": model_scale}
    if duration_s is not None:
        changes["duration_s"] = duration_s
        if sc.tail_start_s >= duration_s:
            changes["tail_start_s"] = -1.0
    if changes:
        sc = sc.with_overrides(**changes)
    setup = build(sc)
    q0 = setup.q0 if start is None else initial_state(setup.reduction, **start)
    ctrl = controllers.make(controller, **controller_kwargs) if isinstance(controller, str) else controller
    traj = run(
        plant=setup.plant, reduction=setup.reduction, controller=ctrl, reference=sc.reference.build(), q0=q0,
        duration_s=sc.duration_s, disturbance=sc.disturbance.build() if disturbance == "scenario" else disturbance,
    )  # fmt: skip
    return traj, setup.reduction
