"""The documented bounds on sizes a user controls: steps of a run, buffers, file sizes, names.

Each bound keeps a run's memory and time independent of a number typed in a file or on the command line:
a value beyond one is bad input (``ScenarioError`` or ``InvalidParameterError`` naming it, exit status 2),
never an allocation that fails or a run that does not end. The documentation lists them (docs/running.md, "Limits";
the scenario reference, generated from this module).
"""

from __future__ import annotations

#: the most plant steps of one run: 1e8 is 27.8 simulated hours at MuJoCo's 1 ms, about a day of wall time
MAX_STEPS = 100_000_000
#: MuJoCo's timestep (s) in a scenario: at most 10 ms (the contacts' time constants are 5-20 ms), at least 1 us
MIN_TIMESTEP_S = 1e-6
MAX_TIMESTEP_S = 0.01
#: the sensors' delay line holds delay_steps + 1 measurements (16 floats each): 1e4 steps is 1.3 MB, 10 s at 1 ms
MAX_DELAY_STEPS = 10_000
#: events a Trajectory keeps in its list (metrics.json and the recording count and log every one)
MAX_KEPT_EVENTS = 10_000
#: a scenario file is read whole: at most 1 MiB
MAX_SCENARIO_BYTES = 1 << 20
#: a scenario's name becomes a folder and file name (out/<name>/, baselines/<name>.json): ASCII, at most 64
MAX_NAME_CHARS = 64
#: inertial factors (scale, body_scales) of the plant and the nominal model, and payload masses (kg)
MIN_INERTIAL_SCALE = 1e-3
MAX_INERTIAL_SCALE = 1e3
MAX_PAYLOAD_KG = 1e4
#: the initial pose ([initial]): |x|, |y| (m) and every angle (rad) at most these (10 km is beyond any scene; a
#: larger start is refused at load, not when the run is built: 1e300 fails the constraint's Newton solve)
MAX_INITIAL_POSITION_M = 1e4
MAX_INITIAL_ANGLE_RAD = 1e3
#: random states of `mobman check`: they cost about 0.3 ms each (1e5 states: half a minute, 40 MB)
MAX_CHECK_STATES = 100_000
#: a seed (a scenario's `seed`, `mobman run --seed`, a sweep's `seeds` and `[random] seed`): what NumPy's
#: generator takes and what the sweep table's int64 `seed` column holds, 0 .. 2^63 - 1
MAX_SEED = 2**63 - 1
#: runs of one sweep (grid points x random samples x laws x plants x seeds), counted before anything is expanded;
#: each run's resolved scenario is held in memory (about 1.6 KB a run, its tables shared with its point's: 160 MB
#: for 1e5 runs); 1e5 runs of a 20 s scenario are about a day of one core. `mobman sweep --max-runs N` raises it
#: up to MAX_SWEEP_RUNS_CEILING (1e7 runs: about 16 GB while the sweep is resolved). docs/sweep-limits.md
MAX_SWEEP_RUNS = 100_000
MAX_SWEEP_RUNS_CEILING = 10_000_000
#: a sweep file is read whole: at most 1 MiB, as a scenario file
MAX_SWEEP_BYTES = 1 << 20
