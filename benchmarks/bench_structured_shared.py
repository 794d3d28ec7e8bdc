"""Session 6 (issue 16): the structured SQP's shared projectors, before/after in one process (not a test).

    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_structured_shared.py [REPEATS]

"before" = the reference paths (``structured.SHARE_PROJECTORS = False``: the namer and the restrictions each compute
their own Schur projectors; ``structured.NAMER_NOTES = True``: the SQP's namer formats its notes), "after" = the tree
as it is; alternating, medians of REPEATS (default 5) of CPU seconds (``time.process_time``). Rows:
``structured_multi_design`` on 1d's robust-design models (as ``design`` builds them: the call that is 5.4 s of the
campaign profile) and the registry's ``structured`` on 1d, 1e, 2e (Level 1, margin 0.2; start-gain memos warm).
Every answer is compared (gains, kept start, per-start records, status, violations): the script exits when any differ.

    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_structured_shared.py e2e DIR CASE,CASE,...

the robust ``design(model, target="level1", method="auto", cg_partner=..., robust=True)`` of each case (as the report
campaign runs it) against the design JSONs ``{"case", "result"}`` in DIR (a design cache written by another code
state): for each case, whether one of its JSONs equals the new ``to_dict()`` apart from timings, and the largest
relative difference of any number otherwise.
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

REP = int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1].isdigit() else 5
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


def _diff(a, b, path=""):
    """Largest relative difference of numbers between two JSON-like values; inf where the structure differs."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return float("inf"), path + " keys"
        out = (0.0, "")
        for k in a:
            if k in ("timings", "seconds"):
                continue
            out = max(out, _diff(a[k], b[k], f"{path}/{k}"))
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return float("inf"), path + " length"
        return max([_diff(x, y, f"{path}[{i}]") for i, (x, y) in enumerate(zip(a, b))], default=(0.0, ""))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        if a == b:
            return 0.0, ""
        return abs(a - b) / max(abs(a), abs(b), 1e-300), path
    return (0.0, "") if a == b else (float("inf"), path)


def e2e():
    import glob
    import json

    from fbwhq import load_model
    from fbwhq.design import design
    from fbwhq.seed.cases import cg_partner

    folder, cases = sys.argv[2], sys.argv[3].split(",")
    known = {}
    for f in sorted(glob.glob(os.path.join(folder, "*.json"))):
        d = json.load(open(f))
        known.setdefault(d["case"], []).append(d["result"])
    for case in cases:
        mdl = load_model(case)
        r = json.loads(json.dumps(design(mdl, target="level1", method="auto", cg_partner=cg_partner(mdl),
                                         robust=True).to_dict()))
        best = min(_diff(r, old) for old in known.get(case, [])) if known.get(case) else (float("nan"), "no JSON")
        print(f"{case}: largest relative difference against the cached designs {best[0]:.3g} {best[1]}", flush=True)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "e2e":
        e2e()
    else:
        main()
