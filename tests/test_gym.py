"""The Gymnasium environments (mobman_mj/gym): Gymnasium's own checker passes with no warning on every registered
environment; a seeded reset is deterministic; an episode with a zero residual is ``mobman run`` bit for bit in its
tracking and force sections; the final step's metrics are metrics.json's; AsyncVectorEnv of 2 steps as the single
environment does; bad options are refused by name."""

from __future__ import annotations

import json
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mobman_mj.gym as mgym
from mobman_mj import scenario as scn
from mobman_mj.cli import main
from mobman_mj.errors import InvalidParameterError, UnknownNameError
from mobman_mj.gym import fields
from mobman_mj.scenario import ScenarioError

SHORT_S = 0.05  # the checker's episodes: 5 steps of 0.01 s


def _zeros(env) -> np.ndarray:
    return np.zeros(env.action_space.shape, dtype=np.float32)


def _episode(env, seed: int, action=None) -> tuple[list[dict], dict]:
    """Every observation of one episode from reset(seed) with a constant action (zeros), and the last info."""
    obs, info = env.reset(seed=seed)
    seen = [obs]
    a = _zeros(env) if action is None else action
    while True:
        obs, _, term, trunc, info = env.step(a)
        seen.append(obs)
        if term or trunc:
            return seen, info


def test_every_shipped_scenario_is_registered():
    ids = {s.id for s in gymnasium.registry.values() if s.namespace == mgym.NAMESPACE}
    assert ids == {f"mobman_mj/{name}-v0" for name in scn.shipped()}


@pytest.mark.parametrize("env_id", sorted(mgym.env_ids().values()))
def test_the_gymnasium_checker_passes_without_a_warning(env_id):
    env = gymnasium.make(env_id, duration_s=SHORT_S)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []
    env.close()


def test_the_observation_is_the_field_table_sized_by_the_robot():
    env = mgym.make("tiago_table", duration_s=SHORT_S).unwrapped
    nz = env.dims.nz
    assert nz > 3  # a robot other than the 2-link one
    assert set(env.observation_space.spaces) == {f.name for f in fields.FIELDS}
    for f in fields.FIELDS:
        assert env.observation_space[f.name].shape == ((nz,) if f.size == "nz" else (1,))
    assert env.action_space.shape == (env.dims.ntau,)


def test_a_seeded_reset_twice_gives_identical_observations():
    env = mgym.make("noisy", duration_s=SHORT_S)
    a, _ = _episode(env, 3)
    b, _ = _episode(env, 3)
    for x, y in zip(a, b, strict=True):
        for k in x:
            assert x[k].tobytes() == y[k].tobytes(), k


def test_another_seed_gives_other_sensor_noise():
    env = mgym.make("noisy", duration_s=SHORT_S)
    a, _ = _episode(env, 3)
    b, _ = _episode(env, 4)
    assert a[-1]["lambda_h"].tobytes() != b[-1]["lambda_h"].tobytes()


@pytest.mark.parametrize("name", ["paper", "noisy", "fault_push"])
def test_a_zero_residual_episode_is_mobman_run_bit_for_bit(name, tmp_path, capsys):
    law, seed, dur = "adaptive_robust_plus", 3, 0.5
    args = ["run", name, "--controller", law, "--duration", str(dur), "--seed", str(seed), "--no-record",
            "--no-figures", "--quiet", "--out", str(tmp_path / "cli")]  # fmt: skip
    if name == "fault_push":  # the push within the short run
        args += ["--set", "faults[0].start_s=0.1"]
    main(args)
    cli = json.loads((tmp_path / "cli" / "metrics.json").read_text())
    sc = scn.resolve(name)
    if name == "fault_push":
        from mobman_mj import overrides

        sc = overrides.apply_to(sc, {"faults[0].start_s": 0.1})
    env = mgym.MobmanEnv(sc, law=law, residual=True, duration_s=dur)
    _, info = _episode(env, seed)
    m = info["metrics"]
    assert m["status"] == cli["status"] and m["run"]["steps"] == cli["run"]["steps"] > 0
    for section in ("tracking", "force", "contact", "slip", "effort", "faults"):
        assert m[section] == cli[section], section


def test_the_final_step_metrics_are_what_metrics_json_holds(tmp_path):
    env = mgym.make("paper", duration_s=0.1, record_dir=tmp_path)
    _, info = _episode(env, 1)
    folder = tmp_path / "episode-0000"
    assert json.loads((folder / "metrics.json").read_text()) == json.loads(json.dumps(info["metrics"]))
    assert (folder / "scenario.toml").is_file() and (folder / "recording.rrd").is_file()
    assert (folder / "figures").is_dir()


def test_an_aborted_run_terminates_with_its_reason():
    env = mgym.make("paper", law=None, duration_s=2.0)  # no law: full torque on the arm lifts the tip off
    _, info = _episode(env, 0, np.array([0.0, 0.0, 1.0, 1.0], dtype=np.float32))
    assert info["status"] == "aborted" and "the tip's distance from the surface" in info["reason"]
    assert info["metrics"]["status"] == "aborted" and info["metrics"]["reason"] == info["reason"]
    assert info["t"] < 0.1
    env.reset(seed=0)
    _, _, term, trunc, _ = env.step(_zeros(env))
    assert not term and not trunc


def test_the_last_step_of_a_completed_run_truncates():
    env = mgym.make("paper", duration_s=0.03)
    env.reset(seed=0)
    flags = [env.step(_zeros(env))[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]


def test_randomised_keys_are_drawn_at_each_reset_from_the_seed():
    env = mgym.make("paper", duration_s=SHORT_S, randomize={"nominal.scale": {"uniform": [0.8, 1.2]}})
    draws = [env.reset(seed=s)[1]["scenario"]["nominal.scale"] for s in (5, 5, 6)]
    assert draws[0] == draws[1] != draws[2] and all(0.8 <= d < 1.2 for d in draws)
    nxt = env.reset()[1]["scenario"]["nominal.scale"]  # continues from the generator
    assert nxt != draws[2]


def test_a_residual_moves_the_run():
    env = mgym.make("paper", duration_s=SHORT_S)
    a, _ = _episode(env, 0)
    b, _ = _episode(env, 0, np.full(env.action_space.shape, 0.5, dtype=np.float32))
    assert a[-1]["zeta"].tobytes() != b[-1]["zeta"].tobytes()


def test_async_vector_env_of_two_steps_as_one_env_does():
    opts = {"duration_s": SHORT_S}
    single = mgym.make("paper", **opts)
    one = [single.reset(seed=s)[0] for s in (1, 2)]
    envs = gymnasium.vector.AsyncVectorEnv([lambda: mgym.make("paper", **opts)] * 2)
    try:
        obs, _ = envs.reset(seed=[1, 2])
        for i in range(2):
            assert obs["zeta"][i].tobytes() == one[i]["zeta"].tobytes()
        obs, rew, _, _, _ = envs.step(np.zeros((2, *single.action_space.shape), dtype=np.float32))
        assert obs["e"].shape == (2, single.unwrapped.dims.nz) and np.isfinite(rew).all()
    finally:
        envs.close()


def test_make_vec_builds_two_async_envs():
    envs = gymnasium.make_vec("mobman_mj/paper-v0", num_envs=2, vectorization_mode="async", duration_s=SHORT_S)
    try:
        obs, _ = envs.reset(seed=0)
        assert obs["zeta"].shape == (2, 3)
    finally:
        envs.close()


@pytest.mark.parametrize(
    ("options", "named"),
    [
        ({"lwa": "pd"}, "lwa"),
        ({"control_period_s": 0.0105}, "control_period_s"),
        ({"control_period_s": -1.0}, "control_period_s"),
        ({"control_period_s": "fast"}, "control_period_s"),
        ({"residual_scale": 0.0}, "residual_scale"),
        ({"law": None, "residual": True}, "residual"),
        ({"residual": False}, "residual"),
        ({"duration_s": float("nan")}, "duration_s"),
        ({"reward": 3}, "reward"),
        ({"randomize": {"seed": {"uniform": [0, 1]}}}, "randomize.seed"),
        ({"randomize": {"nominal.scale": {"uniform": [2, 1]}}}, "random.nominal.scale.uniform"),
    ],
)
def test_a_bad_option_is_refused_by_name(options, named):
    with pytest.raises((InvalidParameterError, ScenarioError)) as exc:
        mgym.make("paper", **options)
    assert named in str(exc.value)


def test_an_unknown_plant_or_law_is_refused():
    with pytest.raises(UnknownNameError, match="plant"):
        mgym.make("paper", plant="bullet")
    with pytest.raises(Exception, match="nosuchlaw"):
        mgym.make("paper", law="nosuchlaw")


def test_a_randomised_key_the_scenario_lacks_is_refused_naming_it():
    with pytest.raises(ScenarioError, match=r"nominal\.scael"):
        mgym.make("paper", randomize={"nominal.scael": {"uniform": [0.8, 1.2]}})


def test_the_default_reward_is_minus_the_weighted_squares():
    from mobman_mj.gym.reward import W_E, W_LAMBDA, W_RATE, RewardInput, default_reward

    obs = {"e": np.array([0.1, -0.2, 0.0]), "e_lambda": np.array([2.0])}
    tau, prev = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(4)
    r = default_reward(RewardInput(obs, np.zeros(4), tau, prev, 0.01, "running", 1.5, 0.5))
    want = -0.01 * (W_E * (0.01 + 0.04) + W_LAMBDA * 4.0 + W_RATE * (1.0 / 0.01) ** 2)
    assert r == pytest.approx(want, rel=1e-15)


def test_an_abort_costs_the_time_left_at_w_abort():
    from mobman_mj.gym.reward import W_ABORT, RewardInput, default_reward

    obs = {"e": np.zeros(3), "e_lambda": np.zeros(1)}
    tau = np.zeros(4)
    running = default_reward(RewardInput(obs, tau, tau, tau, 0.01, "running", 1.5, 0.5))
    aborted = default_reward(RewardInput(obs, tau, tau, tau, 0.01, "aborted", 1.5, 0.5))
    assert running == 0.0 and aborted == -W_ABORT * 1.5


def test_the_spec_table_names_every_field_with_its_unit(capsys):
    env = mgym.make("paper", duration_s=SHORT_S).unwrapped
    text = env.spec_table()
    for f in fields.FIELDS:
        assert f"| obs {f.name} |" in text
    assert "| obs zeta_dot | y, theta, theta1 | m/s, rad/s, rad/s |" in text
    assert "W_E" in text and "1/(N^2 s)" in text


def test_the_ideal_plant_option_runs_the_seed_world():
    env = mgym.make("paper", plant="ideal", duration_s=0.02)
    _, info = _episode(env, 0)
    assert info["metrics"]["plant"] == "ideal" and info["status"] == "completed"


def test_mobman_bench_gym_prints_the_ratio(capsys):
    assert main(["bench", "--gym", "--quick"]) == 0
    out = capsys.readouterr().out
    assert "environment / closed loop = " in out and "(target <= 1.3)" in out
