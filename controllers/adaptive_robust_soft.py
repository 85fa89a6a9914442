"""A law that survives the robustness map: the adaptive robust law (38)-(41) with a soft start, a robust term of
bounded gain, filtered rates, a bounded force loop, the nominal model's scale adapted and traction control.

``adaptive_robust_plus`` (nominal feed-forward Phi^ of (26), delta/omega floors, force-bias compensation, an
integral of e_lambda) with six changes, each chosen by measurement (the numbers below, and the `survival`
sweep's, in the README):

1. **Soft start.** The law tracks an internal reference ``zeta_s = zeta_ref + o(t)`` whose offset ``o`` starts at
   the measured error and fades to zero over ``startup_s``: the quintic Hermite blend
   ``o(t) = H0(s) p0 + T H1(s) v0 + T^2 H2(s) a0``, ``s = (t - t0) / T``, ``T = startup_s``, with
   ``p0 = zeta(t0) - zeta_ref(t0)``, ``v0 = zeta'(t0) - zeta_ref'(t0)``, ``a0 = -zeta_ref''(t0)`` (nz,), so that
   ``o, o', o''`` equal ``p0, v0, a0`` at ``s = 0`` and vanish at ``s = 1`` (``startup_offset``). At the first
   step ``e = e' = r = 0`` and the internal reference's acceleration is zero: the start-up asks for no step in
   torque. The force set-point ramps likewise from the measured force ``lambda(t0)`` (at least
   ``startup_force_fraction`` of ``lambda_ref(t0)``, so that a start out of contact still presses, as on
   `wall`) to ``lambda_ref`` with the quintic smoothstep ``S(s) = 10 s^3 - 15 s^4 + 6 s^5``.
   After ``T`` the law is plus's (with the gains below).
   Why: from E7's state the paper reference asks for ``zeta_r''(0) = K_zeta v0 = 3 m/s^2`` on y; with a nominal
   model 30-40 % heavier than the plant, ``M^_L zeta_r''`` commands 47 N m per wheel at t = 0 (25 N m at scale
   0.7), the wheels lift and the tip loses the surface at t = 0.3 s: the 8 points of `robustness` plus fails.
2. **A robust term of bounded gain.** The boundary layer of estimate i is
   ``delta_i = max(delta(t), N c_i Psi_i^2 / k_max)`` (N = 5 estimates, ``k_max = robust_gain_max``), so that
   each ``c_i w_i = c_i Psi_i^2 / (||r|| Psi_i + delta_i) <= k_max / N`` and the robust term's gain
   ``sum_i c_i w_i`` (the factor of ``-r`` in (38)) never exceeds ``k_max`` (N s/m on y, N m s/rad on the
   angles), whatever the estimates. Plus's gain ``c_i Psi_i / ||r||`` grows as ``r -> 0`` up to
   ``sum_i c_i Psi_i^2 / delta_floor`` (over 1000 N s/m with the estimates it ends the paper run with,
   c = (11.2, 4.6, 3.6, 4.2, 4.2), and Psi_i of order 1-2), which a 30 ms delay or 512-count encoder
   quantisation turns into a limit cycle that bounces the tip off the surface (`fault_delay`,
   `fault_encoder`). The layer does not vanish, so the torque stays continuous.
3. **Filtered rates.** ``zeta'`` enters r, Psi_r and the adaptation through a first-order low-pass of time
   constant ``velocity_filter_s`` (5 ms: about 5 control steps), ``zf_{k+1} = zf_k + dt / (tau + dt)
   (zeta'_k - zf_k)``: differentiated quantised angles otherwise drive the robust term at the plant's rate.

4. **A force loop that survives a lost or slammed contact.** The sensed force enters the force loop (its
   proportional term and its integral, note E5) as ``lambda_c = lambda_s + sat(lambda_h - lambda_s)``, the
   error clipped to ``+-force_error_max lambda_s``; ``K_fi int(e_lambda)`` is clamped to
   ``+-force_integral_max lambda_s`` (anti-windup); and ``lambda_c`` passes a first-order low-pass of time
   constant ``force_filter_s`` (``lf_{k+1} = lf_k + dt / (tau_f + dt) (lambda_c,k - lf_k)``).
   Why: at `fault_step`'s edge the tip meets a 900 N impact for 3 ms; unclipped, the integral takes 1.3 N s
   from it, ``u_b`` falls to about -11 N, the arm pulls the tip 1 cm off the surface and the run aborts (with the
   clip it completes). At `wall_friction`'s start the tip bounces off the wall; each loss adds
   ``K_fi lambda_s dt`` per step to the integral, which then slams the tip into the wall harder each time
   (with the clamp at 1.5 x the set-point it completes, though its force error stays large: the wall's
   friction is outside the model). The low-pass: `noisy`'s 1 N force noise reaches the arm's torque through
   ``K_f``; at 10 ms the force tail RMS there falls from 0.24 to 0.064 N, the variation of theta2's torque
   from 158 to 20 N m/s.

5. **The model's scale, adapted** (what lets the robust term's gain be low). The nominal feed-forward enters
   as ``theta^ Phi^`` (Phi^ of (26)), with ``theta^' = -gamma_theta r^T Phi^`` projected onto
   ``inertia_scale_range`` and ``theta^(0) = inertia_scale_0``. A nominal model whose masses and inertias are all
   off by one factor (the `robustness` and `survival` sweeps' ``nominal.scale``, the paper's 0.7) has
   ``M_L = theta* M^_L``, ``C_L = theta* C^_L``, ``G_L = theta* G^_L`` (the reduction is linear in them), so
   its error is ``(theta* - 1) Phi^`` exactly, a one-parameter regressor (Slotine and Li), ``theta* = 1/scale``.
   Why: with the error left to the robust term, accuracy and delay pull its gain bound apart. Measured on
   `paper` (y tail RMS) and on `paper` at the exact model with a constant 30 ms delay (the `survival` sweep's
   point), before this change: ``robust_gain_max`` = 1000: 0.0045 m, aborts at 4.44 s (theta1's torque
   oscillates between the +-40 N m limits from 2.6 s); 600: 0.0051 m, aborts; 400: 0.0062 m, aborts at 8.7 s;
   300: 0.0075 m; 100: 0.0165 m, completes. No single bound meets both; with theta^ adapted, the bound 100 gives
   0.0013 m on `paper` and completes every 30 ms point.

6. **Traction control** (the one change that reads more than zeta, zeta' and the force: the wheels' measured
   rates, ``ControlInput.q_dot[3:5]``). The slip rate of wheel w, ``s_w = phi_w' - phi_w,roll'`` (rad/s), the
   measured rate less the one the rolling constraint (6) gives the measured zeta' (``Reduced.wheel_rates``),
   passes a first-order low-pass of ``traction_filter_s`` (50 ms); beyond ``traction_deadband`` (0.5 rad/s) the
   filtered ``sf_w`` takes ``traction_gain (|sf_w| - s0) sign(sf_w)`` (50 N m s/rad) off that wheel's torque,
   after (21). Inside the deadband nothing is computed, so a run whose wheels roll keeps its bits.
   Why: on `fault_slippery`'s friction-0.15 patch the floor carries at most 0.15 x 71 N (the driven wheels'
   load) = 10.7 N, 1.07 m/s^2 for the 10 kg robot, where the reference decelerates at up to 1.5 m/s^2; the law,
   seeing the platform lag, raised the wheels' common torque to 55-60 N m, the wheels spun backwards (rim speed
   -7.2 m/s against the platform's -0.6 m/s at 14.5 s), the torque's reaction pitched the chassis off its
   wheels and the tip, 2.4 m out, bounced off the surface until one loss outlasted 50 ms (abort at 14.52 s).
   With traction control the wheels' torque stays near what the grip carries and the run completes. The
   filter and the deadband: with the raw slip rate and a 0.2 rad/s band, `fault_encoder`'s differenced
   512-count encoders (12.3 rad/s a count at 1 ms) drove the term on noise (y tail RMS 0.0061 -> 0.17 m); at
   50 ms and 0.5 rad/s its bits are back. Gains 20-1000 N m s/rad all complete `fault_slippery` (recovery
   3.6-3.8 s), 5 does not; 50 is the best measured on `fault_slippery` and `fault_push`.

Gains (measured on the seed's robot; one set for every scenario on it, and TIAGo's file changes only K_zeta,
K_p, K_i and the metric): K_zeta = 4, K_p = 20, Gamma = 25, ``robust_gain_max`` = 100, ``inertia_adapt_gain``
(gamma_theta) = 0.05 1/J, ``inertia_scale_range`` = [0.25, 4] (the sweeps' scales 0.4-1.4 need theta* in
[0.71, 2.5]), ``velocity_filter_s`` = 0.005 s, ``startup_s`` = 1.5 s, ``force_error_max`` = 1,
``force_integral_max`` = 1.5 (in units of the set-point), ``force_filter_s`` = 0.01 s. gamma_theta (measured at
``robust_gain_max`` = 100, ``startup_s`` = 1): 0.2 aborts the 30 ms point in the start-up (theta^ rises while
the delayed loop lags), 2 aborts `paper` at 0.43 s (theta^ runs to its bound 4 while the start-up's torques
clip); 0.05 takes `paper`'s y from 0.0045 to 0.0013 m.
``startup_s`` = 1.5 (1 before): at nominal scale 1.4 with a 30 ms delay the 1 s blend's start-up torque (29 and
42 N m on the wheels at 0.2 s) loses the tip at 0.3 s; at 1.5 s those points complete. The clamp's 1.5: at 1
`payload` (whose force bias the integral carries) holds its force to 3.2 N tail RMS, at 1.5 to 0.65 N, at 2 to
0.47 N, but `wall_friction` then aborts (at 7.1 s; at 3, at 5.3 s). K_zeta = 4 (3 before): over `robustness`
the tail RMS of y at the light models (scale 0.4, A = 2 N) falls from 0.0109 to 0.0088 m.

**The closed loop's argument** (Theorem 3.3 of the seed, extended; notation of adaptive_robust.py). With the
force loop decoupled by (21) and ``theta^ Phi^`` in the motion law, (16) reads
``M_L r' + C_L r = L^T u_a - theta* Phi^ - mu~``, ``mu~`` the model's error beyond the scale and the
disturbance, ``||mu~|| <= c*^T Psi_r`` (Assumption 3.2, note E2). Take

    V = r^T M_L r / 2 + sum_i (c_i - c*_i)^2 / (2 gamma_i) + (theta^ - theta*)^2 / (2 gamma_theta).

By Property 2.4 (``M_L' - 2 C_L`` skew), (38) and (40) with E3, the scale's term ``r^T (theta^ - theta*) Phi^``
cancelling against ``(theta^ - theta*) theta^' / gamma_theta``:

    V' = -r^T K_p r - r^T mu~ - ||r||^2 sum_i c*_i w_i - sum_i (omega / gamma_i) (c_i - c*_i) c_i
       <= -r^T K_p r + sum_i c*_i delta_i - sum_i (omega / (2 gamma_i)) (c_i - c*_i)^2
          + sum_i omega c*_i^2 / (2 gamma_i)

since ``||r|| Psi_i - ||r||^2 w_i = ||r|| Psi_i delta_i / (||r|| Psi_i + delta_i) <= delta_i``. The projection
only lowers V' (theta* inside the range: where it acts, ``(theta^ - theta*) theta^'`` is at most the
unprojected one). This is the seed's bound with ``delta_i`` in place of its vanishing ``delta``: the floors
(E12) keep ``omega`` and ``delta`` positive, so r and the estimates are uniformly ultimately bounded rather than
convergent (theta^ is bounded by its projection; it has no leakage, and it converges only where Phi^ is
exciting). The gain bound adds ``c*_i N c_i Psi_i^2 / k_max`` to the residual: the set where V' < 0 shrinks as
``k_max`` falls (the accuracy the bound costs, which the scale's adaptation now carries where the error is a
scale), and it stays bounded while Psi_r is (a bounded reference and bounded rates). The soft start changes
only the reference: the argument holds for any reference with bounded ``zeta_s, zeta_s', zeta_s''``, and the
blend is one (``o`` is C^2 and zero after T). With the exact model and no disturbance (c* = 0, theta* = 1) the
bound is the identity ``V(t) - V(0) + int (r^T K_p r + omega sum_i c_i^2 / gamma_i) dt = 0``;
tests/test_soft_law.py checks it along ideal-world runs, to order dt, with theta^ fixed and adapted (from 0.9),
as test_ideal.py checks Theorem 3.1.

**Where the argument stops.** It assumes the measured state is the state. With a measurement delay tau_d or
quantised angles (and the rate filter, a lag of its own) V' picks up ``r^T (K_p + sum c_i w_i) (r - r_measured)``
(and the adaptation laws integrate the delayed r), which no Lyapunov bound here covers; what the law offers
there is the bounded loop gain (``K_p + k_max``), the filter and an adaptation that carries the model's error
instead of high gain, and what holds is measured (`fault_delay`, `fault_encoder`, the `survival` sweep: every
point completes with a constant 30 ms delay, tracking y to about 0.04 m there), not proved. Nor does it cover a
lost contact (the reduction assumes the constraint), nor the force loop (decoupled by (21), it is a saturated,
filtered PI on the force error, outside V): the clip and the clamp bound what an impact or a loss can do to
``u_b`` (``|u_b - lambda_s - bias| <= (K_f force_error_max + force_integral_max) lambda_s``), which is measured
(`fault_step`, `fault_gap`, `wall_friction`), not proved. Nor does it cover the wheels leaving the rolling
constraint (the reduction assumes it): traction control acts only there (``|sf_w| > s0``, which the rolling
wheels never reach), so the argument above is untouched where it applies, and where the wheels slip what holds
is measured (`fault_slippery` completes; the patch's grip cannot carry the reference's deceleration, so the
error grows while the wheels are on it: recovery is bounded below by the wheels leaving the patch).

Each claim's test, in tests/test_soft_law.py: the soft start's first step (e = e' = r = 0, e_lambda = 0) and
its end (the signals are plus's), the blend's end conditions, the gain bound ``sum_i c_i w_i <= k_max``, the
Lyapunov identity (with and without the soft start, with theta^ adapted), the force error's band (a spike acts
as the band's edge), the force integral's clamp, and traction control (nothing while the wheels roll, bit for
bit; beyond the deadband the excess slip times the gain off the wheels' torques); in tests/test_reduction.py,
``Reduced.wheel_rates`` against the rolling constraint.

Compiled; its plain NumPy reference is ``tests/reference_laws.py`` (``RefAdaptiveRobustSoft``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from mobman_mj.controllers.adaptive_robust import (
    PF_FF,
    PF_GAMMA,
    PF_METRIC,
    AdaptiveRobust,
    k_robust_direction,
)
from mobman_mj.controllers.adaptive_robust_plus import AdaptiveRobustPlusGains
from mobman_mj.controllers.base import (
    N_ESTIMATES,
    PF_COMP,
    PF_KFI,
    SF_CHAT,
    SF_INT_EL,
    SF_PHI,
    SF_PSI,
    SF_R,
    SF_REP_C,
    SF_REP_DELTA,
    SF_REP_LTUA,
    SF_TAU,
    SF_TMP_XI,
    SF_TMP_Z,
    SF_W,
    ControlInput,
    k_feedback,
    k_finish,
    k_force_feedback,
    k_force_feedforward,
    k_phi_m,
    k_psi_r,
    k_signals,
)
from mobman_mj.controllers.gains import gain
from mobman_mj.dims import TWO_LINK, Dims
from mobman_mj.fixed_order import dot
from mobman_mj.layout import offsets
from mobman_mj.reduction import R_wheel_rates, field_vec


@dataclass(frozen=True)
class AdaptiveRobustSoftGains(AdaptiveRobustPlusGains):
    K_zeta: float | tuple[float, ...] = gain(4.0, per_coordinate=True, unit="1/s", minimum=0.0, strict=True,
                                             doc="zeta_r' = zeta_s' - K_zeta e")  # fmt: skip
    startup_s: float = gain(1.5, unit="s", minimum=0.0, doc="the soft start: the internal reference and the force "
                            "set-point blend from the measured state into the reference over this time "
                            "(0: off)")  # fmt: skip
    robust_gain_max: float = gain(100.0, unit="N s/m, N m s/rad", minimum=0.0, strict=True,
                                  doc="bound on the robust term's gain sum_i c_i w_i (per-estimate boundary "
                                  "layers delta_i = max(delta, 5 c_i Psi_i^2 / robust_gain_max))")  # fmt: skip
    startup_force_fraction: float = gain(0.25, unit="1", minimum=0.0, maximum=1.0,
                                         doc="the force set-point's ramp starts at max(lambda(t0), this x "
                                         "lambda_ref(t0)): a start out of contact still presses")  # fmt: skip
    force_error_max: float = gain(1.0, unit="1", minimum=0.0,
                                  doc="the force error the force loop acts on and integrates is clipped to "
                                  "+-(this x the set-point): an impact's spike does not wind the integral up into "
                                  "pulling the tip off (0: off)")  # fmt: skip
    force_filter_s: float = gain(0.01, unit="s", minimum=0.0, doc="time constant of the first-order low-pass on "
                                 "the clipped sensed force the force loop acts on (0: off)")  # fmt: skip
    force_integral_max: float = gain(1.5, unit="1", minimum=0.0,
                                     doc="anti-windup: the force loop's integral term K_fi int(e_lambda) is "
                                     "clamped to +-(this x the set-point) (0: off)")  # fmt: skip
    inertia_adapt_gain: float = gain(0.05, unit="1/J (theta^' in 1/s per W of r^T Phi^)", minimum=0.0,
                                     doc="adaptation gain of the model's scale theta^ on Phi^: theta^' = -this x "
                                     "r^T Phi^ (0: off, theta^ = 1)")  # fmt: skip
    inertia_scale_0: float = gain(1.0, unit="1", minimum=0.0, strict=True,
                                  doc="theta^ at the first step (1: the nominal model as it is)")  # fmt: skip
    inertia_scale_range: tuple[float, ...] = gain((0.25, 4.0), length=2, unit="1", minimum=0.0, strict=True,
                                                  doc="theta^ is projected onto [min, max]")  # fmt: skip
    velocity_filter_s: float = gain(0.005, unit="s", minimum=0.0, doc="time constant of the first-order low-pass "
                                    "on zeta' in r, Psi_r and the adaptation (0: off)")  # fmt: skip
    traction_gain: float = gain(50.0, unit="N m s/rad", minimum=0.0,
                                doc="traction control: a wheel whose filtered slip rate (its measured rate less "
                                "the rate the rolling constraint gives the platform's, red.wheel_rates) exceeds "
                                "traction_deadband has its torque reduced by this x the excess (0: off)")  # fmt: skip
    traction_deadband: float = gain(0.5, unit="rad/s", minimum=0.0,
                                    doc="the filtered slip rate below which traction control does nothing "
                                    "(above the ripple that differenced 512-count encoders leave after the "
                                    "filter)")  # fmt: skip
    traction_filter_s: float = gain(0.05, unit="s", minimum=0.0, doc="time constant of the first-order low-pass on "
                                    "the wheels' slip rates (0: off)")  # fmt: skip


def own_fields(dims: Dims) -> tuple[tuple[str, int], ...]:
    """The law's own state (name, length) for a robot of ``dims``: the soft start's p0, v0, a0 (nz each), the
    filtered rates zf (nz,), the internal reference zeta_s, zeta_s', zeta_s'' (nz each), lambda(t0), the filtered
    force, t0, whether the start was taken (1.0 once the first step ran), theta^ and the wheels' filtered slip
    rates (2,) (rad/s)."""
    nz = dims.nz
    return (("p0", nz), ("v0", nz), ("a0", nz), ("zf", nz), ("zs", nz), ("zs1", nz), ("zs2", nz), ("lam0", 1),
            ("lamf", 1), ("t0", 1), ("started", 1), ("theta_hat", 1), ("slip_f", 2))  # fmt: skip


OWN_NAMES = tuple(name for name, _ in own_fields(TWO_LINK))
OF_P0, OF_V0, OF_A0, OF_ZF, OF_ZS, OF_ZS1, OF_ZS2, OF_LAM0, OF_T0, OF_STARTED = (
    OWN_NAMES.index(n) for n in ("p0", "v0", "a0", "zf", "zs", "zs1", "zs2", "lam0", "t0", "started")
)
OF_LAMF, OF_TH, OF_SLIP = OWN_NAMES.index("lamf"), OWN_NAMES.index("theta_hat"), OWN_NAMES.index("slip_f")


@numba.njit(cache=True)
def startup_offset(s):
    """The quintic Hermite basis at ``s`` in [0, 1): (H0, H0', H0'', H1, H1', H1'', H2, H2', H2'') (derivatives
    in s), with H0 = 1, H1' = 1, H2'' = 1 and every other value and derivative 0 at s = 0, all zero at s = 1."""
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    return (1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5, -30.0 * s2 + 60.0 * s3 - 30.0 * s4,
            -60.0 * s + 180.0 * s2 - 120.0 * s3,
            s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5, 1.0 - 18.0 * s2 + 32.0 * s3 - 15.0 * s4,
            -36.0 * s + 96.0 * s2 - 60.0 * s3,
            0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5, s - 4.5 * s2 + 6.0 * s3 - 2.5 * s4,
            1.0 - 9.0 * s + 18.0 * s2 - 10.0 * s3)  # fmt: skip


@numba.njit(cache=True)
def smoothstep(s):
    """S(s) = 10 s^3 - 15 s^4 + 6 s^5 on [0, 1] (S(0) = 0, S(1) = 1, S' = S'' = 0 at both ends)."""
    s3 = s * s * s
    return s3 * (10.0 - 15.0 * s + 6.0 * s * s)


class AdaptiveRobustSoft(AdaptiveRobust):
    name = "adaptive_robust_soft"
    summary = "adaptive robust plus with a soft start, a robust term of bounded gain and filtered rates"
    Gains = AdaptiveRobustSoftGains
    param_names = (
        "gamma",
        "feedforward",
        "inertia_metric",
        "startup_s",
        "robust_gain_max",
        "velocity_filter_s",
        "startup_force_fraction",
        "force_error_max",
        "force_filter_s",
        "force_integral_max",
        "inertia_adapt_gain",
        "inertia_scale_0",
        "inertia_scale_range",
        "traction_gain",
        "traction_deadband",
        "traction_filter_s",
    )

    def __init__(self, gains=None, **overrides):
        super().__init__(gains, **overrides)
        lay, size = offsets(own_fields(self.dims))
        self._own = np.zeros(size)
        self._oix = np.array([lay[n] for n in OWN_NAMES], dtype=np.int64)

    def reset(self) -> None:
        super().reset()
        self._own[:] = 0.0

    @property
    def theta_hat(self) -> float:
        """The adapted scale of the nominal feed-forward Phi^ (1), as the next step will use it (``inertia_scale_0``
        until the first step)."""
        if self._own[self._oix[OF_STARTED]] == 0.0:
            return float(self.gains.inertia_scale_0)
        return float(self._own[self._oix[OF_TH]])

    def kernel_step(self, inp: ControlInput) -> None:
        t, red = inp.t, inp.red
        _step(inp.dt, t, inp.lambda_h, inp.lambda_ref, inp.zeta, inp.zeta_dot, inp.zeta_ref, inp.zeta_ref_dot,
              inp.zeta_ref_ddot, inp.q_dot, red.w, red.o, self._p, self._s, self._ix, self._own, self._oix,
              self.delta(t), self.omega(t))  # fmt: skip


PF_TS = AdaptiveRobustSoft.param_index("startup_s")
PF_KMAX = AdaptiveRobustSoft.param_index("robust_gain_max")
PF_VF = AdaptiveRobustSoft.param_index("velocity_filter_s")
PF_FF0 = AdaptiveRobustSoft.param_index("startup_force_fraction")
PF_EMAX = AdaptiveRobustSoft.param_index("force_error_max")
PF_FFL = AdaptiveRobustSoft.param_index("force_filter_s")
PF_IMAX = AdaptiveRobustSoft.param_index("force_integral_max")
PF_GTH = AdaptiveRobustSoft.param_index("inertia_adapt_gain")
PF_THR = AdaptiveRobustSoft.param_index("inertia_scale_range")
PF_TH0 = AdaptiveRobustSoft.param_index("inertia_scale_0")
PF_KTR = AdaptiveRobustSoft.param_index("traction_gain")
PF_STR = AdaptiveRobustSoft.param_index("traction_deadband")
PF_TTR = AdaptiveRobustSoft.param_index("traction_filter_s")
# the inherited parameters sit at the same indices as in adaptive_robust (its param_names come first)
assert (PF_GAMMA, PF_FF, PF_METRIC) == tuple(AdaptiveRobustSoft.param_index(n)
                                             for n in ("gamma", "feedforward", "inertia_metric"))  # fmt: skip


@numba.njit(cache=True)
def k_robust_adapt_scaled(dt, lam, lam_ref, zeta_ref_acc, redw, ro, p, s, ix, w, Mr, nr, delta, omega, own, oth):
    """adaptive_robust's k_robust_and_adapt with the nominal feed-forward scaled by the adapted theta^
    (own[oth]): L^T u_a = feedback - Mr (c^T w) + theta^ Phi^; theta^' = -gain r^T Phi^, projected on its range."""
    nz = Mr.shape[0]
    c = field_vec(s, ix, SF_CHAT, N_ESTIMATES)
    cw = dot(c, w)
    LTua = field_vec(s, ix, SF_REP_LTUA, nz)
    for i in range(nz):
        LTua[i] = k_feedback(p, s, ix, i) - Mr[i] * cw
    th = own[oth]
    rphi = 0.0
    if p[ix[PF_FF]] != 0.0:
        phi = field_vec(s, ix, SF_PHI, nz)
        k_phi_m(redw, ro, s, ix, phi)
        for i in range(nz):
            LTua[i] += th * phi[i]
        rphi = dot(field_vec(s, ix, SF_R, nz), phi)
    ub = k_force_feedback(lam, lam_ref, redw, ro, p, s, ix, LTua, field_vec(s, ix, SF_TMP_XI, nz + 1))
    if p[ix[PF_COMP]] == 0.0:
        ub += k_force_feedforward(redw, ro, zeta_ref_acc, c[0], delta, field_vec(s, ix, SF_TMP_Z, nz))
    rc = field_vec(s, ix, SF_REP_C, N_ESTIMATES)
    for i in range(N_ESTIMATES):
        rc[i] = c[i]
    s[ix[SF_REP_DELTA]] = delta
    nr2 = nr * nr
    den = 1.0 + dt * omega
    og = ix[PF_GAMMA]
    for i in range(N_ESTIMATES):
        c[i] = (c[i] + dt * p[og + i] * w[i] * nr2) / den
    gth = p[ix[PF_GTH]]
    if gth > 0.0:
        othr = ix[PF_THR]
        own[oth] = min(max(th - dt * gth * rphi, p[othr]), p[othr + 1])
    k_finish(dt, lam, lam_ref, redw, ro, s, ix, ub, nz)


@numba.njit(cache=True)
def k_traction(dt, first, qd, redw, ro, p, s, ix, sf):
    """Traction control on the wheels' torques tau[0:2] (N m) in the state. The slip rate of wheel w,
    ``s_w = phi_w' - phi_w,roll'`` (rad/s; phi_R', phi_L' the measured rates qd[3], qd[4]; phi_roll' the rates the
    rolling constraint (6) gives zeta', ``Reduced.wheel_rates``), passes a first-order low-pass into ``sf`` (2,)
    (from the first step's value); beyond the deadband ``s0`` the filtered ``sf_w`` takes
    ``k_tr (|sf_w| - s0) sign(sf_w)`` off the wheel's torque, continuous at the edge; inside it the torques keep
    their bits."""
    wr = field_vec(redw, ro, R_wheel_rates, 2)
    tf = p[ix[PF_TTR]]
    a = dt / (tf + dt) if tf > 0.0 else 1.0
    for i in range(2):
        slip = qd[3 + i] - wr[i]
        sf[i] = slip if first else sf[i] + a * (slip - sf[i])
    ktr = p[ix[PF_KTR]]
    if ktr <= 0.0:
        return
    s0 = p[ix[PF_STR]]
    otau = ix[SF_TAU]
    for i in range(2):
        if sf[i] > s0:
            s[otau + i] -= ktr * (sf[i] - s0)
        elif sf[i] < -s0:
            s[otau + i] -= ktr * (sf[i] + s0)


@numba.njit(cache=True)
def _step(dt, t, lam, lamd, zeta, zetad, zd, zd1, zd2, qd, redw, ro, p, s, ix, own, oix, delta, omega):
    nz = zeta.shape[0]
    op0, ov0, oa0, ozf = oix[OF_P0], oix[OF_V0], oix[OF_A0], oix[OF_ZF]
    ozs, ozs1, ozs2 = oix[OF_ZS], oix[OF_ZS1], oix[OF_ZS2]
    first = own[oix[OF_STARTED]] == 0.0
    if first:  # the first step: the soft start's state (p0, v0, a0, lambda(t0), t0)
        for i in range(nz):
            own[op0 + i] = zeta[i] - zd[i]
            own[ov0 + i] = zetad[i] - zd1[i]
            own[oa0 + i] = -zd2[i]
            own[ozf + i] = zetad[i]
        own[oix[OF_LAM0]] = max(lam, p[ix[PF_FF0]] * lamd)
        own[oix[OF_T0]] = t
        own[oix[OF_STARTED]] = 1.0
        own[oix[OF_TH]] = p[ix[PF_TH0]]
    # the rates' low-pass
    tv = p[ix[PF_VF]]
    if tv > 0.0:
        a = dt / (tv + dt)
        for i in range(nz):
            own[ozf + i] = own[ozf + i] + a * (zetad[i] - own[ozf + i])
    else:
        for i in range(nz):
            own[ozf + i] = zetad[i]
    # the internal reference zeta_s = zeta_ref + o(t) and the force set-point
    T = p[ix[PF_TS]]
    sg = (t - own[oix[OF_T0]]) / T if T > 0.0 else 1.0
    if sg < 1.0:
        h0, h0d, h0dd, h1, h1d, h1dd, h2, h2d, h2dd = startup_offset(sg)
        for i in range(nz):
            p0, v0, a0 = own[op0 + i], own[ov0 + i], own[oa0 + i]
            own[ozs + i] = zd[i] + (h0 * p0 + T * h1 * v0 + T * T * h2 * a0)
            own[ozs1 + i] = zd1[i] + (h0d * p0 / T + h1d * v0 + T * h2d * a0)
            own[ozs2 + i] = zd2[i] + (h0dd * p0 / (T * T) + h1dd * v0 / T + h2dd * a0)
        lam0 = own[oix[OF_LAM0]]
        lams = lam0 + (lamd - lam0) * smoothstep(sg)
    else:
        for i in range(nz):
            own[ozs + i] = zd[i]
            own[ozs1 + i] = zd1[i]
            own[ozs2 + i] = zd2[i]
        lams = lamd
    zf = own[ozf : ozf + nz]
    zs2 = own[ozs2 : ozs2 + nz]
    k_signals(zeta, zf, own[ozs : ozs + nz], own[ozs1 : ozs1 + nz], zs2, redw, ro, p, s, ix)
    k_psi_r(s, ix, zf)
    psi = field_vec(s, ix, SF_PSI, N_ESTIMATES)
    w = field_vec(s, ix, SF_W, N_ESTIMATES)
    r = field_vec(s, ix, SF_R, nz)
    c = field_vec(s, ix, SF_CHAT, N_ESTIMATES)
    Mr, nr = k_robust_direction(redw, ro, p, s, ix, r)  # M^_L r and ||r||_M with inertia_metric, else r, ||r||
    # w_i = Psi_i^2 / (||r|| Psi_i + delta_i), delta_i = max(delta, N c_i Psi_i^2 / k_max)
    kmax = p[ix[PF_KMAX]]
    for i in range(N_ESTIMATES):
        pp = psi[i] * psi[i]
        w[i] = pp / (nr * psi[i] + max(delta, N_ESTIMATES * c[i] * pp / kmax))
    # the force error the loop sees, clipped to +-force_error_max x the set-point
    emax = p[ix[PF_EMAX]] * lams
    lamc = lam
    if emax > 0.0:
        if lam - lams > emax:
            lamc = lams + emax
        elif lam - lams < -emax:
            lamc = lams - emax
    # the force's low-pass (from the first step's clipped force)
    tf = p[ix[PF_FFL]]
    olf = oix[OF_LAMF]
    if first or tf <= 0.0:
        own[olf] = lamc
    else:
        own[olf] = own[olf] + dt / (tf + dt) * (lamc - own[olf])
    lamc = own[olf]
    oint = ix[SF_INT_EL]
    k_robust_adapt_scaled(dt, lamc, lams, zs2, redw, ro, p, s, ix, w, Mr, nr, delta, omega, own, oix[OF_TH])
    imax = p[ix[PF_IMAX]] * lams
    kfi = p[ix[PF_KFI]]
    if imax > 0.0 and kfi > 0.0:
        if kfi * s[oint] > imax:
            s[oint] = imax / kfi
        elif kfi * s[oint] < -imax:
            s[oint] = -imax / kfi
    osl = oix[OF_SLIP]
    k_traction(dt, first, qd, redw, ro, p, s, ix, own[osl : osl + 2])
