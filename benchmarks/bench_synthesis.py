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


if __name__ == "__main__":
    main()
