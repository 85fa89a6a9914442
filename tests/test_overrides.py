"""Dotted-key overrides of scenarios (mobman_mj.overrides): every key reachable, validated as a file, clear errors."""

from __future__ import annotations

import argparse

import pytest

from mobman_mj import overrides
from mobman_mj import scenario as scn
from mobman_mj.scenario import ScenarioError


def _leaves(data, prefix=""):
    """Every dotted key of scenario data down to its scalars and list entries."""
    for k, v in data.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            yield from _leaves(v, f"{key}.")
        elif isinstance(v, (list, tuple)) and v and not isinstance(v[0], dict):
            yield key
            for i in range(len(v)):
                yield f"{key}[{i}]"
        else:
            yield key


PAPER = scn.to_dict(scn.resolve("paper"))
KEYS = [k for k in _leaves(PAPER) if not k.startswith("plant.payload_steps")]


@pytest.mark.parametrize("key", KEYS)
def test_every_key_set_to_its_own_value_gives_the_same_scenario(key):
    base = scn.from_dict(PAPER)
    assert overrides.apply(PAPER, {key: overrides.get(PAPER, key)}) == base


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("nominal.scale", 0.8),
        ("duration_s", 3.0),
        ("disturbance.sin_amp", [0.5, 0.0]),
        ("disturbance.sin_amp[0]", 2.0),
        ("reference.omega[2]", 0.5),
        ("nominal.body_scales.link2", 0.9),
        ("gains.adaptive_robust.gamma", 10.0),
        ("gains.adaptive_robust.K_p", [5.0, 5.0, 5.0]),
        ("sensors.delay_steps", 3),
        ("scene", "wall"),
    ],
)
def test_an_override_lands_at_its_key_and_nowhere_else(key, value):
    sc = overrides.apply(PAPER, {key: value})
    got = scn.to_dict(sc)
    assert overrides.get(got, key) == pytest.approx(value)
    # every other entry is unchanged (shortening the run also moves paper's tail, which starts at 10 s)
    moved = {"tail_start_s"} if key == "duration_s" else set()
    for k in KEYS:
        related = k == key or k.startswith((f"{key}[", f"{key}.")) or key.startswith((f"{k}[", f"{k}."))
        if not related and k not in moved:
            assert overrides.get(got, k) == overrides.get(PAPER, k), k


def test_an_integer_for_a_number_is_converted_as_in_a_file():
    sc = overrides.apply(PAPER, {"nominal.scale": 1})
    assert sc.nominal.scale == 1.0 and isinstance(sc.nominal.scale, float)


def test_the_input_data_is_not_changed():
    before = scn.to_dict(scn.resolve("paper"))
    overrides.apply(PAPER, {"disturbance.sin_amp[0]": 2.0, "gains.pd.K_pd": [1.0, 1.0, 1.0]})
    assert before == PAPER


def test_shortening_the_run_moves_a_later_tail_to_the_last_half():
    """paper's tail starts at 10 s; a 0.4 s run takes the last half, as `mobman run --duration 0.4` does."""
    sc = overrides.apply(PAPER, {"duration_s": 0.4})
    assert (sc.duration_s, sc.tail_start) == (0.4, 0.2)
    with pytest.raises(ScenarioError, match="tail_start_s"):
        overrides.apply(PAPER, {"duration_s": 0.4, "tail_start_s": 10.0})


@pytest.mark.parametrize(
    ("key", "value", "field", "words"),
    [
        ("nominal.scal", 1.0, "nominal.scal", "unknown key; valid keys: scale"),
        ("nominal.scale", -1.0, "nominal.scale", "got -1.0"),
        ("nominal.scale", "big", "nominal.scale", "must be a number"),
        ("gains.adaptive_robust.gama", 1.0, "gains.adaptive_robust.gama", "unknown gain"),
        ("gains.adaptive_robust.gamma", -1.0, "gains.adaptive_robust.gamma", "> 0"),
        ("gains.mpc.K_p", 1.0, "gains.mpc", "unknown controller"),
        ("nominal.scale.x", 1.0, "nominal.scale.x", "nominal.scale is float 0.7, not a table"),
        ("reference.sin_amp[3]", 1.0, "reference.sin_amp[3]", "index out of range: reference.sin_amp has 3"),
        ("duration_s[0]", 1.0, "duration_s[0]", "not a list"),
        ("wheels", 2, "wheels", "unknown key"),
        ("nominal..scale", 1.0, "nominal..scale", "not a dotted key"),
        ("reference", {"sin_amp": [1.0, 2.0]}, "reference.sin_amp", "(with reference = {'sin_amp': [1.0, 2.0]})"),
    ],
)
def test_a_bad_key_or_value_is_a_scenario_error_naming_it(key, value, field, words):
    with pytest.raises(ScenarioError) as info:
        overrides.apply(PAPER, {key: value})
    assert info.value.field == field
    assert words in str(info.value)


@pytest.mark.parametrize(
    ("text", "pair"),
    [
        ("nominal.scale=0.8", ("nominal.scale", 0.8)),
        ("sensors.delay_steps = 3", ("sensors.delay_steps", 3)),
        ("disturbance.sin_amp=[0.5, 0]", ("disturbance.sin_amp", [0.5, 0])),
        ("scene=wall", ("scene", "wall")),
        ('scene="wall"', ("scene", "wall")),
        ("gains.adaptive_robust.compensate_bias=true", ("gains.adaptive_robust.compensate_bias", True)),
    ],
)
def test_assignments_parse_values_as_toml(text, pair):
    assert overrides.assignment(text) == pair


@pytest.mark.parametrize("text", ["nominal.scale", "=1", "nominal scale=1"])
def test_a_malformed_assignment_is_a_usage_error(text):
    with pytest.raises(argparse.ArgumentTypeError):
        overrides.assignment(text)


def test_apply_to_keeps_the_scenario_file_for_relative_paths():
    sc = scn.resolve("wall")
    out = overrides.apply_to(sc, {"nominal.scale": 0.9})
    assert out.source == sc.source and out.nominal.scale == 0.9 and out.scene == "wall"
    assert overrides.apply_to(sc, {}) is sc
