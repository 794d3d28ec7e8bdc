"""Issue 16 (session 5): the robust choice and the robustness check, before and after, in one process.

Run by hand (not a test)::

    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_robust.py [--repeats 5] [CASE ...]

1. designs each case as ``fbwhq design CASE --target level1`` does (robust design, the c.g. partner) and records
   the arguments of ``orchestrate._robust_choice`` (with the synthesis start-gain memo and the verdict memo as
   they were when it was called) and of the reported ``checks.robustness`` (200 fresh samples);
2. replays both, alternately *before* (``checks.robust_verdicts(..., fast=False)``: each sample's modes as
   ``Mode`` objects, ``grading.mode_values`` per sample, then the batched grading: the path of main at 22a9ed0,
   kept as the reference) and *after* (the default: ``checks._fast_levels``), the order swapped every repeat,
   the memos restored before every replay; prints the medians, their ratio and the load average, and checks
   that both give the same records (the robustness dict, the kept method and every design-sample fraction).
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import sys
import time


def record(case: str):
    from fbwhq import load_model
    from fbwhq.design import checks
    from fbwhq.design import orchestrate as orch
    from fbwhq.seed.cases import cg_partner
    from fbwhq.synthesis import structured

    cap = {}
    real_rc, real_rb = orch._robust_choice, checks.robustness

    def rc(*a, **k):
        cap["rc"] = (a, k, dict(structured._START_CACHE), dict(checks._VERDICTS), copy.copy(a[0]), dict(a[0]["record"]))
        return real_rc(*a, **k)

    def rb(*a, **k):
        if k.get("n") != orch.ROBUST_DESIGN_SAMPLES:
            cap["rb"] = (a, k)
        return real_rb(*a, **k)

    orch._robust_choice, checks.robustness = rc, rb
    try:
        m = load_model(case)
        res = orch.design(m, target="level1", cg_partner=cg_partner(m), robust=True)
    finally:
        orch._robust_choice, checks.robustness = real_rc, real_rb
    return res, cap


def set_fast(flag: bool) -> None:
    """``checks.robust_verdicts`` with ``fast`` defaulting to ``flag``."""
    from fbwhq.design import checks

    real = getattr(checks.robust_verdicts, "__wrapped__", checks.robust_verdicts)

    def rv(*a, **k):
        k.setdefault("fast", flag)
        return real(*a, **k)

    rv.__wrapped__ = real
    checks.robust_verdicts = rv


def replay_choice(cap):
    from fbwhq.design import checks
    from fbwhq.design import orchestrate as orch
    from fbwhq.synthesis import structured

    a, k, starts, verdicts, chosen0, rec0 = cap["rc"]
    structured._START_CACHE.clear()
    structured._START_CACHE.update(starts)
    checks._VERDICTS.clear()
    checks._VERDICTS.update(verdicts)
    chosen = copy.copy(chosen0)
    chosen["record"] = dict(rec0)
    t = time.perf_counter()
    best = orch._robust_choice(chosen, *a[1:], **k)
    dt = time.perf_counter() - t
    return dt, (best["record"]["method"], chosen["record"].get("design_sample_fraction"),
                best["record"].get("design_sample_fraction"), best.get("robust_note"))


def replay_robustness(cap):
    from fbwhq.design import checks

    a, k = cap["rb"]
    checks._VERDICTS.clear()
    t = time.perf_counter()
    r = checks.robustness(*a, **k)
    return time.perf_counter() - t, r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("cases", nargs="*", default=["2e", "1a", "1d"])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    print(f"load average at the start: {os.getloadavg()[0]:.2f}")
    print("| case | part | before [s] | after [s] | before / after | same record |")
    print("|---|---|---|---|---|---|")
    totals: dict = {}
    for case in args.cases:
        res, cap = record(case)
        for part, fn in (("robust choice", replay_choice), ("robustness (200 samples)", replay_robustness)):
            times = {True: [], False: []}
            out = {}
            for r in range(args.repeats):
                for flag in ((False, True) if r % 2 == 0 else (True, False)):
                    set_fast(flag)
                    dt, o = fn(cap)
                    times[flag].append(dt)
                    out.setdefault(flag, o)
                    if out[flag] != o:
                        raise AssertionError(f"{case} {part}: a replay gave another record")
            set_fast(True)
            b, f = statistics.median(times[False]), statistics.median(times[True])
            tb, tf = totals.get(part, (0.0, 0.0))
            totals[part] = (tb + b, tf + f)
            print(f"| {case} (kept {res.method}) | {part} | {b:.3f} | {f:.3f} | {b / f:.2f}x | "
                  f"{out[False] == out[True]} |", flush=True)
    for part, (b, f) in totals.items():
        print(f"| all {len(args.cases)} | {part} | {b:.3f} | {f:.3f} | {b / f:.2f}x | |")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
