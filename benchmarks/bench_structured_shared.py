"""Session 6 (issue 16): the structured SQP's shared projectors, before/after in one process (not a test).

    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_structured_shared.py [REPEATS]

"before" = the reference paths (``structured.SHARE_PROJECTORS = False``: the namer and the restrictions each compute
their own Schur projectors; ``structured.NAMER_NOTES = True``: the SQP's namer formats its notes), "after" = the tree
as it is; alternating, medians of REPEATS (default 5) of CPU seconds (``time.process_time``). Rows:
``structured_multi_design`` on 1d's robust-design models (as ``design`` builds them: the call that is 5.4 s of the
campaign profile) and the registry's ``structured`` on 1d, 1e, 2e (Level 1, margin 0.2; start-gain memos warm).
Every answer is compared (gains, kept start, per-start records, status, violations): the script exits when any differ.
"""
import os
import statistics
import sys
import time
import warnings

sys.path.insert(0, os.path.dirname(__file__))
warnings.simplefilter("ignore")

import bench_design_sqp as B  # noqa: E402
from fbwhq.synthesis import structured as st  # noqa: E402
from fbwhq.synthesis.structured_multi import structured_multi_design  # noqa: E402

REP = int(sys.argv[1]) if len(sys.argv) > 1 else 5
FLAGS = (("SHARE_PROJECTORS", False), ("NAMER_NOTES", True))


def _set(before):
    for name, ref in FLAGS:
        if hasattr(st, name):
            setattr(st, name, ref if before else (not ref))


def _ab(label, f, key):
    cb, ca = [], []
    for _ in range(REP):
        for before, out in ((True, cb), (False, ca)):
            _set(before)
            t = time.process_time()
            r = f()
            out.append(time.process_time() - t)
            if before:
                rb = key(r)
            elif key(r) != rb:
                sys.exit(f"{label}: the answers differ")
    _set(False)
    b, a = statistics.median(cb), statistics.median(ca)
    print(f"| {label} | {b:.3f} | {a:.3f} | {b / a:.2f} |", flush=True)
    return b, a


def main():
    from fbwhq.design.orchestrate import ROBUST_DESIGN_SEED, ROBUST_MODELS, _robust_plants

    print(f"load average {os.getloadavg()}; medians of {REP}, CPU seconds")
    print("| call | before [s] | after [s] | ratio |")
    print("|---|---|---|---|")
    m, tg, _ = B._design_problem("1d", 0.2)
    plants = _robust_plants(m, ROBUST_MODELS, ROBUST_DESIGN_SEED, 0.2)
    structured_multi_design(plants, tg)  # (start-gain memo warm)
    _ab(f"structured_multi_design 1d ({len(plants)} models)", lambda: structured_multi_design(plants, tg),
        lambda r: (r.gains, r.start, r.starts, r.status, r.violations, r.ok_per_model))
    for case in ("1d", "1e", "2e"):
        m, tg, lim = B._design_problem(case, 0.2)
        st.run(m, tg, lim)
        _ab(f"structured {case}", lambda: st.run(m, tg, lim), lambda r: B._answer(r))
    print(f"load average {os.getloadavg()}")


if __name__ == "__main__":
    main()
