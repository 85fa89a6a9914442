"""Overrides of a scenario by dotted key: ``{"nominal.scale": 0.7, "gains.adaptive_robust.gamma": 10}``.

A dotted key names one entry of a scenario table (the TOML schema of ``mobman_mj.scenario``):
``duration_s``, ``nominal.scale``, ``nominal.body_scales.link2``, ``gains.adaptive_robust.K_p``, and one
entry of a list with an index, ``disturbance.sin_amp[0]`` (the form the scenario's own errors use).
Overrides are applied to the scenario's data (``scenario.to_dict``) and the result is validated by
``scenario.from_dict``, so an unknown key or a bad value is the same ``ScenarioError``, naming the dotted
field, as in a scenario file. ``mobman run --set``, ``mobman compare --set`` and the sweeps' ``[set]``,
``[grid]`` and ``[random]`` tables all go through here.

Shortening the run (an override of ``duration_s``) moves a tail window that would start after the new end to
the last half, as ``mobman run --duration`` does, unless the same overrides set ``tail_start_s``.
"""

from __future__ import annotations

import argparse
import copy
import re
import tomllib
from collections.abc import Mapping
from typing import Any

from mobman_mj import scenario as scn
from mobman_mj.scenario import Scenario, ScenarioError

_SEGMENT = r"[A-Za-z_][A-Za-z0-9_\-]*(?:\[\d+\])*"
_KEY = re.compile(rf"^{_SEGMENT}(?:\.{_SEGMENT})*$")
_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse_key(key: str) -> tuple[str | int, ...]:
    """The path of a dotted key: table keys (str) and list indices (int), e.g.
    ``"disturbance.sin_amp[0]"`` -> ``("disturbance", "sin_amp", 0)``."""
    if not isinstance(key, str) or not _KEY.match(key):
        raise ScenarioError(str(key), "not a dotted key (e.g. nominal.scale, gains.pd.K_pd, disturbance.sin_amp[0])")
    return tuple(int(i) if i else name for name, i in _PART.findall(key))


def _where(path: tuple[str | int, ...]) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def _describe(value: Any) -> str:
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)}"
    return f"{type(value).__name__} {value!r}"


def get(data: Mapping[str, Any], key: str) -> Any:
    """The entry at dotted ``key`` of scenario data (``KeyError``-free: a ScenarioError naming the key)."""
    node: Any = data
    path = parse_key(key)
    for i, p in enumerate(path):
        here = _where(path[: i + 1])
        if isinstance(p, int):
            if not isinstance(node, (list, tuple)):
                raise ScenarioError(key, f"{_where(path[:i])} is {_describe(node)}, not a list")
            if p >= len(node):
                raise ScenarioError(key, f"index out of range: {_where(path[:i])} has {len(node)} entries")
            node = node[p]
        else:
            if not isinstance(node, Mapping):
                raise ScenarioError(key, f"{_where(path[:i])} is {_describe(node)}, not a table")
            if p not in node:
                raise ScenarioError(here, f"no such key; valid: {', '.join(map(str, node)) or '(none)'}")
            node = node[p]
    return node


def _set(data: dict[str, Any], key: str, value: Any) -> None:
    """Set dotted ``key`` in ``data`` in place; missing tables on the way are created (``from_dict`` then rejects
    a key that the schema does not have, naming it)."""
    path = parse_key(key)
    node: Any = data
    for i, p in enumerate(path):
        last = i == len(path) - 1
        if isinstance(p, int):
            if not isinstance(node, list):
                raise ScenarioError(key, f"{_where(path[:i])} is {_describe(node)}, not a list")
            if p >= len(node):
                raise ScenarioError(key, f"index out of range: {_where(path[:i])} has {len(node)} entries")
        elif not isinstance(node, dict):
            raise ScenarioError(key, f"{_where(path[:i])} is {_describe(node)}, not a table")
        if last:
            node[p] = copy.deepcopy(value)
            return
        nxt = node[p] if isinstance(p, int) or p in node else None
        if nxt is None:
            nxt = node[p] = {}
        elif isinstance(nxt, tuple):  # scenario.to_dict keeps fixed-length vectors as tuples
            nxt = node[p] = list(nxt)
        node = nxt


def merged(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of scenario ``data`` with ``overrides`` (dotted key -> value) applied in order; not validated."""
    out = copy.deepcopy(dict(data))
    for key, value in overrides.items():
        _set(out, key, value)
    if "duration_s" in overrides and "tail_start_s" not in overrides:
        tail, dur = out.get("tail_start_s", -1.0), out["duration_s"]
        if isinstance(tail, (int, float)) and isinstance(dur, (int, float)) and tail >= dur:
            out["tail_start_s"] = -1.0  # the last half, as `mobman run --duration` does
    return out


def apply(data: Mapping[str, Any], overrides: Mapping[str, Any], *, source: str = "") -> Scenario:
    """The scenario ``data`` (as ``scenario.to_dict`` gives it, or as parsed from TOML) with ``overrides`` applied,
    validated by ``scenario.from_dict``. A bad key or value is a ``ScenarioError`` naming the dotted field; where
    the field named is not itself one of the overrides (a value that breaks a cross-field check), the message says
    which overrides were applied."""
    data = merged(data, overrides)
    try:
        return scn.from_dict(data, source=source)
    except ScenarioError as exc:
        if exc.field in overrides or not overrides:
            raise
        given = ", ".join(f"{k} = {v!r}" for k, v in overrides.items())
        raise ScenarioError(exc.field, f"{reason(exc)} (with {given})", exc.source) from None


def reason(exc: ScenarioError) -> str:
    """The message of a ScenarioError without its ``source: field:`` prefix (to wrap it with more context)."""
    prefix = f"{exc.source}: {exc.field}: " if exc.source else f"{exc.field}: "
    return str(exc).removeprefix(prefix)


def apply_to(scenario: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """``scenario`` with ``overrides`` applied and validated (relative paths still resolve against its file)."""
    if not overrides:
        return scenario
    return apply(scn.to_dict(scenario), overrides, source=scenario.source)


def parse_value(text: str) -> Any:
    """A value as TOML writes it (``0.7``, ``[1.5, 0, 0]``, ``true``, ``"wall"``); other text is a plain string
    (``wall``), which the scenario's validation then accepts or rejects by the field's type."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def assignment(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of ``--set`` -> ``(key, value)`` (an argparse type: bad text is a clear usage error)."""
    key, eq, value = text.partition("=")
    key = key.strip()
    if not eq or not key:
        raise argparse.ArgumentTypeError(f"must be KEY=VALUE (e.g. nominal.scale=0.8), got {text!r}")
    try:
        parse_key(key)
    except ScenarioError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return key, parse_value(value.strip())
