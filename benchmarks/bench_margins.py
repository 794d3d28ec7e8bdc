"""Per-call time of `fbwhq.loops.margins.multiloop_disk_margin`: the sweep before (the Osborne screen of
commit abc4462, loaded from git) against the branch-and-bound sweep now, in one process, alternately.

Loops: the first loop each design gates (``design(load_model(case), "level1", method=m, checks=False)``).
Per loop: the median of REPEATS calls of each, alternating old/new; the number of ``_mu_upper`` calls of each;
the largest relative difference of alpha, frequency, mu bounds and worst perturbation between them and against
the reference sweep (every frequency optimised, ``FAST_SWEEP = False``; once per loop). Then the non-robust
``design(load_model("1g"), "level1")`` (auto: structured, place, lqr) with the old and the new function, alternately.

Run: ``PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_margins.py`` -> benchmarks/results/margins.md
"""

import importlib.util
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import fbwhq.loops.margins as mg
from fbwhq.design import design
from fbwhq.model import load_model

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "abc4462"
REPEATS = 5
LOOPS = (("1g", "place"), ("1g", "lqr"), ("1g", "structured"), ("2e", "lqr"), ("1a", "structured"), ("1d", "lqr"))


def _old_module():
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{BEFORE}:src/fbwhq/loops/margins.py"], check=True,
                         capture_output=True, text=True).stdout
    path = Path("/tmp") / f"fbwhq_margins_{BEFORE}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("fbwhq.loops._margins_before", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def _loop(case, method):
    caught = []
    orig = mg.multiloop_disk_margin

    def spy(loop, **kw):
        caught.append(loop)
        return orig(loop, **kw)

    mg.multiloop_disk_margin = spy
    try:
        design(load_model(case), "level1", method=method, checks=False)
    finally:
        mg.multiloop_disk_margin = orig
    return caught[0]


def _counted(mod, loop, fn=None):
    """``(result, seconds, _mu_upper calls)`` of ``mod.multiloop_disk_margin`` (or ``fn``) on ``loop``."""
    fn = fn or mod.multiloop_disk_margin
    n = [0]
    orig = mod._mu_upper

    def f(*a, **k):
        n[0] += 1
        return orig(*a, **k)

    mod._mu_upper = f
    try:
        t = time.perf_counter()
        r = fn(loop)
        return r, time.perf_counter() - t, n[0]
    finally:
        mod._mu_upper = orig


def _diff(a, b):
    if a["frequency"] is None or b["frequency"] is None:
        return 0.0 if a["alpha"] == b["alpha"] else float("inf")
    v = [abs(a[k] - b[k]) / max(abs(b[k]), 1e-300) for k in ("alpha", "frequency", "mu_upper", "mu_lower")]
    pa, pb = a["worst_perturbation"], b["worst_perturbation"]
    v += [abs(x - y) / abs(y) for x, y in zip(pa["gain_factor"], pb["gain_factor"])]
    v += [abs(x - y) / 180.0 for x, y in zip(pa["phase_deg"], pb["phase_deg"])]
    return max(v)


def _slack(loop):
    """How far above the best bound known is the simplex's value: max over the grid of
    ``v_i / min_j sigma_max(D_j M_i D_j^-1) - 1`` with ``v_i, D_j`` the optimised bounds and D's of every frequency
    (what SCREEN_SLACK must cover)."""
    import numpy as np

    Acl = loop.closed_loop()
    lo, hi = mg.frequency_range(loop.A, Acl)
    w = mg._grid(loop.A, lo, hi, n=600)
    if mg._finite_dc(loop.A):
        w = np.concatenate([[0.0], w])
    eye = np.eye(loop.n_inputs)
    Mw = np.linalg.inv(eye[None] + mg.freqresp(loop.A, loop.B, loop.C, loop.D, w)) - eye[None] / 2
    res = [mg._mu_upper(M) for M in Mw]
    v = np.array([r[0] for r in res])
    bound = np.min([mg._sigma_scaled(Mw, r[1]) for r in res], axis=0)
    return float(np.max(v / bound - 1))


def main():
    old = _old_module()
    load0 = os.getloadavg()[0]
    rows = []
    slack = {}
    for case, method in LOOPS:
        loop = _loop(case, method)
        slack[case, method] = _slack(loop)
        _counted(mg, loop)  # warm (imports)
        t_old, t_new = [], []
        for _ in range(REPEATS):
            r_old, dt, n_old = _counted(old, loop)
            t_old.append(dt)
            r_new, dt, n_new = _counted(mg, loop)
            t_new.append(dt)
        mg.FAST_SWEEP = False
        try:
            r_ref, t_ref, n_ref = _counted(mg, loop)
        finally:
            mg.FAST_SWEEP = True
        rows.append((case, method, r_new["alpha"], r_new["frequency"], statistics.median(t_old), n_old,
                     statistics.median(t_new), n_new, t_ref, n_ref, _diff(r_new, r_old), _diff(r_new, r_ref)))
        print(rows[-1], flush=True)
    # the whole non-robust design of 1g, old and new multi-loop margin alternately
    t_design = {"old": [], "new": []}
    new_fn = mg.multiloop_disk_margin
    kept = {}
    for _ in range(2):
        for name, fn in (("old", old.multiloop_disk_margin), ("new", new_fn)):
            mg.multiloop_disk_margin = fn
            try:
                t = time.perf_counter()
                res = design(load_model("1g"), "level1")
                t_design[name].append(time.perf_counter() - t)
            finally:
                mg.multiloop_disk_margin = new_fn
            kept.setdefault(name, set()).add(res.method)
        print(t_design, flush=True)
    # every multi-loop margin the non-robust design of each bundled case computes: old, new and reference
    from fbwhq.model import list_cases

    cases = [c["id"] for c in list_cases() if len(c["id"]) == 2]
    tot = {"old": 0.0, "new": 0.0, "ref": 0.0}
    count = {"loops": 0, "equal_ref": 0, "equal_old": 0}
    worst = [0.0, 0.0]

    def spy(loop, **kw):
        r_old, dt, _ = _counted(old, loop)
        tot["old"] += dt
        r_new, dt, _ = _counted(mg, loop, new_fn)   # (mg.multiloop_disk_margin is this spy)
        tot["new"] += dt
        mg.FAST_SWEEP = False
        try:
            r_ref, dt, _ = _counted(mg, loop, new_fn)
        finally:
            mg.FAST_SWEEP = True
        tot["ref"] += dt
        count["loops"] += 1
        count["equal_ref"] += r_new == r_ref
        count["equal_old"] += r_new == r_old
        worst[0] = max(worst[0], _diff(r_new, r_old))
        worst[1] = max(worst[1], _diff(r_new, r_ref))
        return r_new

    mg.multiloop_disk_margin = spy
    try:
        for case in cases:
            design(load_model(case), "level1")
            print(case, count, tot, flush=True)
    finally:
        mg.multiloop_disk_margin = new_fn
    load1 = os.getloadavg()[0]
    out = ["# Multi-loop disk margin: the frequency sweep before and after", "",
           f"Written by `benchmarks/bench_margins.py` ({time.strftime('%Y-%m-%dT%H:%M:%S', time.gmtime())} UTC, "
           f"load average {load0:.1f} -> {load1:.1f}, 2 shared cores: compare ratios). Before: the Osborne screen of "
           f"commit {BEFORE} (sigma_max order, optimised bound where the screen exceeds the running maximum). After: "
           "branch and bound (every optimised D bounds the whole grid; a simplex stops once below the running "
           "maximum). Reference: every frequency optimised (`FAST_SWEEP = False`, one call).", "",
           f"Median of {REPEATS} calls each, old and new alternately, in one process; `calls` = `_mu_upper` calls "
           "(sweep + frequency refinement).", "",
           "| loop | alpha | frequency [rad/s] | before [s] | calls | after [s] | calls | ratio | reference [s] | "
           "calls | max rel. diff after vs before | after vs reference |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for case, method, a, w, to, no, tn, nn, tr, nr, dold, dref in rows:
        out.append(f"| {case} {method} | {a:.6g} | {w if w is None else f'{w:.4g}'} | {to:.3f} | {no} | {tn:.3f} | "
                   f"{nn} | {to / tn:.1f}x | {tr:.3f} | {nr} | {dold:.1e} | {dref:.1e} |")
    out += ["", "The screening slack (`SCREEN_SLACK` = 1e-9) covers the simplex stopping above the true minimum. "
            "Largest `v_i / min_j sigma_max(D_j M_i D_j^-1) - 1` over the grid (v_i, D_j: the optimised bound and D of "
            "every frequency): " + ", ".join(f"{c} {m} {x:.1e}" for (c, m), x in slack.items()) + "."]
    mo, mn = statistics.median(t_design["old"]), statistics.median(t_design["new"])
    out += ["", f"`design(load_model(\"1g\"), \"level1\")` (non-robust, auto), the old and the new "
            f"`multiloop_disk_margin` alternately, 2 runs each: before {mo:.2f} s "
            f"({', '.join(f'{x:.2f}' for x in t_design['old'])}), after {mn:.2f} s "
            f"({', '.join(f'{x:.2f}' for x in t_design['new'])}), saved {mo - mn:.2f} s; kept method "
            f"{sorted(kept['old'])} before, {sorted(kept['new'])} after.", "",
            f"Every multi-loop margin of the non-robust `design(load_model(case), \"level1\")` of the {len(cases)} "
            f"bundled cases ({', '.join(cases)}): {count['loops']} loops; the whole result dict equal to the "
            f"reference's in {count['equal_ref']}, to the old sweep's in {count['equal_old']} (largest relative "
            f"difference {worst[1]:.1e} and {worst[0]:.1e}); total per-call time before {tot['old']:.2f} s, after "
            f"{tot['new']:.2f} s ({tot['old'] / tot['new']:.1f}x), reference {tot['ref']:.2f} s.", ""]
    (ROOT / "benchmarks" / "results" / "margins.md").write_text("\n".join(out))
    print("\n".join(out))


if __name__ == "__main__":
    main()
