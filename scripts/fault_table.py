"""The recovery table: every shipped fault scenario (scenarios/fault_*.toml) against the laws, from each run's
``faults`` list in metrics.json. Prints two Markdown tables: recovery time and survival per scenario and law, and
the details of each run (peak error per coordinate and of the force from the fault's start until 2 s after its
end, recovery time, why a run aborted).

    python scripts/fault_table.py                 # print both tables
    python scripts/fault_table.py --docs          # also put them into docs/faults.md between the fault-table markers
    python scripts/fault_table.py --sweep out/sweeps/fault_magnitude   # a fault-magnitude sweep's table instead

The last reads a sweep's results.parquet (``mobman sweep fault_magnitude``): recovery time or abort per law
against the swept fault parameter.
"""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

from mobman_mj import scenario as scn
from mobman_mj.runner import run_scenario

LAWS = ("adaptive_robust", "adaptive_robust_plus", "adaptive_robust_soft", "model_based")
PAGE = Path(__file__).resolve().parent.parent / "docs" / "faults.md"
BEGIN, END = "<!-- fault-table:begin -->", "<!-- fault-table:end -->"


def _f(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def _cell(m: dict) -> str:
    f = m["faults"][0]
    if not f["survived"]:
        return f"aborted at {m['run']['simulated_s']:.2f} s"
    if f["recovery_time_s"] is None:
        return "survived, not recovered"
    return f"{f['recovery_time_s']:.2f} s"


def _reason(m: dict) -> str:
    r = m["reason"]
    if not r:
        return ""
    for key, short in (("contact lost", "contact lost"), ("h(q)", "tip 1 cm off the nominal surface"),
                       ("tan(theta)", "tan(theta) guard"), ("non-finite", "non-finite")):  # fmt: skip
        if key in r:
            return short
    return r.split(":")[0]


def tables(laws=LAWS) -> str:
    names = [n for n in scn.shipped() if n.startswith("fault_")]
    runs = {}
    for name in names:
        sc = scn.resolve(name)
        for law in laws:
            runs[name, law] = run_scenario(sc, law, record=False, figures=False, keep_rows=False).metrics
    band = scn.resolve(names[0]).settle_band
    out = [
        f"Recovery time (from the fault's start until |e| stays within settle_band = {list(band)} m, rad, rad to "
        "the end of the 20 s run; 0.00 s: it never left the band), or why not:",
        "",
        "| scenario | fault | " + " | ".join(laws) + " |",
        "|---|---|" + "---|" * len(laws),
    ]
    for name in names:
        sc = scn.resolve(name)
        f = sc.faults[0]
        start, end = f.window_s()
        if end == start or f.duration_param:
            window = f"at {start:g} s"
        else:
            window = f"from {start:g} s" if math.isinf(end) else f"{start:g}-{end:g} s"
        kind = f"{f.kind} ({f.category}), {window}"
        out.append(f"| {name} | {kind} | " + " | ".join(_cell(runs[name, law]) for law in laws) + " |")
    out += [
        "",
        "Details: peak |e| per coordinate and peak |lambda_h - lambda_hd| from the fault's start until 2 s after "
        "its end (m, rad, rad; N).",
        "",
        "| scenario | law | status | peak e_y | peak e_theta | peak e_theta1 | peak force err (N) | recovery (s) "
        "| survived |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in names:
        for law in laws:
            m = runs[name, law]
            f = m["faults"][0]
            pk = f["peak_error"]
            status = m["status"] if m["status"] == "completed" else f"aborted at {m['run']['simulated_s']:.2f} s"
            if m["status"] != "completed":
                status += f" ({_reason(m)})"
            cells = [_f(pk[z], ".4f") for z in ("y", "theta", "theta1")]
            cells += [_f(f["peak_force_error_n"], ".1f"), _f(f["recovery_time_s"], ".2f"), str(f["survived"]).lower()]
            out.append(f"| {name} | {law} | {status} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def sweep_table(folder: Path) -> str:
    """Recovery time (or abort) per swept value and law, from a sweep's results.parquet."""
    import pyarrow.parquet as pq

    from mobman_mj.sweep.results import FILE_NAME, LEAD

    table = pq.read_table(Path(folder) / FILE_NAME)
    cols = table.column_names
    swept = cols[len(LEAD) : cols.index("status")]
    rows = table.to_pylist()
    laws = sorted({r["controller"] for r in rows})
    points = sorted({tuple(r[k] for k in swept) for r in rows})
    out = ["| " + " | ".join(swept) + " | " + " | ".join(laws) + " |", "|" + "---|" * (len(swept) + len(laws))]
    for p in points:
        cells = []
        for law in laws:
            r = next((r for r in rows if r["controller"] == law and tuple(r[k] for k in swept) == p), None)
            if r is None:
                cells.append("")
            elif r["status"] != "completed":
                cells.append(f"aborted at {r['run.simulated_s']:.2f} s" if r["status"] == "aborted" else r["status"])
            elif r["faults[0].recovery_time_s"] is None:
                cells.append("survived, not recovered")
            else:
                cells.append(f"{r['faults[0].recovery_time_s']:.2f} s")
        out.append("| " + " | ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in p) + " | "
                   + " | ".join(cells) + " |")  # fmt: skip
    return "\n".join(out) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--docs", action="store_true", help="also write the tables into docs/faults.md")
    p.add_argument("--sweep", type=Path, metavar="DIR", help="print a fault sweep's table from DIR/results.parquet")
    args = p.parse_args()
    if args.sweep is not None:
        print(sweep_table(args.sweep), end="")
        return
    text = tables()
    print(text, end="")
    if args.docs:
        page = PAGE.read_text()
        block = f"{BEGIN}\n{text}{END}"
        new, n = re.subn(re.escape(BEGIN) + r".*?" + re.escape(END), lambda _: block, page, flags=re.S)
        if n != 1:
            raise SystemExit(f"docs/faults.md needs one {BEGIN} ... {END} block")
        PAGE.write_text(new)


if __name__ == "__main__":
    main()
