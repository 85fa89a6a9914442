"""Property-based tests (hypothesis) over mutations of the shipped scenario files.

A case takes a shipped scenario file and applies one to three mutations to its data: a value of another
type or magnitude at an existing or a schema key (numbers from 5e-324 to 1e300, inf, nan, huge integers,
booleans, text such as '2.0', lists, tables, dates), a key removed, an unknown key added, a number scaled;
then possibly one to its bytes: another encoding (UTF-16, Latin-1), a byte-order mark, stray bytes,
truncation, a deeply nested array. The property:

- the file loads, and a very short run (10 ms) of one of its controllers ends with status completed or
  aborted; or
- loading (or building the run) raises a ``ScenarioError`` that names a field, in its message too;
- nothing else: no other exception, and no case runs longer than ``CASE_TIMEOUT_S`` (a SIGALRM).

``test_fuzzed_scenarios`` runs a fixed set of 300 cases (derandomized) in the fast suite;
``test_many_fuzzed_scenarios`` (marker ``fuzz``: ``pytest -m fuzz``) runs ``MOBMAN_FUZZ_EXAMPLES`` (default
5000) random ones. Both print the counts (cases, accepted and ran, accepted and aborted, rejected naming a
field, other) and write them as JSON where ``MOBMAN_FUZZ_COUNTS`` names a file.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import datetime
import json
import math
import os
import signal
import tomllib
import typing
from collections import Counter
from pathlib import Path

import pytest
from helpers import toml_text
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mobman_mj import controllers
from mobman_mj import scenario as scn
from mobman_mj.runner import run_scenario

SHIPPED = {name: tomllib.loads(p.read_text()) for name, p in scn.shipped().items()}
RUN_S = 0.01  # s of each accepted case's run
CASE_TIMEOUT_S = 60
COUNTS: Counter = Counter()
BUILD_FIELDS: Counter = Counter()  # the fields named by rejections that came only when the run was built
EXAMPLES: list[str] = []  # one line per "other" outcome (for the report)


def _schema_paths(cls: type = scn.Scenario, prefix: tuple = ()) -> list[tuple]:
    """Every key the schema knows, as paths: dataclass fields, a payload step's fields, the gains of each law."""
    out: list[tuple] = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name == "source":
            continue
        path, tp = (*prefix, f.name), hints[f.name]
        out.append(path)
        if dataclasses.is_dataclass(tp):
            out += _schema_paths(tp, path)
        elif f.name == "payload_steps":
            out += [(*path, 0, "time_s"), (*path, 0, "mass_kg")]
        elif f.name == "body_scales":
            out += [(*path, b) for b in ("platform", "link1", "link2", "ballast", "arm", "payload")]
    out += [("gains", c, k) for c, law in controllers.registered().items() for k in law.Gains.keys()]
    return out


SCHEMA_PATHS = _schema_paths()

# (a drawn value is deep-copied before it goes into a case: these lists and tables are shared)
SPECIAL = [
    0, -1, 1, 3, 2**63 - 1, -(2**63), 10**9, 10**30, 0.0, -0.0, 5e-324, 1e-300, 1e-9, 1e-6, 0.5, 1e9, -1e9, 1e300,
    math.inf, -math.inf, math.nan, True, False, "", "2.0", "big", "surface", "wall", "paper", "adaptive_robust",
    "é" * 70, [], [1.0], [0.0, 0.0], [1.0, 2.0, 3.0], [1, 2, 3, 4, 5], ["a"], [[1.0]], [True, 1.0, 1.0], {},
    {"x": 1}, {"link2": 0.9}, [{"time_s": 1.0, "mass_kg": 2.0}], datetime.date(2024, 1, 1),
]  # fmt: skip
NUMBERS = st.one_of(st.integers(), st.floats(allow_nan=True, allow_infinity=True))
WILD = st.one_of(
    st.sampled_from(SPECIAL),
    NUMBERS,
    st.booleans(),
    st.text(max_size=40),
    st.lists(st.one_of(NUMBERS, st.booleans(), st.text(max_size=3)), max_size=6),
    st.dictionaries(st.text(max_size=8), st.one_of(NUMBERS, st.text(max_size=3)), max_size=3),
)
KEYS = st.one_of(st.sampled_from(["colour", "Name", "duration", "K_p", "scale", ""]), st.text(max_size=12))


def _nodes(d, prefix: tuple = ()) -> list[tuple]:
    """Paths of every node under ``d`` (tables, lists, and values)."""
    out = []
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else ()
    for k, v in items:
        out.append((*prefix, k))
        out += _nodes(v, (*prefix, k))
    return out


def _set(d: dict, path: tuple, value) -> None:
    """Set ``path`` in ``d`` to ``value``, creating tables; a path through a non-table is left alone."""
    node = d
    for k in path[:-1]:
        if isinstance(node, dict):
            node = node.setdefault(k, [] if isinstance(k, int) else {})
        elif isinstance(node, list) and isinstance(k, int):
            if k >= len(node):
                node.append({})
            node = node[min(k, len(node) - 1)]
        else:
            return
        if isinstance(k, int) and not isinstance(node, (dict, list)):
            return
    last = path[-1]
    if isinstance(node, dict):
        node[last] = value
    elif isinstance(node, list) and isinstance(last, int):
        if last < len(node):
            node[last] = value
        else:
            node.append(value)


def _get(d, path: tuple):
    for k in path:
        d = d[k]
    return d


def _delete(d: dict, path: tuple) -> None:
    parent = _get(d, path[:-1])
    del parent[path[-1]]


@st.composite
def mutated_file(draw) -> tuple[str, bytes, list[str]]:
    """(shipped name, the mutated file's bytes, a description of the mutations)."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    data = json.loads(json.dumps(SHIPPED[name]))  # a deep copy (the shipped files hold no inf or dates)
    done = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["set", "set_schema", "delete", "extra", "scale", "scale"]))
        nodes = _nodes(data)
        if kind == "set" and nodes:
            path = draw(st.sampled_from(nodes))
            _set(data, path, value := copy.deepcopy(draw(WILD)))
        elif kind == "set_schema":
            path = draw(st.sampled_from(SCHEMA_PATHS))
            _set(data, path, value := copy.deepcopy(draw(WILD)))
        elif kind == "delete" and nodes:
            path, value = draw(st.sampled_from(nodes)), "(deleted)"
            _delete(data, path)
        elif kind == "extra":
            tables = [()] + [p for p in nodes if isinstance(_get(data, p), dict)]
            path = (*draw(st.sampled_from(tables)), draw(KEYS))
            _set(data, path, value := copy.deepcopy(draw(WILD)))
        else:
            numeric = [p for p in nodes if type(_get(data, p)) in (int, float)]
            if not numeric:
                continue
            path = draw(st.sampled_from(numeric))
            factor = draw(st.one_of(st.floats(0.1, 10.0), st.sampled_from([-1.0, 0.0, 1e-300, 1e6, 1e300])))
            old = _get(data, path)
            value = old * factor
            if isinstance(old, int) and math.isfinite(value):
                value = int(value)
            _set(data, path, value)
        done.append(f"{kind} {'.'.join(map(str, path))} = {value!r}"[:200])
    raw = toml_text(data).encode()
    enc = draw(st.sampled_from(["utf-8"] * 8 + ["utf-16", "latin-1", "bom", "stray", "truncate", "nested"]))
    if enc in ("utf-16", "latin-1"):
        text = toml_text(data).replace('"description" = "', '"description" = "café ', 1)  # a non-ASCII letter
        raw = text.encode(enc, errors="replace")
    elif enc == "bom":
        raw = b"\xef\xbb\xbf" + raw
    elif enc == "stray":
        at = draw(st.integers(0, len(raw)))
        raw = raw[:at] + draw(st.binary(min_size=1, max_size=4)) + raw[at:]
    elif enc == "truncate":
        raw = raw[: draw(st.integers(0, len(raw)))]
    elif enc == "nested":
        depth = draw(st.integers(1000, 50_000))
        raw += b"deep = " + b"[" * depth + b"]" * depth + b"\n"
    if enc != "utf-8":
        done.append(f"bytes: {enc}")
    return name, raw, done


@contextlib.contextmanager
def _time_limit(seconds: int):
    def hung(signum, frame):
        raise TimeoutError(f"a case ran longer than {seconds} s")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _named(exc: scn.ScenarioError) -> bool:
    return bool(exc.field) and f"{exc.field}: " in str(exc)


def check_case(tmp_path: Path, case: tuple[str, bytes, list[str]], controller_index: int) -> str:
    """Load and (if accepted) run one case; return its outcome; raise AssertionError on a broken property."""
    _, raw, done = case
    path = tmp_path / "fuzzed.toml"
    path.write_bytes(raw)
    outcome = "other"
    try:
        with _time_limit(CASE_TIMEOUT_S):
            try:
                sc = scn.load(path)
            except scn.ScenarioError as exc:
                outcome = "rejected (load), field named" if _named(exc) else "rejected (load), no field"
            else:
                ctrl = sc.controllers[controller_index % len(sc.controllers)]
                try:
                    res = run_scenario(
                        sc, ctrl, duration_s=min(sc.duration_s, RUN_S), record=False, figures=False, keep_rows=False
                    )
                except scn.ScenarioError as exc:
                    outcome = "rejected (build), field named" if _named(exc) else "rejected (build), no field"
                    BUILD_FIELDS[exc.field] += 1
                else:
                    outcome = f"accepted, {res.metrics['status']}"
    except Exception as exc:
        EXAMPLES.append(f"{type(exc).__name__}: {str(exc)[:300]} <- {'; '.join(done)}")
        COUNTS["cases"] += 1
        COUNTS["other"] += 1
        raise
    COUNTS["cases"] += 1
    COUNTS[outcome] += 1
    assert outcome in {
        "accepted, completed", "accepted, aborted", "rejected (load), field named", "rejected (build), field named"
    }, (outcome, done)  # fmt: skip
    return outcome


def _report(label: str) -> dict:
    counts = dict(sorted(COUNTS.items()))
    accepted = sum(v for k, v in counts.items() if k.startswith("accepted"))
    named = sum(v for k, v in counts.items() if k.endswith("field named"))
    summary = {"cases": counts.get("cases", 0), "accepted": accepted, "rejected_field_named": named,
               "other": counts.get("cases", 0) - accepted - named, "by_outcome": counts,
               "fields_named_at_build": dict(BUILD_FIELDS.most_common())}  # fmt: skip
    print(f"\n{label}: {json.dumps(summary)}")
    for line in EXAMPLES[:20]:
        print("  other:", line)
    if os.environ.get("MOBMAN_FUZZ_COUNTS"):
        Path(os.environ["MOBMAN_FUZZ_COUNTS"]).write_text(json.dumps(summary, indent=2) + "\n")
    return summary


COMMON = {
    "deadline": None,
    "database": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture],
}


@pytest.fixture
def counts():
    COUNTS.clear()
    BUILD_FIELDS.clear()
    EXAMPLES.clear()
    return COUNTS


def test_fuzzed_scenarios(tmp_path, counts):
    @settings(max_examples=300, derandomize=True, **COMMON)
    @given(case=mutated_file(), controller_index=st.integers(0, 3))
    def prop(case, controller_index):
        check_case(tmp_path, case, controller_index)

    prop()
    s = _report("fuzzed scenarios (CI)")
    assert s["other"] == 0
    # not vacuous: both sides of the property are exercised
    assert s["accepted"] >= 0.1 * s["cases"] and s["rejected_field_named"] >= 0.3 * s["cases"], s


@pytest.mark.fuzz
def test_many_fuzzed_scenarios(tmp_path, counts):
    @settings(max_examples=int(os.environ.get("MOBMAN_FUZZ_EXAMPLES", "5000")), **COMMON)
    @given(case=mutated_file(), controller_index=st.integers(0, 3))
    def prop(case, controller_index):
        check_case(tmp_path, case, controller_index)

    try:
        prop()
    finally:
        s = _report("fuzzed scenarios (many)")
    assert s["other"] == 0
