"""Residual learning on top of the seed's law, without a learning library: cross-entropy search over a linear policy.

The environment is ``mobman_mj/<scenario>-v0`` with the base law underneath (``residual=True``): the policy adds

    a = clip(W e + b, -1, 1)     e (nz): the tracking error of the observation (m, rad)

to the law's torque (a = 1 is ``residual_scale`` of each actuator's limit). The rates e_dot and the force error are
left out: under the seed's law the rates chatter (measured on wall_friction with the default reward: -k e_dot_y on
the wheels, k = 1 or 3, costs more than the law alone; -e_y, k = 1, improves it), and the force error starts at -10
N, where a weight of 0.1 already saturates the action. The cross-entropy method keeps a Gaussian over (W, b),
starting at zero (the law alone); each iteration draws ``--population`` candidates, evaluates each for one episode
of ``--duration`` seconds (``--envs`` environments in parallel, ``gymnasium.vector.AsyncVectorEnv``, every episode
with the same seed), and refits the Gaussian to the best quarter (the mean itself is one of the candidates). The
default scenario is ``wall_friction``, where the seed's adaptive robust law meets a tip friction its model does not
have (docs/gym.md has what the default search printed).

    python examples/residual_search.py                      # the default search (a few minutes on 2 cores)
    python examples/residual_search.py --iterations 1 --population 2 --envs 2 --duration 0.2    # a smoke run

It prints the episode's return (``objective``: the default reward's tracking and force terms over the tail window,
the episode's last half) and tail RMS per coordinate for the law alone and for the best policy found, and the
improvement. Needs ``pip install 'mobman-mj[gym]'``.
"""

from __future__ import annotations

import argparse
import functools

import gymnasium
import numpy as np

import mobman_mj.gym as mgym
from mobman_mj.fixed_order import matvec

SEED = 0


def features(obs: dict[str, np.ndarray]) -> np.ndarray:
    """f = e (nz,) (m, rad) of one observation."""
    return obs["e"]


def action(theta: np.ndarray, f: np.ndarray, ntau: int) -> np.ndarray:
    """clip(W f + b, -1, 1) (ntau,) with theta = [W (ntau x nf, row-major), b (ntau)]."""
    nf = f.shape[0]
    W, b = theta[: ntau * nf].reshape(ntau, nf), theta[ntau * nf :]
    y = np.empty(ntau)
    matvec(np.ascontiguousarray(W), np.ascontiguousarray(f), y)  # in a fixed order: the same bits on every CPU
    return np.clip(y + b, -1.0, 1.0).astype(np.float32)


def objective(step: mgym.RewardInput, tail_start_s: float) -> float:
    """The default reward's tracking and force terms (``mobman_mj.gym.reward``; no torque-rate term: the command's
    rate taken as zero) over the tail window only, t >= ``tail_start_s`` (what tail RMS measures), and an abort's
    charge at any time. Measured on wall_friction: the whole episode's return is mostly the start-up from the
    initial error (0.4 m in y), which moves erratically with any residual (a first search on it found no draw
    better than the law alone); and with the rate term the search trades tracking for a smoother torque (tail RMS
    theta 0.0080 -> 0.0453 rad for a return 63 % better)."""
    if step.t >= tail_start_s or step.status == "aborted":
        return mgym.default_reward(step._replace(tau_cmd_prev=step.tau_cmd))
    return 0.0


def _make(scenario: str, law: str | None, duration_s: float, scale: float) -> gymnasium.Env:
    reward = functools.partial(objective, tail_start_s=duration_s / 2)
    return mgym.make(scenario, law=law, duration_s=duration_s, residual_scale=scale, reward=reward)


def evaluate(envs: gymnasium.vector.VectorEnv, thetas: list[np.ndarray], ntau: int) -> list[float]:
    """The return of one episode (seed ``SEED``) of each policy, ``envs.num_envs`` at a time."""
    n = envs.num_envs
    out: list[float] = []
    for i in range(0, len(thetas), n):
        batch = thetas[i : i + n] + [thetas[i]] * (n - len(thetas[i : i + n]))  # pad the last batch
        obs, _ = envs.reset(seed=[SEED] * n)
        total, done = np.zeros(n), np.zeros(n, dtype=bool)
        while not done.all():
            acts = np.stack([action(batch[j], features({k: v[j] for k, v in obs.items()}), ntau) for j in range(n)])
            obs, rew, term, trunc, _ = envs.step(acts)
            total += np.where(done, 0.0, rew)
            done |= term | trunc
        out += total[: len(thetas[i : i + n])].tolist()
    return out


def episode(env: gymnasium.Env, theta: np.ndarray, ntau: int) -> tuple[float, dict]:
    """One episode (seed ``SEED``) of one policy in one environment: its return and its final metrics."""
    obs, _ = env.reset(seed=SEED)
    total = 0.0
    while True:
        obs, r, term, trunc, info = env.step(action(theta, features(obs), ntau))
        total += r
        if term or trunc:
            return total, info["metrics"]


def _line(label: str, ret: float, m: dict) -> str:
    rms = ", ".join(f"{z} {v:.4f}" if v is not None else f"{z} -" for z, v in m["tracking"]["tail_rms"].items())
    f = m["force"]["tail_rms_error"]
    force = "-" if f is None else f"{f:.3f} N"
    return f"{label}: return {ret:.4f}, status {m['status']}, tail RMS {rms}, force tail RMS error {force}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="wall_friction")
    p.add_argument("--law", default="adaptive_robust", help="the base law (default: the seed's adaptive_robust)")
    p.add_argument("--duration", type=float, default=4.0, help="an episode's simulated seconds (default 4)")
    p.add_argument("--scale", type=float, default=0.1, help="residual_scale (default 0.1 of each torque limit)")
    p.add_argument("--iterations", type=int, default=6)
    p.add_argument("--population", type=int, default=12)
    p.add_argument("--envs", type=int, default=4, help="environments in parallel (default 4)")
    p.add_argument("--sigma", type=float, default=0.3, help="the first standard deviation of each weight")
    p.add_argument("--seed", type=int, default=0, help="the search's own generator")
    a = p.parse_args(argv)
    make = functools.partial(_make, a.scenario, a.law, a.duration, a.scale)
    env = make()
    ntau = env.action_space.shape[0]
    nf = env.observation_space["e"].shape[0]
    dim = ntau * nf + ntau
    rng = np.random.default_rng(a.seed)
    mean, std = np.zeros(dim), np.full(dim, a.sigma)
    base_ret, base_m = episode(env, mean, ntau)
    print(_line(f"{a.law} alone", base_ret, base_m), flush=True)
    n_elite = max(1, a.population // 4)
    best, best_ret = mean.copy(), base_ret
    envs = gymnasium.vector.AsyncVectorEnv([make] * a.envs)
    try:
        for it in range(a.iterations):
            # the mean itself is a candidate (elitism: the search never ends below the law alone)
            thetas = [mean.copy()] + [mean + std * rng.standard_normal(dim) for _ in range(a.population - 1)]
            rets = evaluate(envs, thetas, ntau)
            order = np.argsort(rets)[::-1]
            elite = np.stack([thetas[i] for i in order[:n_elite]])
            mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.1 * a.sigma
            if rets[order[0]] > best_ret:
                best, best_ret = thetas[order[0]].copy(), rets[order[0]]
            print(f"iteration {it + 1}/{a.iterations}: best return {rets[order[0]]:.4f}, elite mean "
                  f"{np.mean([rets[i] for i in order[:n_elite]]):.4f}", flush=True)  # fmt: skip
    finally:
        envs.close()
    ret, m = episode(env, best, ntau)  # the best policy, rerun alone: its metrics
    print(_line(f"{a.law} + the best residual", ret, m))
    gain = ret - base_ret
    print(f"improvement: return {base_ret:.4f} -> {ret:.4f} ({gain:+.4f}, {100 * gain / abs(base_ret):+.1f} %)"
          if base_ret else f"improvement: return {base_ret:.4f} -> {ret:.4f}")  # fmt: skip
    f0, f1 = base_m["force"]["tail_rms_error"], m["force"]["tail_rms_error"]
    if f0 and f1 is not None:
        print(f"  force tail RMS error: {f0:.3f} -> {f1:.3f} N ({100 * (f1 - f0) / f0:+.1f} %)")
    for z, v0 in base_m["tracking"]["tail_rms"].items():
        v1 = m["tracking"]["tail_rms"][z]
        if v0 is not None and v1 is not None:
            print(f"  tail RMS {z}: {v0:.4f} -> {v1:.4f} ({100 * (v1 - v0) / v0:+.1f} %)")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
