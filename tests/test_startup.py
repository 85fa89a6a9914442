"""Start-up: what a `mobman run` imports. The heavy packages of the outputs a run may skip (the Rerun
recording, the figures, the rows file, sweeps) are imported only by a run that writes them, so that a run
with ``--no-record --no-figures`` does not pay for their import.

Each check runs in a fresh interpreter (the test process has imported everything already) and reads its
``sys.modules``; the run that writes a recording and figures is the control: it must import what the other
must not, so that the check can fail.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

#: top-level packages a run imports only when it writes the output they serve
LAZY = {
    "rerun": "the recording",
    "pyarrow": "the recording and the rows file",
    "matplotlib": "the figures",
    "PIL": "the figures",
    "dask": "sweeps",
    "distributed": "sweeps",
    "pandas": "nothing on the run path",
    "scipy": "nothing on the run path",
    "hypothesis": "nothing on the run path (the tests)",
}

_CHILD = """
import json, sys
from mobman_mj.cli import main

def tops():
    return sorted({name.split(".")[0] for name in sys.modules})

seen = {"imported": tops()}
for label, extra in json.loads(sys.argv[1]):
    code = main(["run", "paper", "--duration", "0.02", "--quiet", "--out", sys.argv[2] + "/" + label, *extra])
    seen[label] = {"code": code, "modules": tops()}
print(json.dumps(seen))
"""


def _child(tmp_path, runs: list[tuple[str, list[str]]]) -> dict:
    out = subprocess.run(
        [sys.executable, "-P", "-c", _CHILD, json.dumps(runs), str(tmp_path)],
        capture_output=True, text=True, check=False, timeout=600,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_importing_the_command_line_imports_none_of_the_lazy_packages(tmp_path):
    seen = _child(tmp_path, [])
    assert sorted(set(LAZY) & set(seen["imported"])) == []


@pytest.mark.slow
def test_a_run_without_recording_and_figures_imports_none_of_them_and_one_with_them_does(tmp_path):
    seen = _child(tmp_path, [("bare", ["--no-record", "--no-figures"]), ("full", [])])
    bare, full = seen["bare"], seen["full"]
    assert bare["code"] == 0 and full["code"] == 0
    assert sorted(set(LAZY) & set(bare["modules"])) == []
    # the control, after the bare run in the same process: the recording and the figures import theirs
    assert {"rerun", "matplotlib", "PIL"} <= set(full["modules"])
    assert (tmp_path / "full" / "recording.rrd").is_file() and (tmp_path / "full" / "figures").is_dir()
    assert not (tmp_path / "bare" / "recording.rrd").exists() and not (tmp_path / "bare" / "figures").exists()
