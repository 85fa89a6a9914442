"""Property-based tests (hypothesis) over generated sweep files, as tests/test_fuzz_scenarios.py does for
scenarios.

A case starts from a tiny valid sweep (the paper scenario, 0.02 s runs) and applies one to three mutations: a
top-level key or a table entry set to a value of another type or magnitude (huge integers, 2^63, negative
counts, inf, nan, text, lists, tables), a key removed, an unknown key added, a grid of many values; then
possibly one to its bytes (Latin-1, UTF-16, stray bytes, truncation). `mobman sweep` runs it in this process
(``--workers 0 --limit 2 --max-runs 50``). The property: the exit status is 0, 1 or 2, never 3; a 2 prints
a message (``mobman sweep: error: ...``); nothing prints a traceback.

``test_fuzzed_sweeps`` runs ``MOBMAN_SWEEP_FUZZ_EXAMPLES`` cases (default 25, derandomized: about half a minute);
raise it for a longer search, e.g. ``MOBMAN_SWEEP_FUZZ_EXAMPLES=2000 pytest tests/test_fuzz_sweeps.py``.
"""

from __future__ import annotations

import copy
import math
import os
from collections import Counter
from pathlib import Path

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mobman_mj.cli import main

BASE = {
    "name": "fuzz",
    "scenario": "paper",
    "controllers": ["pd"],
    "seeds": [0],
    "plants": ["mujoco"],
    "set": {"duration_s": 0.02},
    "grid": {"nominal.scale": [0.8, 1.0]},
    "random": {"samples": 1, "seed": 1, "plant.payload_kg": {"uniform": [0.0, 0.5]}},
}
SPECIAL = [
    0, -1, 1, 2, 2**63 - 1, 2**63, 2**64, -(2**63), 10**9, 10**30, 0.0, 0.5, 1e300, math.inf, -math.inf, math.nan,
    True, "", "pd", "mujoco", "ideal", "paper", "nowhere", "a b", [], [0], [2**64], [0, 0], [-1], ["pd", "pd"],
    ["mpc"], [0.5, 1.0], [[1.0, 2.0]], {}, {"x": 1}, {"uniform": [1.0, 0.0]}, {"choice": []}, {"normal": [0, 0]},
    {"loguniform": [0.0, 1.0]}, list(range(60)),
]  # fmt: skip
VALUES = st.one_of(st.sampled_from(SPECIAL), st.integers(), st.floats(), st.text(max_size=8))
TOP = ["name", "description", "scenario", "controllers", "seeds", "plants", "set", "grid", "random", "wheels"]
ENTRIES = [
    ("set", "duration_s"), ("set", "seed"), ("set", "nominal.scale"), ("set", "tail_start_s"), ("grid", "seed"),
    ("grid", "nominal.scale"), ("grid", "initial.theta"), ("grid", "duration_s"), ("grid", "nominal..x"),
    ("random", "samples"), ("random", "seed"), ("random", "plant.payload_kg"), ("random", "sensors.delay_steps"),
    ("random", "nominal.scale"),
]  # fmt: skip
COUNTS: Counter = Counter()


@st.composite
def sweep_files(draw) -> bytes:
    data = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["top", "entry", "remove", "remove_entry"]))
        if kind == "top":
            data[draw(st.sampled_from(TOP))] = copy.deepcopy(draw(VALUES))
        elif kind == "entry":
            table, key = draw(st.sampled_from(ENTRIES))
            if not isinstance(data.get(table), dict):
                data[table] = {}
            data[table][key] = copy.deepcopy(draw(VALUES))
        elif kind == "remove":
            data.pop(draw(st.sampled_from(TOP)), None)
        else:
            table, key = draw(st.sampled_from(ENTRIES))
            if isinstance(data.get(table), dict):
                data[table].pop(key, None)
    try:
        text = tomli_w.dumps(data)
    except (TypeError, ValueError):  # (nan, inf or a value TOML cannot write: written by hand)
        text = "\n".join(f"{k} = {v!r}".replace("'", '"') for k, v in data.items() if not isinstance(v, dict))
    raw = text.encode("utf-8")
    damage = draw(st.sampled_from(["none", "none", "latin1", "utf16", "stray", "truncate"]))
    if damage == "latin1":
        raw = text.replace('"fuzz"', '"fuzz"\ndescription = "café"').encode("latin-1", errors="replace")
    elif damage == "utf16":
        raw = text.encode("utf-16")
    elif damage == "stray":
        at = draw(st.integers(0, len(raw)))
        raw = raw[:at] + draw(st.binary(min_size=1, max_size=4)) + raw[at:]
    elif damage == "truncate":
        raw = raw[: draw(st.integers(0, len(raw)))]
    return raw


EXAMPLES = int(os.environ.get("MOBMAN_SWEEP_FUZZ_EXAMPLES", "25"))


def test_fuzzed_sweeps(tmp_path_factory, capsys):
    @settings(max_examples=EXAMPLES, deadline=None, derandomize=EXAMPLES <= 25, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])  # fmt: skip
    @given(sweep_files())
    def case(raw: bytes) -> None:
        folder = tmp_path_factory.mktemp("case")
        path = Path(folder) / "sweep.toml"
        path.write_bytes(raw)
        argv = ["sweep", str(path), "--workers", "0", "--limit", "2", "--max-runs", "50", "--out", str(folder / "out"),
                "--quiet"]  # fmt: skip
        rc = main(argv)
        out = capsys.readouterr()
        COUNTS[rc] += 1
        assert "Traceback" not in out.err, out.err
        assert rc in (0, 1, 2), f"exit {rc}: {out.err}\n--- file:\n{raw[:2000]!r}"
        if rc == 2:
            assert "mobman sweep: error: " in out.err or "usage:" in out.err, out.err

    case()
    print(f"sweep fuzz: {sum(COUNTS.values())} cases, exit statuses {dict(sorted(COUNTS.items()))}")
    assert sum(COUNTS.values()) >= min(EXAMPLES, 10)
