"""``MobmanEnv``: a scenario as a Gymnasium environment, the seed's law (or none) underneath the action.

One environment step is ``control_period_s`` of simulated time: ``control_period_s / dt`` plant steps of the
closed loop (``stepper.ClosedLoop.step(n, residual)``), the law running at its own rate underneath (every
``decimation`` plant steps, as in ``mobman run``). The action a (ntau,) in [-1, 1] becomes the residual torque

    tau_res_j = a_j * residual_scale * tau_limit_j        (N m; tau_limit_j = max(|tau_min_j|, |tau_max_j|))

held over the step and added to the law's torque (eq. (21)'s tau, before the actuator faults and the clipping
to the actuators' ranges); with ``law=None`` it is the whole command. Episodes are the loop's runs:
``terminated`` when a run aborts (a guard, contact lost, divergence, the law failing; ``info["reason"]``),
``truncated`` when it reaches ``duration_s``; the final step's ``info["metrics"]`` is the run's metrics.json
document (``runner.metrics_document``).

``reset(seed=N)`` runs the episode with sensor-noise seed N (as ``mobman run --seed N``) and seeds the
environment's generator, from which the randomised keys (``randomize``) are drawn, then the next episodes'
seeds; a reset without a seed continues from that generator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces

from mobman_mj import limits, overrides
from mobman_mj import scenario as scn
from mobman_mj.errors import InvalidParameterError, UnknownNameError
from mobman_mj.gym.episode import Episode
from mobman_mj.gym.fields import observation, sizes, spec_rows
from mobman_mj.gym.reward import WEIGHTS, RewardInput, default_reward
from mobman_mj.plant_interface import ENGINES
from mobman_mj.scenario import Scenario
from mobman_mj.sweep.reuse import BuildCache
from mobman_mj.sweep.spec import Distribution, distribution

__all__ = ["DEFAULT_PERIOD_S", "OPTIONS", "MobmanEnv"]

#: the environment's step when not given (s)
DEFAULT_PERIOD_S = 0.01
#: the residual's scale when not given: a fraction of each actuator's limit (law given; direct torque: 1)
DEFAULT_RESIDUAL_SCALE = 0.1
_LAW_DEFAULT = "the scenario's first controller"

#: option -> what it means (``make``'s and ``MobmanEnv``'s keyword arguments; anything else is refused by name)
OPTIONS = {
    "law": "the base law: a name, module:Name, file.py:Name, or None for direct torque (default: the scenario's "
    "first controller)",
    "residual": "whether the action is added to the law's torque (default: True with a law; False, the action the "
    "whole torque, with law=None)",
    "residual_scale": "the fraction of each actuator's torque limit an action of 1 means (default 0.1 with a law, "
    "1.0 without)",
    "control_period_s": f"the environment's step (s), a whole multiple of the plant's timestep (default "
    f"{DEFAULT_PERIOD_S:g})",
    "duration_s": "an episode's simulated seconds (default: the scenario's; a tail window starting later falls back "
    "to the last half)",
    "plant": "the engine: mujoco or ideal (default: the scenario's)",
    "reward": "a callable reward(RewardInput) -> float (default: reward.default_reward)",
    "record_dir": "write each episode's usual outputs (metrics.json, scenario.toml, recording.rrd, figures) under "
    "record_dir/episode-NNNN (default: none)",
    "randomize": "{dotted scenario key: distribution} drawn at each reset, as a sweep's [random] "
    "({'nominal.scale': {'uniform': [0.8, 1.2]}})",
}
#: scenario keys the environment decides itself (``randomize`` may not draw them)
_RESERVED = {"seed": "reset(seed=...)", "plant.engine": "the plant option", "duration_s": "the duration_s option",
             "controllers": "the law option", "name": "(the scenario's name)"}  # fmt: skip


def check_options(options: Mapping[str, Any]) -> None:
    """Refuse an option this environment does not have, naming it."""
    for k in options:
        if k not in OPTIONS:
            valid = ", ".join(OPTIONS)
            raise InvalidParameterError(str(k), options[k], f"unknown option of mobman_mj.gym; valid: {valid}")


class MobmanEnv(gymnasium.Env):
    """A scenario (a shipped name or a file) as an environment; the options are ``OPTIONS``'. See the module
    docstring; the observation's fields and units are ``fields.FIELDS`` (``spec_table()`` prints them for this
    robot)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, scenario: str | Path | Scenario, render_mode: str | None = None, **options: Any):
        check_options(options)
        if render_mode is not None:
            raise InvalidParameterError("render_mode", render_mode, "this environment does not render (record_dir "
                                        "writes a Rerun recording of each episode)")  # fmt: skip
        self.render_mode = None
        base = scenario if isinstance(scenario, Scenario) else scn.resolve(scenario)
        law = options.get("law", _LAW_DEFAULT)
        law = base.controllers[0] if law == _LAW_DEFAULT else law
        if law is not None:
            if not isinstance(law, str):
                raise InvalidParameterError("law", law, "must be a law's name, module:Name, file.py:Name, or None")
            scn.law_of(base, law)  # resolves (a bad name fails here)
            scn.check_gains_used(base, [law])
        residual = options.get("residual", law is not None)
        if not isinstance(residual, bool):
            raise InvalidParameterError("residual", residual, "must be True or False")
        if residual and law is None:
            raise InvalidParameterError("residual", residual, "needs a law: with law=None the action is the torque")
        if not residual and law is not None:
            raise InvalidParameterError("residual", residual, f"with a law ({law}) the action is added to its torque: "
                                        "residual=False needs law=None (direct torque)")  # fmt: skip
        scale = options.get("residual_scale", DEFAULT_RESIDUAL_SCALE if residual else 1.0)
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not (math.isfinite(scale) and scale > 0):
            raise InvalidParameterError("residual_scale", scale, "must be a finite fraction > 0 of each actuator's "
                                        "torque limit")  # fmt: skip
        plant = options.get("plant", base.plant.engine)
        if plant not in ENGINES:
            raise UnknownNameError("plant", plant, ENGINES)
        if plant != base.plant.engine:
            base = base.with_overrides(plant={**scn.to_dict(base)["plant"], "engine": plant})
        duration = options.get("duration_s")
        self._shortened = duration is not None
        if duration is not None:
            if (
                isinstance(duration, bool)
                or not isinstance(duration, (int, float))
                or not (math.isfinite(duration) and duration > 0)
            ):
                raise InvalidParameterError("duration_s", duration, "must be a finite number of seconds > 0")
            tail = {} if base.tail_start_s < duration else {"tail_start_s": -1.0}
            base = base.with_overrides(duration_s=float(duration), **tail)
        reward = options.get("reward", default_reward)
        if not callable(reward):
            raise InvalidParameterError("reward", reward, "must be a callable reward(RewardInput) -> float")
        record = options.get("record_dir")
        self._randomize = self._distributions(options.get("randomize") or {}, base)
        self.base, self.law, self.residual, self.residual_scale = base, law, residual, float(scale)
        self._reward: Callable[[RewardInput], float] = reward
        self.record_dir = None if record is None else Path(record)
        self._episodes = 0
        self._cache = BuildCache(size=2)
        # the first episode's build: sizes, limits and the timestep (and every input checked before any reset)
        probe = self.new_episode(base, base.seed, out_dir=None)
        plant_ = probe.setup.plant
        self.dims = probe.setup.reduction.dims
        self.dt = float(plant_.timestep)
        try:
            self.substeps = self._substeps(options.get("control_period_s", DEFAULT_PERIOD_S), self.dt)
        finally:
            probe.close()
        self.control_period_s = float(options.get("control_period_s", DEFAULT_PERIOD_S))
        lim = np.maximum(np.abs(plant_.tau_min), np.abs(plant_.tau_max))
        if not np.all(np.isfinite(lim)):
            bad = [n for n, v in zip(self.dims.tau_names, lim, strict=True) if not math.isfinite(v)]
            raise InvalidParameterError("residual_scale", scale, f"needs finite torque limits; {', '.join(bad)} "
                                        "has none (its actuator's ctrlrange)")  # fmt: skip
        self.tau_limit = lim.astype(float)
        self._res_gain = self.residual_scale * self.tau_limit  # N m per unit of action (ntau,)
        self._ep: Episode | None = None
        ntau = self.dims.ntau
        self.action_space = spaces.Box(-1.0, 1.0, shape=(ntau,), dtype=np.float32)
        n = sizes(self.dims)
        big = np.finfo(np.float64).max  # every finite value (a non-finite one, a sensor fault's NaN, lies outside)
        self.observation_space = spaces.Dict(
            {k: spaces.Box(-big, big, shape=(m,), dtype=np.float64) for k, m in n.items()}
        )
        self._res = np.zeros(ntau)
        self._tau_prev, self._first = np.zeros(ntau), True

    # --- the options' checks -------------------------------------------------------------------------------------
    @staticmethod
    def _substeps(period: Any, dt: float) -> int:
        number = isinstance(period, (int, float)) and not isinstance(period, bool)
        if not (number and math.isfinite(period) and period > 0):
            raise InvalidParameterError("control_period_s", period, "must be a finite number of seconds > 0")
        k = round(period / dt)
        if k < 1 or abs(k * dt - period) > 1e-9 * max(period, dt):
            raise InvalidParameterError("control_period_s", period, f"must be a whole multiple of the plant's "
                                        f"timestep {dt:g} s (e.g. {max(k, 1) * dt:g})")  # fmt: skip
        return k

    @staticmethod
    def _distributions(table: Any, base: Scenario) -> dict[str, Distribution]:
        if not isinstance(table, Mapping):
            raise InvalidParameterError("randomize", table, "must be a dict {dotted scenario key: distribution}")
        out = {}
        for key, v in table.items():
            overrides.parse_key(key)
            for r, use in _RESERVED.items():
                if key == r or key.startswith((f"{r}.", f"{r}[")):
                    raise InvalidParameterError(f"randomize.{key}", v, f"cannot be drawn: set it with {use}")
            out[key] = distribution(key, v, "randomize")
        if out:  # each key applies (a draw from a throwaway generator, validated as a scenario)
            rng = np.random.default_rng(0)
            overrides.apply_to(base, {k: d.draw(rng, 1)[0] for k, d in out.items()})
        return out

    # --- the episode -------------------------------------------------------------------------------------------
    def new_episode(self, sc: Scenario, seed: int, out_dir: Path | None) -> Episode:
        """An episode of scenario ``sc`` (this environment's, drawn) with this environment's law and sensor-noise
        ``seed``, built and reset (what ``reset`` starts; ``mobman bench --gym`` times its loop alone)."""
        call = f"mobman_mj.gym.make({sc.source or sc.name!r}, law={self.law!r}, seed={seed})"
        return Episode(sc, self.law, seed=seed, out_dir=out_dir, shortened=self._shortened, cache=self._cache,
                       call=call)  # fmt: skip

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode (see the module docstring); returns (observation, info). ``options`` are refused: the
        environment's are given to ``make``. info: ``seed`` (the sensor-noise seed), ``scenario`` (the drawn
        keys' values, by dotted key), ``episode`` (its number)."""
        if options:
            raise InvalidParameterError("options", options, "reset takes none: give the environment's to make()")
        whole = isinstance(seed, int) and not isinstance(seed, bool)
        if seed is not None and not (whole and 0 <= seed <= limits.MAX_SEED):
            raise InvalidParameterError("seed", seed, f"must be a whole number in 0 .. 2^63 - 1 ({limits.MAX_SEED})")
        super().reset(seed=seed)
        if self._ep is not None:
            self._ep.close()
            self._ep = None
        rng = self.np_random
        loop_seed = seed if seed is not None else int(rng.integers(0, limits.MAX_SEED, endpoint=True))
        drawn = {k: d.draw(rng, 1)[0] for k, d in self._randomize.items()}
        sc = overrides.apply_to(self.base, drawn) if drawn else self.base
        out = None if self.record_dir is None else self.record_dir / f"episode-{self._episodes:04d}"
        self._ep = self.new_episode(sc, loop_seed, out)
        self._episodes += 1
        obs = self._first_observation(sc)
        self._first = True  # the first step's rate: none (RewardInput.tau_cmd_prev = tau_cmd)
        return obs, {"seed": loop_seed, "scenario": drawn, "episode": self._episodes - 1}

    def _first_observation(self, sc: Scenario) -> dict[str, np.ndarray]:
        o = self._ep.loop.observe()
        nz = self.dims.nz
        zr, zr1, zr2 = np.zeros(nz), np.zeros(nz), np.zeros(nz)
        lam_ref = sc.reference.build().evaluate(0.0, zr, zr1, zr2)
        first = type(o)(**{**o.__dict__, "zeta_ref": zr, "zeta_ref_dot": zr1, "lambda_h_measured": 0.0,
                           "lambda_ref": float(lam_ref)})  # fmt: skip
        return observation(first)

    def step(self, action):
        """One environment step: ``substeps`` plant steps with the action's residual held (module docstring).
        Returns (observation, reward, terminated, truncated, info); info: ``t`` (s), ``status``, ``reason``, and
        on the final step ``metrics`` (metrics.json's document)."""
        ep = self._ep
        if ep is None or not ep.loop.running:
            raise InvalidParameterError("step", "the episode ended" if ep is not None else "no episode",
                                        "call reset() first")  # fmt: skip
        res = self._res
        if np.shape(action) != res.shape:
            raise InvalidParameterError("action", action, f"must be {res.shape[0]} numbers in [-1, 1] "
                                        f"({', '.join(self.dims.tau_names)})")  # fmt: skip
        np.clip(action, -1.0, 1.0, out=res)
        np.multiply(res, self._res_gain, out=res)  # N m (ntau,)
        result = ep.loop.step(self.substeps, res)
        o = ep.loop.observe()
        obs = observation(o)
        tau = o.tau_cmd
        prev = tau if self._first else self._tau_prev
        left = (ep.loop.total_steps - result.steps) * self.dt
        r = float(self._reward(RewardInput(obs, action, tau, prev, self.control_period_s, result.status, left, o.t)))
        self._tau_prev, self._first = tau, False
        info: dict[str, Any] = {"t": o.t, "status": result.status, "reason": result.reason}
        terminated = result.status == "aborted"
        truncated = result.status in ("completed", "interrupted")
        if not result.running:
            info["metrics"] = ep.close()
        return obs, r, terminated, truncated, info

    def close(self) -> None:
        """End an episode going on (status "interrupted"; its outputs written if recording)."""
        if self._ep is not None:
            self._ep.close()
            self._ep = None
        super().close()

    # --- what it is ----------------------------------------------------------------------------------------------
    def spec_table(self) -> str:
        """The observation's and the action's fields with their entries and units, the reward's weights, for this
        robot: a Markdown table (also printed)."""
        lines = [f"mobman_mj environment: scenario {self.base.name}, law {self.law or 'none (direct torque)'}, "
                 f"step {self.control_period_s:g} s = {self.substeps} plant steps of {self.dt:g} s", "",
                 "| field | entries | unit | meaning |", "|---|---|---|---|"]  # fmt: skip
        for name, entries, unit, doc in spec_rows(self.dims):
            lines.append(f"| obs {name} | {entries} | {unit} | {doc} |")
        what = "residual added to the law's torque" if self.residual else "the torque"
        lim = ", ".join(f"{v * self.residual_scale:g}" for v in self.tau_limit)
        lines.append(f"| action | {', '.join(self.dims.tau_names)} | 1 (in [-1, 1]) | {what}: 1 means {lim} N m |")
        for k, (v, unit) in WEIGHTS.items():
            lines.append(f"| reward {k} | - | {unit} | {v:g} |")
        text = "\n".join(lines) + "\n"
        print(text, end="")
        return text
