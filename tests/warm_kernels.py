"""Compiles the package's numba kernels into an empty cache and scans each one compiled here for a BLAS or
LAPACK call or a fused multiply-add (tests/test_fixed_order.py's identity); prints one line per finding, then
``kernels scanned: N``.

    NUMBA_CACHE_DIR=EMPTY python -P tests/warm_kernels.py [--warmup]

The scan needs the kernels compiled in this process (a kernel loaded from the cache has no IR to read), so
``NUMBA_CACHE_DIR`` must name an empty folder. With ``--warmup`` it also runs ``mobman warmup``'s short runs
(every shipped scenario with every law) before the scan, which then reads their kernels too: the test session's
controller (tests/conftest.py) starts it so, into a fresh cache made for that session, with ``--ready FILE``,
written once the cache is filled; from then on each pytest-xdist worker starts from a copy of that cache
instead of compiling every kernel itself (while the scan goes on), and tests/test_fixed_order.py reads this
scan's output instead of compiling everything once more.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

#: the short runs whose kernels are scanned: every built-in law, the ideal world, the sensor model and TIAGo
SCAN_RUNS = (
    ("paper", "adaptive_robust"),
    ("paper", "adaptive_robust_plus"),
    ("paper", "model_based"),
    ("paper", "robust"),
    ("paper", "pd"),
    ("paper_ideal", "adaptive_robust"),
    ("noisy", "adaptive_robust_plus"),
    ("tiago_table", "adaptive_robust_plus"),
)

# substrings, on purpose: a kernel's variable named like a BLAS routine (z_ddot) matches too; name it otherwise
BAD_IR = re.compile(
    r"llvm\.fma|llvm\.fmuladd|\bcontract\b|\bfast\b|reassoc|numba_x+\w*|cblas|gemv|gemm|ddot|lapack", re.I
)
FMA_ASM = re.compile(r"\bv?fn?m(add|sub)\d+[sp]d")


def scan() -> list[str]:
    """One line per compiled kernel of ``mobman_mj`` with a forbidden IR pattern or an FMA instruction, then
    ``kernels scanned: N`` (N: the signatures whose LLVM IR was read)."""
    import numba

    lines, seen = [], 0
    for mod in [m for k, m in sorted(sys.modules.items()) if k.startswith("mobman_mj") and m is not None]:
        for attr, obj in sorted(vars(mod).items()):
            if isinstance(obj, numba.core.registry.CPUDispatcher) and obj.signatures:
                for sig, ir in obj.inspect_llvm().items():
                    seen += 1
                    hits = sorted(set(BAD_IR.findall(ir)))
                    if hits:
                        lines.append(f"{mod.__name__}.{attr}{sig}: {hits}")
                for sig, asm in obj.inspect_asm().items():
                    if FMA_ASM.search(asm):
                        lines.append(f"{mod.__name__}.{attr}{sig}: an FMA instruction")
    return [*lines, f"kernels scanned: {seen}"]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--warmup", action="store_true", help="then compile every shipped scenario's kernels too")
    p.add_argument("--ready", type=Path, help="with --warmup: a file to write once the cache is filled, before the "
                   "scan (the session's workers copy the cache from then on)")  # fmt: skip
    args = p.parse_args(argv)

    from mobman_mj import scenario as scn
    from mobman_mj.runner import run_scenario

    for name, law in SCAN_RUNS:
        run_scenario(scn.resolve(name), law, duration_s=0.05, record=False, figures=False)
    if args.warmup:
        from mobman_mj.bench import warmup

        warmup(argparse.Namespace(quiet=True))
        if args.ready is not None:
            tmp = args.ready.with_name(args.ready.name + ".tmp")
            tmp.write_text("ready")
            tmp.replace(args.ready)
    print("\n".join(scan()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
