"""Every scenario a Gymnasium environment, with the seed's laws underneath (residual learning).

Needs the gym extra (``pip install 'mobman-mj[gym]'``: gymnasium 1.x). Importing this package registers every
shipped scenario as ``mobman_mj/<scenario>-v0`` (``scenario.shipped()``)::

    import gymnasium
    import mobman_mj.gym

    env = gymnasium.make("mobman_mj/wall_friction-v0", law="adaptive_robust_plus", control_period_s=0.01)
    env = mobman_mj.gym.make("my_scenario.toml", law=None, duration_s=2.0)     # any scenario file, any robot
    envs = gymnasium.make_vec("mobman_mj/paper-v0", num_envs=2, vectorization_mode="async", duration_s=1.0)

The options (``OPTIONS``; any other is refused by name), the spaces and the episodes: ``env.py``; the
observation's fields and units: ``fields.py`` (``env.unwrapped.spec_table()``); the default reward:
``reward.py``; docs/gym.md.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - the extra is in the lock
    raise ImportError("mobman_mj.gym needs Gymnasium: pip install 'mobman-mj[gym]'") from exc

from pathlib import Path
from typing import Any

from mobman_mj import scenario as scn
from mobman_mj.gym.env import OPTIONS, MobmanEnv, check_options
from mobman_mj.gym.reward import RewardInput, default_reward

__all__ = ["ENTRY_POINT", "NAMESPACE", "OPTIONS", "MobmanEnv", "RewardInput", "default_reward", "env_id", "env_ids",
           "make", "register_all"]  # fmt: skip

NAMESPACE = "mobman_mj"
ENTRY_POINT = "mobman_mj.gym.env:MobmanEnv"


def env_id(scenario: str) -> str:
    """The registered id of a shipped scenario: ``mobman_mj/<scenario>-v0``."""
    return f"{NAMESPACE}/{scenario}-v0"


def env_ids() -> dict[str, str]:
    """Every shipped scenario's id, by scenario name (``scenario.shipped()``)."""
    return {name: env_id(name) for name in scn.shipped()}


def register_all() -> None:
    """Register every shipped scenario with Gymnasium (idempotent)."""
    for name, eid in env_ids().items():
        if eid not in gymnasium.registry:
            gymnasium.register(id=eid, entry_point=ENTRY_POINT, kwargs={"scenario": name}, disable_env_checker=False)


def make(name_or_path: str | Path, **options: Any) -> gymnasium.Env:
    """The environment of a shipped scenario (by name) or of any scenario file (a path), with ``options``
    (``OPTIONS``); through ``gymnasium.make`` for a shipped one (its wrappers: the order enforcer and the passive
    checker), bare otherwise."""
    check_options(options)
    s = str(name_or_path)
    if s in scn.shipped():
        return gymnasium.make(env_id(s), **options)
    return MobmanEnv(name_or_path, **options)


register_all()
