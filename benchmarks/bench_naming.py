"""Mode naming and the target check: the fast path against the reference path, in one process.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_naming.py [--repeats R] [--design]

Fast path: participation from one ``scipy.linalg.eig(A, left=True, right=True)`` (kappa <= 1e4, no
cluster of coincident roots), ``satisfied`` from the roots only. Reference path: the Schur/Sylvester
projector for every group, ``satisfied`` through full ``Mode`` objects (the code before the change, kept
as private functions: ``_identify_reference``, ``_closed_loop_modes_reference``, ``_satisfied_reference``).
The two are called alternately; each cell is the median over R repeats of the mean of N calls.
``--design`` also times ``fbwhq.design.design(load_model("2e"))`` (robust=False, what ``report --all
--design`` runs) with the reference namer patched in and without, alternately, and checks the two
results are the same. ``--baseline DIR`` adds the code before the change, imported in the same process as a second package
``fbwhq_base`` (made by ``git archive 9ed6903 src/fbwhq | tar -x -C DIR && mv DIR/src/fbwhq DIR/fbwhq_base``).
Prints a markdown table (benchmarks/results/naming.md).

Session 5 (helper "namer"; DIR then holds main at 086c319): ``--robust --baseline DIR`` times the namer on the 200
robustness samples of 2e and 1a (main one loop at a time; this tree one at a time and together,
``fbwhq.core.naming._closed_loop_groups_many``) and the whole ``checks.robust_verdicts`` of both trees;
``--campaign --baseline DIR`` records every ``_closed_loop_groups`` call of the 18 bundled robust designs and
names each by both trees (compared, then timed per kind of call).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

from fbwhq.core import modes as core_modes
from fbwhq.core import naming as core_naming
from fbwhq.core.modes import _identify_reference, identify
from fbwhq.core.naming import _closed_loop_modes_reference, closed_loop_modes
from fbwhq.criteria import load_spec
from fbwhq.grading import resolve_class_category
from fbwhq.model import load_model
from fbwhq.synthesis import structured as st
from fbwhq.synthesis import targets as tmod
from fbwhq.synthesis.from_spec import open_loop_inputs, targets_from_spec
from fbwhq.synthesis.lqr import lqr_design


def per_call(f, n):
    t0 = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - t0) / n


def timed(fs, n, repeats):
    """Median per-call time of each function, the functions called in turn in each repeat."""
    t = [[] for _ in fs]
    for _ in range(repeats):
        for i, f in enumerate(fs):
            t[i].append(per_call(f, n))
    return [statistics.median(x) for x in t]


def _inputs():
    m = load_model("2e")
    spec = load_spec("mil-f-8785c")
    cls, cat = resolve_class_category(m, None, None)
    _, oli = open_loop_inputs(m, spec, cls, cat)
    tg, _ = targets_from_spec(spec, cls, cat, 1, margin=0.05, **oli)
    K = lqr_design(m, m.B, None, tg, inputs=m.inputs, demand=False).K
    A8 = np.asarray(m.A - m.B @ K, float)
    arch = st.default_architecture(m.B, m.states, m.inputs, m.condition.speed)
    loop = st._Loop(m.A, m.B, m.states, m.inputs, arch)
    k = np.random.default_rng(5).normal(0.0, 0.5, loop.E.shape[0])
    A14 = loop.A_cl(k)
    lon = [m.index(s) for s in ("u", "w", "q", "theta")]
    return m, tg, A8, list(m.states), A14, loop.names, np.asarray(m.A, float)[np.ix_(lon, lon)]


class _SchurParticipation(core_modes.Participation):
    """The reference participation wherever the caller did not pass its own eigenvectors."""

    def __init__(self, A, *, eig=None, schur=False):
        super().__init__(A, eig=eig, schur=True if eig is None else schur)


def _reference_roots(A, states):
    modes, notes = closed_loop_modes(A, states, return_notes=True)
    return {k: v.eigenvalues for k, v in modes.items()}, notes


def _design_pair(repeats):
    from fbwhq.design import design

    m = load_model("2e")
    fast_t, ref_t, out = [], [], {}
    orig = (core_modes.Participation, core_naming.Participation, tmod._named_roots)
    for _ in range(repeats):
        for which in ("reference", "fast"):
            if which == "reference":
                core_modes.Participation = core_naming.Participation = _SchurParticipation
                tmod._named_roots = _reference_roots
            try:
                t0 = time.perf_counter()
                res = design(m, "level1")
                dt = time.perf_counter() - t0
            finally:
                core_modes.Participation, core_naming.Participation, tmod._named_roots = orig
            (ref_t if which == "reference" else fast_t).append(dt)
            d = res.to_dict()
            d.pop("seconds", None)
            out[which] = d
    return statistics.median(ref_t), statistics.median(fast_t), out


def _largest_rel_diff(a, b, path=""):
    """Largest relative difference between numbers of two JSON-like trees; raises on any other difference."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), path
        return max([_largest_rel_diff(a[k], b[k], f"{path}.{k}") for k in a if k not in ("seconds", "timings")] + [0.0])
    if isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), path
        return max([_largest_rel_diff(x, y, f"{path}[{i}]") for i, (x, y) in enumerate(zip(a, b))] + [0.0])
    if isinstance(a, float) and isinstance(b, float):
        if a == b or (np.isnan(a) and np.isnan(b)):
            return 0.0
        return abs(a - b) / max(abs(a), abs(b))
    assert a == b, (path, a, b)
    return 0.0


def _robust_setup(pkg, case, method="lqr"):
    """``(model, spec, cls, cat, limits, controller, A, B)`` of ``case`` designed by ``method`` with package ``pkg``
    (``fbwhq`` or the baseline copy) and the 200 robustness samples of the design (seed and size of the check)."""
    import importlib

    load_model_ = importlib.import_module(f"{pkg}.model").load_model
    spec = importlib.import_module(f"{pkg}.criteria").load_spec("mil-f-8785c")
    cls, cat = importlib.import_module(f"{pkg}.grading").resolve_class_category(load_model_(case), None, None)
    fs = importlib.import_module(f"{pkg}.synthesis.from_spec")
    m = load_model_(case)
    _, oli = fs.open_loop_inputs(m, spec, cls, cat)
    tg, _ = fs.targets_from_spec(spec, cls, cat, 1, margin=0.2, **oli)
    lim = importlib.import_module(f"{pkg}.synthesis.contract").input_limits(m)
    ctl = importlib.import_module(f"{pkg}.synthesis.registry").get_method(method)(m, tg, lim).controller
    rb = importlib.import_module(f"{pkg}.loops.robustness")
    ch = importlib.import_module(f"{pkg}.design.checks")
    A, B, _ = rb.uncertainty_from_model(m, rel=0.2).sample(ch.N_ROBUST, seed=rb.DEFAULT_SEED)
    return m, spec, cls, cat, lim, ctl, A, B


def robust_rows(base_dir, repeats):
    """The namer on the robustness samples of 2e and 1a (LQR designs): main's namer (``--baseline``) one loop at a
    time, this tree's one at a time and together (``_closed_loop_groups_many``), and the whole
    ``checks.robust_verdicts`` of main and of this tree; every timing alternated, medians of ``repeats``."""
    import sys

    from fbwhq.core.naming import _closed_loop_groups, _closed_loop_groups_many
    from fbwhq.design import checks

    sys.path.insert(0, base_dir)
    import importlib

    b_naming = importlib.import_module("fbwhq_base.core.naming")
    b_checks = importlib.import_module("fbwhq_base.design.checks")  # (the package face makes .design a function)

    out = []
    for case in ("2e", "1a"):
        m, spec, cls, cat, lim, ctl, A, B = _robust_setup("fbwhq", case)
        bm = _robust_setup("fbwhq_base", case)
        loops = []
        for i in range(len(A)):
            lp, _ = checks.aircraft_loop(m.replace(A=A[i], B=B[i]), ctl, lim)
            loops.append((lp.closed_loop(), list(lp.states)))
        eigs = checks._eig_stack(np.array([x[0] for x in loops]))
        items = [(X, nm, e) for (X, nm), e in zip(loops, eigs)]
        worst = 0.0
        for (X, nm, e), g in zip(items, _closed_loop_groups_many(items)):
            b = b_naming._closed_loop_groups(X, nm, eig=e, schur=False)
            assert (g["airframe"], g["augmented"], g["notes"]) == (b["airframe"], b["augmented"], b["notes"])
            for idx in list(g["airframe"].values()) + list(g["augmented"].values()):
                worst = max(worst, float(np.max(np.abs(g["part"](idx) - b["part"](idx)))))
        fs = [lambda: [b_naming._closed_loop_groups(X, nm, eig=e, schur=False) for X, nm, e in items],
              lambda: [_closed_loop_groups(X, nm, eig=e, schur=False) for X, nm, e in items],
              lambda: _closed_loop_groups_many(items),
              lambda: b_checks.robust_verdicts(bm[0], bm[5], bm[4], bm[1], bm[2], bm[3], 1, bm[6], bm[7]),
              lambda: checks.robust_verdicts(m, ctl, lim, spec, cls, cat, 1, A, B)]
        va, vb = fs[3](), fs[4]()
        assert [(v.passed, v.checks) for v in va] == [(v.passed, v.checks) for v in vb]
        ts = timed(fs, 1, repeats)
        out.append((case, len(items), items[0][0].shape[0], worst, ts))
    return out


def campaign_rows(base_dir, repeats, cases=None):
    """Every ``_closed_loop_groups`` call of the 18 bundled robust designs (``design(..., robust=True,
    cg_partner=...)``, as ``report --all --design`` runs them) recorded, then each recorded call named by main's
    namer (``--baseline``) and by this tree's, compared (groups, names, notes, reasons, every participation: the
    largest difference is returned) and timed per kind of call, alternated, medians of ``repeats``."""
    import importlib
    import sys

    from fbwhq.core import naming as nn
    from fbwhq.design import design
    from fbwhq.model import list_cases
    from fbwhq.seed.cases import cg_partner

    sys.path.insert(0, base_dir)
    bn = importlib.import_module("fbwhq_base.core.naming")
    rec, orig = [], nn._closed_loop_groups

    def spy(A_cl, state_names, *, eig=None, schur, cluster_rule=True, **kw):
        rec.append((np.array(A_cl, float), tuple(state_names), None if eig is None else tuple(map(np.array, eig)),
                    schur, cluster_rule))
        return orig(A_cl, state_names, eig=eig, schur=schur, cluster_rule=cluster_rule, **kw)

    ids = cases or [c["id"] for c in list_cases() if c["id"][0] in "12"]
    nn._closed_loop_groups = spy
    many_orig = nn._closed_loop_groups_many
    nn._closed_loop_groups_many = lambda items, cluster_rule=True: [
        _call(spy, A, names, eig, cluster_rule) for A, names, eig in items]
    try:
        for case in ids:
            m = load_model(case)
            design(m, target="level1", method="auto", cg_partner=cg_partner(m), robust=True)
    finally:
        nn._closed_loop_groups, nn._closed_loop_groups_many = orig, many_orig
    worst = 0.0
    for A, names, eig, schur, cr in rec:
        a = nn._closed_loop_groups(A, names, eig=eig, schur=schur, cluster_rule=cr)
        b = bn._closed_loop_groups(A, names, eig=eig, schur=schur, cluster_rule=cr)
        assert np.array_equal(a["eigenvalues"], b["eigenvalues"])
        assert [a[k] for k in ("airframe", "augmented", "notes", "ambiguous", "unidentified")] == [
            b[k] for k in ("airframe", "augmented", "notes", "ambiguous", "unidentified")]
        for idx in list(a["airframe"].values()) + list(a["augmented"].values()):
            worst = max(worst, float(np.max(np.abs(a["part"](idx) - b["part"](idx)))))
    kinds = {"caller's eigenvectors, cluster rule (checks)": (True, False, True),
             "caller's eigenvectors, kappa only (structured SQP)": (True, False, False),
             "own eigen-decomposition": (False, False, True)}
    out = []
    for label, kind in kinds.items():
        calls = [r for r in rec if (r[2] is not None, r[3], r[4]) == kind]
        if not calls:
            continue
        fs = [lambda f=f: [f(A, nm, eig=e, schur=sc, cluster_rule=cr) for A, nm, e, sc, cr in calls]
              for f in (bn._closed_loop_groups, nn._closed_loop_groups)]
        tb, tn = timed(fs, 1, repeats)
        out.append((label, len(calls), tb / len(calls), tn / len(calls)))
    return len(ids), len(rec), worst, out


def _call(f, A, names, eig, cluster_rule):
    try:
        return f(A, names, eig=eig, schur=False, cluster_rule=cluster_rule)
    except Exception as err:  # noqa: BLE001 -- as _closed_loop_groups_many returns it
        return err


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--design", action="store_true")
    ap.add_argument("--baseline", default=None)
    ap.add_argument("--robust", action="store_true", help="only the robustness-sample rows (needs --baseline)")
    ap.add_argument("--campaign", action="store_true",
                    help="only the recorded namer calls of the 18 robust designs (needs --baseline)")
    args = ap.parse_args()
    if args.campaign:
        n_cases, n_calls, worst, rows = campaign_rows(args.baseline, args.repeats)
        print(f"{n_cases} robust designs, {n_calls} recorded _closed_loop_groups calls; every one the same groups, "
              f"names, notes and reasons as main; largest participation difference {worst:.3g}; load average "
              f"{os.getloadavg()[0]:.2f}; medians of {args.repeats} repeats, alternated\n")
        print("| kind of call | calls | main [us/call] | now [us/call] | main / now |")
        print("|---|---|---|---|---|")
        for label, n, tb, tn in rows:
            print(f"| {label} | {n} | {tb * 1e6:.0f} | {tn * 1e6:.0f} | {tb / tn:.2f}x |")
        return
    if args.robust:
        load0 = os.getloadavg()
        rows = robust_rows(args.baseline, args.repeats)
        print(f"load average before {load0[0]:.2f} / after {os.getloadavg()[0]:.2f} (1 min); OPENBLAS_NUM_THREADS="
              f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}; medians of {args.repeats} repeats, calls alternated\n")
        print("| case (LQR), samples x states | main: one by one [ms] | one by one [ms] | together [ms] | "
              "main / together | robust_verdicts main [ms] | now [ms] | ratio | largest participation difference |")
        print("|---|---|---|---|---|---|---|---|---|")
        for case, n, k, worst, (tb, t1, tm, vb, vn) in rows:
            print(f"| {case}, {n} x {k} | {tb * 1e3:.1f} | {t1 * 1e3:.1f} | {tm * 1e3:.1f} | {tb / tm:.2f}x | "
                  f"{vb * 1e3:.0f} | {vn * 1e3:.0f} | {vb / vn:.2f}x | {worst:.3g} |")
        return
    base = None
    if args.baseline:
        import sys

        sys.path.insert(0, args.baseline)
        import fbwhq_base.core.modes as b_modes
        import fbwhq_base.core.naming as b_naming
        import fbwhq_base.synthesis.targets as b_targets

        base = (b_modes, b_naming, b_targets)
    load0 = os.getloadavg()
    m, tg, A8, s8, A14, s14, A4 = _inputs()
    R = args.repeats
    L4 = ["u", "w", "q", "theta"]
    bm, bn, bt = base if base else (None, None, None)
    rows = [
        ("closed_loop_modes, 8x8 LQR closed loop (2e)", lambda: closed_loop_modes(A8, s8),
         lambda: _closed_loop_modes_reference(A8, s8), base and (lambda: bn.closed_loop_modes(A8, s8)), 200),
        (f"closed_loop_modes, {A14.shape[0]}-state closed loop with actuators + washout (2e)",
         lambda: closed_loop_modes(A14, s14), lambda: _closed_loop_modes_reference(A14, s14),
         base and (lambda: bn.closed_loop_modes(A14, s14)), 100),
        ("identify, 8x8 open loop (2e)", lambda: identify(m.A, s8), lambda: _identify_reference(m.A, s8),
         base and (lambda: bm.identify(m.A, s8)), 200),
        ("identify, 4x4 longitudinal half (2e)", lambda: identify(A4, L4), lambda: _identify_reference(A4, L4),
         base and (lambda: bm.identify(A4, L4)), 400),
        ("satisfied (use_margin), 8x8 LQR closed loop (2e)", lambda: tmod.satisfied(A8, s8, tg, use_margin=True),
         lambda: tmod._satisfied_reference(A8, s8, tg, use_margin=True),
         base and (lambda: bt.satisfied(A8, s8, tg, use_margin=True)), 200),
        (f"satisfied, {A14.shape[0]}-state closed loop (2e)", lambda: tmod.satisfied(A14, s14, tg),
         lambda: tmod._satisfied_reference(A14, s14, tg), base and (lambda: bt.satisfied(A14, s14, tg)), 100),
    ]
    for _, f, r, o, _n in rows:  # the paths answer the same here
        for b in [r()] + ([o()] if o else []):
            a = f()
            if isinstance(a, tuple) and isinstance(a[0], bool):  # satisfied: (ok, violations)
                assert a == b
            else:  # names (and, for identify, the reasons of the modes not identified)
                assert (list(a[0]), a[1]) == (list(b[0]), b[1]) if isinstance(a, tuple) else list(a) == list(b)
    table = []
    for label, f, r, o, n in rows:
        fs = [f, r] + ([o] if o else [])
        for g in fs:
            g()
        ts = timed(fs, n, R)
        table.append((label, ts))
    load1 = os.getloadavg()
    print(f"load average before {load0[0]:.2f} / after {load1[0]:.2f} (1 min); OPENBLAS_NUM_THREADS="
          f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}; medians of {R} repeats, calls alternated\n")
    if base:
        print("| call | baseline (--baseline) [ms] | reference path [ms] | fast [ms] | baseline / fast | reference / fast |")
        print("|---|---|---|---|---|---|")
        for label, (tf, tr, to) in table:
            print(f"| {label} | {to * 1e3:.3f} | {tr * 1e3:.3f} | {tf * 1e3:.3f} | {to / tf:.1f}x | {tr / tf:.1f}x |")
    else:
        print("| call | reference path [ms] | fast [ms] | reference / fast |")
        print("|---|---|---|---|")
        for label, (tf, tr) in table:
            print(f"| {label} | {tr * 1e3:.3f} | {tf * 1e3:.3f} | {tr / tf:.1f}x |")
    if args.design:
        tr, tf, out = _design_pair(3)
        d = _largest_rel_diff(out["reference"], out["fast"])
        print(f"\ndesign(2e, level1), robust=False, medians of 3 alternated: reference namer patched in "
              f"{tr * 1e3:.0f} ms, fast {tf * 1e3:.0f} ms, {tr / tf:.2f}x")
        print(f"\ndesign results identical apart from numbers; largest relative difference of a number: {d:.3g}")
        print(f"load average after the designs {os.getloadavg()[0]:.2f}")
        print(json.dumps({"design_same_method": out["fast"].get("method") == out["reference"].get("method")}))


if __name__ == "__main__":
    main()
