"""Structured synthesis benchmarks (not tests; results in benchmarks/results/design-sqp.md).

    PYTHONPATH=src python benchmarks/bench_design_sqp.py OUT.json [CASE,CASE,...]
        structured synthesis on the seed cases (ok, effort J, gains, seconds) as JSON, to compare two code states;
    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_design_sqp.py overhead [REPEATS]
        the SQP's overhead cuts (issue 16, second wave) in-process: "before" = the reference paths of
        tests/test_sqp_perf.py patched in (``_solve_qp_clarabel_reference``, the numpy ``_carry``, the previous
        vectorised ``_constraints``, ``REUSE_START_EVALUATIONS = False``, core's ``_spectral_projector_reference``), "after" = the code as it is; the two
        alternate, medians of REPEATS (default 3); a Markdown table, answers checked equal.
    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_design_sqp.py against REV [REPEATS] [CASE,...]
        session 5: the registry's ``structured`` synthesis (``get_method("structured")(model, targets, limits)`` with
        the targets and limits ``design()`` builds: Level 1, margin 0.2; ``CASE@0.1`` for another margin) with
        ``src/fbwhq/synthesis/structured.py`` of git revision REV (loaded beside the tree's as
        ``fbwhq.synthesis._structured_before``) against the tree's, alternating, medians of REPEATS (default 5) of
        CPU seconds (``time.process_time``: less sensitive to the load of the shared machine than wall time) and
        wall seconds, the start-gain memos warm (the SQP alone); then every case once more with the memos cleared
        (cold, as a campaign's first attempt). Every answer is compared: gains, status, violations, kept start,
        per-start records, iteration histories, notes; the largest relative gain difference is printed.
"""
import os
import statistics
import sys
import time
import warnings

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
warnings.simplefilter("ignore")

import numpy as np  # noqa: E402

import test_sqp_perf as T  # noqa: E402  (the reference paths)
from fbwhq import load_model  # noqa: E402
from fbwhq.design import design  # noqa: E402
from fbwhq.synthesis import structured as st  # noqa: E402
from fbwhq.core.modes import _spectral_projector_reference  # noqa: E402
import fbwhq.synthesis.structured_multi  # noqa: E402,F401

REP = int(sys.argv[2]) if len(sys.argv) > 2 and sys.argv[1] == "overhead" else 3


class _Ref:
    """The reference paths patched in (restored on exit)."""

    def __enter__(self):
        self.saved = (st._solve_qp_clarabel, st._Groups._carry, st._constraints, st.REUSE_START_EVALUATIONS,
                      st.spectral_projector)
        (st._solve_qp_clarabel, st._Groups._carry, st._constraints, st.REUSE_START_EVALUATIONS,
         st.spectral_projector) = (st._solve_qp_clarabel_reference, T._carry_reference, T._constraints_reference,
                                    False, _spectral_projector_reference)

    def __exit__(self, *exc):
        (st._solve_qp_clarabel, st._Groups._carry, st._constraints, st.REUSE_START_EVALUATIONS,
         st.spectral_projector) = self.saved


def timed(f):
    t = time.perf_counter()
    out = f()
    return time.perf_counter() - t, out


def ab(label, f, n=REP, check=None):
    """Median seconds of f() with the reference paths and with the fast ones, alternating."""
    before, after = [], []
    for _ in range(n):
        with _Ref():
            tb, rb = timed(f)
        ta, ra = timed(f)
        before.append(tb)
        after.append(ta)
        if check is not None:
            check(rb, ra)
    b, a = statistics.median(before), statistics.median(after)
    print(f"| {label} | {b:.3f} | {a:.3f} | {b / a:.2f} |", flush=True)
    return b, a


def _strip(d):
    """A design's JSON without its timings (everything else must be equal)."""
    if isinstance(d, dict):
        return {k: _strip(v) for k, v in d.items() if k not in ("timings", "seconds")}
    if isinstance(d, list):
        return [_strip(v) for v in d]
    return d


def same_design(rb, ra):
    if _strip(rb.to_dict()) != _strip(ra.to_dict()):
        sys.exit("designs differ")


def cold_design(mdl):
    """``design(mdl, "level1", robust=True)`` with the start-gain and equivalent-fit memos emptied first (as a
    fresh CLI process has them)."""
    from fbwhq import equivalent

    st._START_CACHE.clear()
    equivalent._CACHE.clear()
    return design(mdl, "level1", robust=True)


def main():
    print(f"load average {os.getloadavg()}")
    # captured QP sub-problems of structured_design on 1d and 2e (as tests/test_sqp_perf.py captures them)
    calls = []
    fast = st._solve_qp_clarabel

    def spy(*a, **kw):
        calls.append((a, kw))
        return fast(*a, **kw)

    st._solve_qp_clarabel = spy
    try:
        for case in ("1d", "2e"):
            m, tg, _ = T._problem(case)
            st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs, speed=m.condition.speed)
    finally:
        st._solve_qp_clarabel = fast
    print("| what | before [s] | after [s] | ratio |")
    print("|---|---|---|---|")
    nq = len(calls)

    def qps():
        for a, kw in calls:
            st._solve_qp_clarabel(*a, **kw)

    b, a = ab(f"{nq} QP sub-problems (1d, 2e), whole set", qps, n=max(REP, 5))
    print(f"| per QP [ms] | {1e3 * b / nq:.3f} | {1e3 * a / nq:.3f} | |")
    # constraint evaluations along carried paths
    m, tg, loop = T._problem("2e")
    rng = np.random.default_rng(5)
    ks = [rng.normal(0.0, 0.5, loop.E.shape[0]) * 0.3 for _ in range(10)]

    def evals():
        for k in ks:
            c = st._loop_constraints(loop, tg)
            for j in range(20):
                c(k * (1 + 1e-3 * j))

    b, a = ab("200 constraint evaluations (2e, carried names)", evals, n=max(REP, 5))
    print(f"| per evaluation [ms] | {1e3 * b / 200:.3f} | {1e3 * a / 200:.3f} | |")
    for case in ("2e", "1d"):
        m, tg, _ = T._problem(case)
        ab(f"structured_design {case}", lambda: st.structured_design(m.A, m.B, m.states, tg, inputs=m.inputs,
                                                                        speed=m.condition.speed),
           check=lambda rb, ra: T._summary(rb) == T._summary(ra) or sys.exit("answers differ"))
    from fbwhq.design.orchestrate import ROBUST_DESIGN_SEED, ROBUST_MODELS, _robust_plants
    from fbwhq.synthesis.structured_multi import structured_multi_design

    m, tg, _ = T._problem("1d")
    plants = _robust_plants(m, ROBUST_MODELS, ROBUST_DESIGN_SEED, 0.2)
    ab(f"structured_multi_design 1d ({len(plants)} models, as robust design builds them)",
       lambda: structured_multi_design(plants, tg),
       check=lambda rb, ra: (rb.gains, rb.start, rb.starts) == (ra.gains, ra.start, ra.starts) or sys.exit("differ"))
    for case in ("2e", "1d"):
        mdl = load_model(case)

        ab(f"design({case}, level1, robust=True), memos cleared", lambda mdl=mdl: cold_design(mdl), check=same_design)
    print(f"load average {os.getloadavg()}")


def seed_cases():
    import json, sys, time
    import numpy as np
    from fbwhq import load_model
    from fbwhq.criteria import load_spec
    from fbwhq.grading import resolve_class_category
    from fbwhq.synthesis.from_spec import open_loop_inputs, targets_from_spec
    from fbwhq.synthesis.contract import input_limits
    from fbwhq.synthesis.registry import get_method
    cases = sys.argv[2].split(",") if len(sys.argv) > 2 else ["1a","1b","1c","1d","1e","1f","1g","1h","1i","1j","2a","2b","2c","2d","2e","2f","2g","2h"]
    out = {}
    spec = load_spec("mil-f-8785c")
    for c in cases:
        m = load_model(c)
        cls, cat = resolve_class_category(m, None, None)
        ol, oli = open_loop_inputs(m, spec, cls, cat)
        tg, _ = targets_from_spec(spec, cls, cat, 1, margin=0.2, **oli)
        t0 = time.perf_counter()
        r = get_method("structured")(m, tg, input_limits(m))
        dt = time.perf_counter() - t0
        d = r.details
        out[c] = {"ok": bool(d.ok), "margin_ok": bool(d.margin_ok), "J": d.effort["J"], "status": d.status, "start": d.start,
                  "gains": d.gains, "seconds": round(dt, 2), "starts": [(s["start"], s["ok"], round(s["J"], 4), s["iterations"]) for s in d.starts]}
        print(c, out[c]["ok"], out[c]["margin_ok"], round(d.effort["J"], 4), d.status, out[c]["seconds"], flush=True)
    json.dump(out, open(sys.argv[1], "w"), indent=1)


ALL_CASES = ["1a", "1b", "1c", "1d", "1e", "1f", "1g", "1h", "1i", "1j", "2a", "2b", "2c", "2d", "2e", "2f", "2g",
             "2h", "1d@0.1"]


def _design_problem(case, margin):
    """``(model, targets, limits)`` as ``fbwhq.design.orchestrate.design`` builds them for the nominal attempts."""
    from fbwhq.criteria import load_spec
    from fbwhq.design import checks
    from fbwhq.design.orchestrate import _applicable_targets
    from fbwhq.grading import resolve_class_category
    from fbwhq.synthesis.contract import input_limits
    from fbwhq.synthesis.from_spec import open_loop_inputs, targets_from_spec

    m = load_model(case)
    spec = load_spec("mil-f-8785c")
    cls, cat = resolve_class_category(m, None, None)
    _, oli = open_loop_inputs(m, spec, cls, cat)
    tg, _ = _applicable_targets(targets_from_spec(spec, cls, cat, 1, margin=margin, **oli),
                                checks.expected_modes(m.states), spec)
    return m, tg, input_limits(m)


def _answer(r):
    d = r.details
    return {"gains": d.gains, "status": d.status, "ok": d.ok, "violations": list(d.violations),
            "margin_ok": d.margin_ok, "iterations": d.iterations, "start": d.start, "starts": d.starts, "history": d.history,
            "result": (r.status, list(r.violations), list(r.notes), r.ok)}


def against():
    import importlib.util
    import subprocess
    import tempfile

    rev = sys.argv[2]
    rep = int(sys.argv[3]) if len(sys.argv) > 3 else 5
    cases = sys.argv[4].split(",") if len(sys.argv) > 4 else ALL_CASES
    root = os.path.join(os.path.dirname(__file__), "..")
    src = subprocess.run(["git", "-C", root, "show", f"{rev}:src/fbwhq/synthesis/structured.py"], check=True,
                         capture_output=True, text=True).stdout
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(src)
    spec = importlib.util.spec_from_file_location("fbwhq.synthesis._structured_before", f.name)
    old = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = old
    spec.loader.exec_module(old)
    os.unlink(f.name)
    print(f"load average {os.getloadavg()}; before = structured.py of {rev}, after = the tree's")
    print("| case | CPU before [s] | CPU after [s] | ratio | wall before [s] | wall after [s] | ratio |")
    print("|---|---|---|---|---|---|---|")
    worst, sums = 0.0, [0.0, 0.0, 0.0, 0.0]
    for case in cases:
        cid, _, mg = case.partition("@")
        m, tg, lim = _design_problem(cid, float(mg) if mg else 0.2)
        a, b = _answer(old.run(m, tg, lim)), _answer(st.run(m, tg, lim))  # (start-gain memos warm from here on)
        for g in a["gains"]:
            if a["gains"][g] != b["gains"][g]:
                worst = max(worst, abs(a["gains"][g] - b["gains"][g]) / max(abs(a["gains"][g]), 1e-300))
        if a != b:
            sys.exit(f"{case}: the answers differ")
        cb, ca, wb, wa = [], [], [], []
        for _ in range(rep):
            for fn, cl, wl in ((old.run, cb, wb), (st.run, ca, wa)):
                c0, w0 = time.process_time(), time.perf_counter()
                fn(m, tg, lim)
                cl.append(time.process_time() - c0)
                wl.append(time.perf_counter() - w0)
        row = [statistics.median(x) for x in (cb, ca, wb, wa)]
        sums = [x + y for x, y in zip(sums, row)]
        print(f"| {case} | {row[0]:.3f} | {row[1]:.3f} | {row[0] / row[1]:.2f} | {row[2]:.3f} | {row[3]:.3f} | "
              f"{row[2] / row[3]:.2f} |", flush=True)
    print(f"| sum | {sums[0]:.3f} | {sums[1]:.3f} | {sums[0] / sums[1]:.2f} | {sums[2]:.3f} | {sums[3]:.3f} | "
          f"{sums[2] / sums[3]:.2f} |")
    print(f"largest relative gain difference: {worst:.3g}")
    # cold: the start gains (place_modes, lqr_design) computed in the first call, as in a campaign's first attempt
    cold = [0.0, 0.0]
    for case in cases:
        cid, _, mg = case.partition("@")
        m, tg, lim = _design_problem(cid, float(mg) if mg else 0.2)
        for i, mod in enumerate((old, st)):
            mod._START_CACHE.clear()
            c0 = time.process_time()
            mod.run(m, tg, lim)
            cold[i] += time.process_time() - c0
    print(f"cold (start-gain memos cleared before each call), CPU seconds over the cases: before {cold[0]:.2f}, "
          f"after {cold[1]:.2f}, ratio {cold[0] / cold[1]:.2f}")
    print(f"load average {os.getloadavg()}")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "overhead":
        main()
    elif len(sys.argv) > 2 and sys.argv[1] == "against":
        against()
    else:
        seed_cases()
