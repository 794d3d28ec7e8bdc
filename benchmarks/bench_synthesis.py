"""Per-method synthesis times before/after the session-4 synthesis fast paths, in one process, on every seed case.

    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_synthesis.py OUT.json [CASE,CASE,...]

"before" is the reference computation kept beside each fast path, run alternately with it in the same process:
* lqr: ``lqr._lqr_design_reference`` (``control.lqr`` + ``satisfied`` at every visit of every weight set) vs
  ``lqr_design`` (scipy CARE inside the search, each weight set solved once, the answer's K by ``control.lqr``),
  with the ``lqr`` method's options (the case's deflection limits as Bryson input scales, peak demand on);
* structured (the registry's ``structured``, washout 1 s, memo emptied first): the old start computation
  (``place_modes`` + the reference LQR search, passed as ``initial`` so that the memo is not used, plus the final ``satisfied`` the old code
  repeated) vs the new one (``_start_gain``, cold memo);
* robust washouts (what robust design runs after the nominal structured design: washout 0.5 s and 2 s): each
  from scratch (before) vs from the memo the nominal design filled (after);
* place and lmi: unchanged code, timed once for the table.
Each pair is checked for the same answer (gains <= 1e-9 relative, ok, violations). Not a test; results:
benchmarks/results/synthesis.md.

``--lqr`` (session 5): the ``lqr`` method of this tree against the ``lqr.py`` of an earlier revision (see
``LQR_USAGE``; ``python benchmarks/bench_synthesis.py --lqr`` prints it).
"""
import json
import os
import sys
import time

import numpy as np

from fbwhq import load_model
from fbwhq.criteria import load_spec
from fbwhq.grading import resolve_class_category
from fbwhq.synthesis import lqr as lq
from fbwhq.synthesis import structured as st
from fbwhq.synthesis.contract import DEFAULT_DEFLECTION, input_limits
from fbwhq.synthesis.from_spec import open_loop_inputs, targets_from_spec
from fbwhq.synthesis.place import place_modes
from fbwhq.synthesis.registry import get_method
from fbwhq.synthesis.targets import satisfied

CASES = ["1a", "1b", "1c", "1d", "1e", "1f", "1g", "1h", "1i", "1j", "2a", "2b", "2c", "2d", "2e", "2f", "2g", "2h"]


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def timed(f, *a, **k):
    t0 = time.perf_counter()
    r = f(*a, **k)
    return r, time.perf_counter() - t0


def structured_before(m, tg, lim, **opts):
    A, B, states, inputs, V = m.A, m.B, list(m.states), list(m.inputs), m.condition.speed
    initial = {"place": place_modes(A, B, states, tg).K,
               "lqr": lq._lqr_design_reference(A, B, states, tg, inputs=inputs, speed=V, demand=False).K}
    r = get_method("structured")(m, tg, lim, initial=initial, **opts)
    satisfied(r.details.A_cl, r.details.state_names, tg)  # the old code's repeated final check
    return r


def structured_after(m, tg, lim, clear=True, **opts):
    if clear:
        st._START_CACHE.clear()
    return get_method("structured")(m, tg, lim, **opts)


def same_structured(a, b):
    ga, gb = a.details.gains, b.details.gains
    return {"d_gain_rel": rel(list(ga.values()), list(gb.values())) if list(ga) == list(gb) else None,
            "same": list(ga) == list(gb) and a.ok == b.ok and list(a.violations) == list(b.violations)}


def main():
    out_path = sys.argv[1]
    cases = sys.argv[2].split(",") if len(sys.argv) > 2 else CASES
    import control  # noqa: F401  -- imported once up front: its import is not a method's time

    spec = load_spec("mil-f-8785c")
    out = {"load_before": os.getloadavg(), "cases": {}}
    for i, c in enumerate(cases):
        m = load_model(c)
        cls, cat = resolve_class_category(m, None, None)
        _, oli = open_loop_inputs(m, spec, cls, cat)
        tg, _ = targets_from_spec(spec, cls, cat, 1, margin=0.2, **oli)
        lim = input_limits(m)
        kw = {"inputs": list(m.inputs), "speed": m.condition.speed,
              "input_max": lim.get("deflection_by_input") or DEFAULT_DEFLECTION}
        rec = {}
        order = (0, 1) if i % 2 == 0 else (1, 0)  # alternate which runs first
        lqr_t, lqr_r = [None, None], [None, None]
        for j in order:
            f = lq._lqr_design_reference if j == 0 else lq.lqr_design
            lqr_r[j], lqr_t[j] = timed(f, m.A, m.B, list(m.states), tg, **kw)
        rec["lqr"] = {"before": lqr_t[0], "after": lqr_t[1], "d_K_rel": rel(lqr_r[1].K, lqr_r[0].K),
                      "same": (lqr_r[0].ok, lqr_r[0].violations, lqr_r[0].rho) == (lqr_r[1].ok, lqr_r[1].violations,
                                                                                  lqr_r[1].rho),
                      "solves_before": len(lqr_r[0].history),
                      "distinct_sets": len({tuple(h[0].values()) for h in lqr_r[0].history})}
        s_t, s_r = [None, None], [None, None]
        for j in order:
            s_r[j], s_t[j] = timed(structured_before if j == 0 else structured_after, m, tg, lim)
        rec["structured"] = {"before": s_t[0], "after": s_t[1], **same_structured(s_r[1], s_r[0])}
        # robust washouts: from scratch vs from the memo the nominal run (just above, 'after') filled
        w_t, w_same, w_d = [0.0, 0.0], True, 0.0
        structured_after(m, tg, lim)  # the nominal design fills the memo (not timed)
        for tau in (0.5, 2.0):
            a, ta = timed(structured_after, m, tg, lim, clear=False, washout_tau=tau)
            b, tb = timed(structured_before, m, tg, lim, washout_tau=tau)
            w_t[0] += tb
            w_t[1] += ta
            sm = same_structured(a, b)
            w_same &= sm["same"]
            w_d = max(w_d, sm["d_gain_rel"] or 0.0)
        rec["robust_washouts"] = {"before": w_t[0], "after": w_t[1], "d_gain_rel": w_d, "same": w_same}
        for mth in ("place", "lmi"):
            try:
                _, t = timed(get_method(mth), m, tg, lim)
                rec[mth] = {"seconds": t}
            except Exception as err:  # noqa: BLE001
                rec[mth] = {"error": f"{type(err).__name__}: {err}"}
        out["cases"][c] = rec
        print(c, {k: ({kk: (round(vv, 3) if isinstance(vv, float) else vv) for kk, vv in v.items()}) for k, v in rec.items()},
              flush=True)
    out["load_after"] = os.getloadavg()
    with open(out_path + ".tmp", "w") as fh:
        json.dump(out, fh, indent=1)
    os.replace(out_path + ".tmp", out_path)


# ----------------------------------------------------------------------------- session 5: the lqr method
LQR_USAGE = """PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_synthesis.py --lqr OUT.json [CASES] [REPS] [REV]

The registry's ``lqr`` method (``lqr.run``, as ``design()``'s ``attempt`` calls it: the case's deflection limits,
the targets of ``design()`` at margin 0.2, and 1d also at 0.1) of this tree against the same function of
``lqr.py`` at git revision REV (default 086c319, before the session-5 fast paths), imported beside it from
``git show REV:src/fbwhq/synthesis/lqr.py``; old and new alternately, medians of REPS (default 5) runs each.
Each pair is checked for the same answer (K bit-identical, violations, multipliers, history, effort)."""


def _old_lqr(rev):
    import importlib.util
    import subprocess
    import tempfile

    src = subprocess.run(["git", "show", f"{rev}:src/fbwhq/synthesis/lqr.py"], capture_output=True, text=True,
                         check=True, cwd=os.path.dirname(os.path.abspath(__file__))).stdout
    fd, path = tempfile.mkstemp(suffix="_lqr_old.py")
    with os.fdopen(fd, "w") as fh:
        fh.write(src)
    spec = importlib.util.spec_from_file_location("fbwhq.synthesis._lqr_old", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    os.unlink(path)
    return mod


def lqr_main(argv):
    import statistics

    from fbwhq.design import checks as _checks
    from fbwhq.design.orchestrate import _applicable_targets

    if not argv:
        print(LQR_USAGE)
        return
    out_path = argv[0]
    cases = argv[1].split(",") if len(argv) > 1 and argv[1] else CASES
    reps = int(argv[2]) if len(argv) > 2 else 5
    old = _old_lqr(argv[3] if len(argv) > 3 else "086c319")
    spec = load_spec("mil-f-8785c")
    runs = [(c, 0.2) for c in cases] + ([("1d", 0.1)] if "1d" in cases else [])
    out = {"load_before": os.getloadavg(), "before": argv[3] if len(argv) > 3 else "086c319", "cases": {}}
    counts = {"care": 0, "screened": 0, "screen_decided": 0, "satisfied": 0}
    screen, gain, sat = lq._RootScreen.unreachable, lq._care_gain, lq.satisfied

    def c_screen(self, A_cl):
        r = screen(self, A_cl)
        counts["screened"] += 1
        counts["screen_decided"] += bool(r)
        return r

    def c_gain(*a):
        counts["care"] += 1
        return gain(*a)

    def c_sat(*a, **k):
        counts["satisfied"] += 1
        return sat(*a, **k)

    for i, (c, mg) in enumerate(runs):
        m = load_model(c)
        cls, cat = resolve_class_category(m, None, None)
        _, oli = open_loop_inputs(m, spec, cls, cat)
        tg, _ = _applicable_targets(targets_from_spec(spec, cls, cat, 1, margin=mg, **oli),
                                    _checks.expected_modes(m.states), spec)
        lim = input_limits(m)
        t, r = {0: [], 1: []}, {}
        for k in range(reps):
            for j in ((0, 1) if (i + k) % 2 == 0 else (1, 0)):
                t0 = time.perf_counter()
                r[j] = (old.run if j == 0 else lq.run)(m, tg, lim)
                t[j].append(time.perf_counter() - t0)
        a, b = r[0].details, r[1].details
        for key in counts:
            counts[key] = 0
        lq._RootScreen.unreachable, lq._care_gain, lq.satisfied = c_screen, c_gain, c_sat
        try:
            lq.run(m, tg, lim)
        finally:
            lq._RootScreen.unreachable, lq._care_gain, lq.satisfied = screen, gain, sat
        rec = {"margin": mg, "before": statistics.median(t[0]), "after": statistics.median(t[1]),
               "speedup": statistics.median(t[0]) / statistics.median(t[1]),
               "K_bit_identical": bool(np.array_equal(a.K, b.K)), "d_K_rel": rel(b.K, a.K),
               "same": (a.ok, a.violations, a.margin_ok, a.rho, a.history, a.notes, a.effort)
               == (b.ok, b.violations, b.margin_ok, b.rho, b.history, b.notes, b.effort)
               and list(r[0].violations) == list(r[1].violations) and r[0].status == r[1].status,
               "visits": len(b.history), "distinct_sets": len({tuple(h[0].values()) for h in b.history}),
               **{f"after_{k}": v for k, v in counts.items()}}
        out["cases"][f"{c}@{mg}"] = rec
        print(f"{c} margin {mg}: before {rec['before'] * 1e3:.0f} ms, after {rec['after'] * 1e3:.0f} ms "
              f"({rec['speedup']:.2f}x), K bit-identical {rec['K_bit_identical']}, same {rec['same']}, "
              f"CARE {counts['care']}, screened {counts['screened']} (decided {counts['screen_decided']}), "
              f"satisfied {counts['satisfied']}", flush=True)
    tb = sum(v["before"] for v in out["cases"].values())
    ta = sum(v["after"] for v in out["cases"].values())
    out["total"] = {"before": tb, "after": ta, "speedup": tb / ta,
                    "largest_d_K_rel": max(v["d_K_rel"] for v in out["cases"].values())}
    out["load_after"] = os.getloadavg()
    print(f"total: before {tb:.2f} s, after {ta:.2f} s ({tb / ta:.2f}x); largest K difference "
          f"{out['total']['largest_d_K_rel']:.1e}; load {out['load_before']} -> {out['load_after']}")
    with open(out_path + ".tmp", "w") as fh:
        json.dump(out, fh, indent=1)
    os.replace(out_path + ".tmp", out_path)


# ----------------------------------------------------------------------------- session 6: the calls of the campaign
CALLS_USAGE = """PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_synthesis.py --calls OUT.json [CALLS.pkl] [REPS] [REV]

Every ``place_modes`` and ``lqr_design`` call the 18 robust designs make (``design(model, cg_partner=..., robust=True)``
as the campaign's ``_design_one`` runs it: the structured start gains and the place/lqr methods, every margin),
recorded once by wrapping the two functions (arguments and answers; kept in CALLS.pkl, default
/tmp/bench_synthesis_calls.pkl, and re-used when it exists: ~1 min to record), then replayed in one process on
this tree's ``place.py``/``lqr.py`` and on the same files at git revision REV (default 9923d4a) imported beside them
(``git show REV:src/fbwhq/synthesis/...``): old and new alternately (the first of each pair alternating), REPS
(default 5) runs of the whole set each, CPU seconds (``time.process_time``), medians; the place memo is emptied
before each new run (a campaign worker starts a design with whatever the last one left: emptied is the
conservative count). Each answer is compared with the recorded one and old with new: the largest relative K
difference over every call, and every other field (verdicts, violations, notes, records / multipliers, history,
effort)."""


def _old_module(rev, name):
    import importlib.util
    import subprocess
    import tempfile

    src = subprocess.run(["git", "show", f"{rev}:src/fbwhq/synthesis/{name}.py"], capture_output=True, text=True,
                         check=True, cwd=os.path.dirname(os.path.abspath(__file__))).stdout
    fd, path = tempfile.mkstemp(suffix=f"_{name}_old.py")
    with os.fdopen(fd, "w") as fh:
        fh.write(src)
    spec = importlib.util.spec_from_file_location(f"fbwhq.synthesis._{name}_old_{rev}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    os.unlink(path)
    return mod


def record_calls(path):
    """Run the 18 robust designs and record each place_modes / lqr_design call: (case, kind, args, answer)."""
    import copy
    import pickle

    from fbwhq.report.campaign import _design_one
    from fbwhq.seed.cases import cg_partner
    from fbwhq.synthesis import place as pl

    calls = []

    def args(A, B, states, targets, kw):
        t = (dict(targets.modes), targets.margin, targets.augmented_decay_min)  # DesignTargets holds a mappingproxy
        return (np.array(A, float), np.array(B, float), list(states), t, copy.deepcopy(kw))

    def answer(kind, r):
        return copy.deepcopy(_compare_fields(kind, r))

    fp, fl = pl.place_modes, lq.lqr_design

    def w_place(A, B, states, targets, **kw):
        a = args(A, B, states, targets, kw)
        r = fp(A, B, states, targets, **kw)
        calls.append([None, "place", a, answer("place", r)])
        return r

    def w_lqr(A, B, states, targets, **kw):
        a = args(A, B, states, targets, kw)
        r = fl(A, B, states, targets, **kw)
        calls.append([None, "lqr", a, answer("lqr", r)])
        return r

    pl.place_modes, lq.lqr_design = w_place, w_lqr
    try:
        for c in CASES:
            n0 = len(calls)
            m = load_model(c)
            _design_one(m, cg_partner(m), "level1", "auto", None, None, robust=True)
            for x in calls[n0:]:
                x[0] = c
            print(f"recorded {c}: {len(calls) - n0} calls", flush=True)
    finally:
        pl.place_modes, lq.lqr_design = fp, fl
    with open(path + ".tmp", "wb") as fh:
        pickle.dump([tuple(x) for x in calls], fh)
    os.replace(path + ".tmp", path)


def _compare(kind, r, ans):
    """(relative K difference, names of the differing fields) of one answer against a recorded one."""
    bad = []
    for k, v in ans.items():
        x = getattr(r, k)
        if k == "records":
            same = repr(x) == repr(v)
        elif isinstance(v, np.ndarray):
            same = np.array_equal(x, v)
        else:
            same = x == v
        if not same:
            bad.append(k)
    return rel(r.K, ans["K"]), bad


def calls_main(argv):
    import pickle
    import statistics

    from fbwhq.synthesis import place as pl
    from fbwhq.synthesis.targets import DesignTargets

    if not argv:
        print(CALLS_USAGE)
        return
    out_path = argv[0]
    pkl = argv[1] if len(argv) > 1 and argv[1] else "/tmp/bench_synthesis_calls.pkl"
    reps = int(argv[2]) if len(argv) > 2 else 5
    rev = argv[3] if len(argv) > 3 else "9923d4a"
    if not os.path.exists(pkl):
        record_calls(pkl)
    with open(pkl, "rb") as fh:
        raw = pickle.load(fh)
    raw = raw["calls"] if isinstance(raw, dict) else raw  # a recording with the design dicts beside the calls
    calls = [(c, k, A, B, states, DesignTargets(dict(t[0]), margin=t[1], augmented_decay_min=t[2]), kw, ans)
             for c, k, (A, B, states, t, kw), ans in raw]
    old = {"place": _old_module(rev, "place"), "lqr": _old_module(rev, "lqr")}
    new = {"place": pl, "lqr": lq}
    fn = {"place": "place_modes", "lqr": "lqr_design"}
    out = {"load_before": os.getloadavg(), "before": rev, "reps": reps, "calls": pkl, "kinds": {}}
    for kind in ("place", "lqr"):
        sel = [x for x in calls if x[1] == kind]
        f = {0: getattr(old[kind], fn[kind]), 1: getattr(new[kind], fn[kind])}
        t, res = {0: [], 1: []}, {0: None, 1: None}
        for rep in range(reps):
            for j in ((0, 1) if rep % 2 == 0 else (1, 0)):
                pl._PLACE_CACHE.clear()
                t0 = time.process_time()
                res[j] = [f[j](A, B, states, tg, **kw) for _, _, A, B, states, tg, kw, _ in sel]
                t[j].append(time.process_time() - t0)
        d_rec, d_old, bad = 0.0, 0.0, []
        for x, a, b in zip(sel, res[0], res[1]):
            d1, f1 = _compare(kind, b, x[7])
            d2, f2 = _compare(kind, b, _compare_fields(kind, a))
            d_rec, d_old = max(d_rec, d1), max(d_old, d2)
            if f1 or f2:
                bad.append((x[0], f1, f2))
        mb, ma = statistics.median(t[0]), statistics.median(t[1])
        out["kinds"][kind] = {"calls": len(sel), "before_cpu_s": t[0], "after_cpu_s": t[1], "before_median": mb,
                              "after_median": ma, "speedup": mb / ma, "largest_d_K_rel_vs_recorded": d_rec,
                              "largest_d_K_rel_vs_old": d_old, "calls_with_differing_fields": bad}
        print(f"{kind}: {len(sel)} calls, CPU before {mb:.3f} s, after {ma:.3f} s ({mb / ma:.2f}x; runs "
              f"{[round(v, 3) for v in t[0]]} / {[round(v, 3) for v in t[1]]}); largest relative K difference "
              f"{d_rec:.1e} (recorded), {d_old:.1e} (old); calls with a differing field: {len(bad)}", flush=True)
    out["load_after"] = os.getloadavg()
    print(f"load average {out['load_before']} -> {out['load_after']}")
    with open(out_path + ".tmp", "w") as fh:
        json.dump(out, fh, indent=1, default=str)
    os.replace(out_path + ".tmp", out_path)


_FIELDS = {"place": ("K", "poles", "ok", "violations", "margin_ok", "margin_violations", "notes", "records"),
           "lqr": ("K", "Q", "ok", "violations", "margin_ok", "notes", "rho", "effort", "history")}


def _compare_fields(kind, r):
    """The fields of a PlaceResult / LQRResult that are compared (all but the derived eigenvalues, pole error)."""
    return {k: getattr(r, k) for k in _FIELDS[kind]}


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--lqr":
        lqr_main(sys.argv[2:])
    elif len(sys.argv) > 1 and sys.argv[1] == "--calls":
        calls_main(sys.argv[2:])
    else:
        main()
