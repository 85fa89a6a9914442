"""The environment's reward: what a step gets, and the default (minus the weighted squared errors and torque rate).

A reward is any callable ``reward(step: RewardInput) -> float``; the default is ``default_reward``::

    r_k = -T (W_E sum_i e_i^2 + W_LAMBDA e_lambda^2 + W_RATE sum_j ((tau_j - tau_prev_j) / T)^2)
          - W_ABORT t_left        (on the step where the run aborts; t_left the episode's seconds left)

with T the environment's step (``control_period_s``), e the tracking error zeta - zeta_ref (nz,) (m, rad) and
e_lambda = lambda_h - lambda_ref (N) at the step's last plant step, tau the command (law plus residual, ntau,
N m) at that step and tau_prev the one a step before (the first step: the first command itself, no rate). The
factor T makes an episode's return an integral over simulated time, the same for any ``control_period_s``. Every
term is a cost, so without the abort term an episode that aborts early would cost less than one that runs on: the
abort term charges the time it did not run at W_ABORT per second, above what a law that runs costs (the seed's
chattering ``adaptive_robust`` on ``wall_friction`` costs about 19 per second over its first 4 s,
17.7 of them its tracking and force errors).

========== ========= ================================= ==========================================================
weight     default   unit                              meaning
========== ========= ================================= ==========================================================
W_E        100.0     1/(m^2 s) travel, 1/(rad^2 s)     1 cm (or 10 mrad) of error held for 1 s costs 0.01
W_LAMBDA   0.01      1/(N^2 s)                         1 N of force error held for 1 s costs 0.01
W_RATE     1e-6      s/(N m)^2                         a torque rate of 100 N m/s held for 1 s costs 0.01
W_ABORT    100.0     1/s                               an abort 1 s before the end costs 100
========== ========= ================================= ==========================================================

The sums run in index order in plain Python floats (the order ``fixed_order.dot`` has): the same reward on every
CPU.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

__all__ = ["WEIGHTS", "W_ABORT", "W_E", "W_LAMBDA", "W_RATE", "RewardInput", "default_reward"]

W_E = 100.0  # 1/(m^2 s) on the travel coordinate, 1/(rad^2 s) on the angles
W_LAMBDA = 0.01  # 1/(N^2 s)
W_RATE = 1e-6  # s/(N m)^2
W_ABORT = 100.0  # 1/s of the episode left when the run aborts
#: name -> (value, unit) of the default reward's weights (``spec_table`` prints them)
WEIGHTS = {
    "W_E": (W_E, "1/(m^2 s) travel, 1/(rad^2 s) angles"),
    "W_LAMBDA": (W_LAMBDA, "1/(N^2 s)"),
    "W_RATE": (W_RATE, "s/(N m)^2"),
    "W_ABORT": (W_ABORT, "1/s of the episode left at an abort"),
}


class RewardInput(NamedTuple):
    """What a reward sees after a step. obs: the step's observation (``fields.FIELDS``); action (ntau,): the
    action as given (the residual is it clipped to [-1, 1]); tau_cmd (ntau,) N m: the command at the step's last
    plant step (the law's plus the residual); tau_cmd_prev (ntau,) N m: a step before (at the first step:
    tau_cmd); period_s: the step T (s); status: the loop's ("running", "completed", "aborted"); remaining_s: the
    episode's simulated seconds left after this step (s); t: the time of the step's last plant step (s)."""

    obs: Mapping[str, np.ndarray]
    action: np.ndarray
    tau_cmd: np.ndarray
    tau_cmd_prev: np.ndarray
    period_s: float
    status: str
    remaining_s: float
    t: float


def default_reward(step: RewardInput) -> float:
    """-T (W_E |e|^2 + W_LAMBDA e_lambda^2 + W_RATE |(tau - tau_prev) / T|^2) - W_ABORT t_left at an abort
    (module docstring)."""
    T = step.period_s
    se = 0.0
    for x in step.obs["e"].tolist():
        se += x * x
    el = float(step.obs["e_lambda"][0])
    sr = 0.0
    for a, b in zip(step.tau_cmd.tolist(), step.tau_cmd_prev.tolist(), strict=True):
        d = (a - b) / T
        sr += d * d
    abort = W_ABORT * step.remaining_s if step.status == "aborted" else 0.0
    return -T * (W_E * se + W_LAMBDA * el * el + W_RATE * sr) - abort
