"""Issue 16: the design checks (robustness, acceptance gate, manoeuvre points) before and after, in one process.

Run by hand (not a test)::

    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_checks.py [--before REV] [--repeats 5] [--case 2e]
    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_checks.py --attempts 2e 1a 1d --before 22a9ed0

``--all-cases PICKLE`` (session 6): records the three checks' calls of all 18 robust designs once into ``PICKLE`` (the
manoeuvre's closed-loop function left out: rebuilt from the last robustness call's model, controller, limits and loop
options as each version's design builds it, ``checks.closed_loop_fn`` where it exists, else ``aircraft_loop`` per
call), or loads them when the file exists, and replays them on the before and after modules alternately (CPU seconds,
``time.process_time``, medians), with the largest relative differences and whether the gate verdicts and the
robustness and manoeuvre records are identical.

``--attempts CASE ...`` (session 5): records every ``orchestrate._evaluate`` call of the robust designs and their final
checks (step responses, limit checks), and replays them on the before and after modules alternately (per attempt,
per method, in all; the largest relative difference of the assessments). Without it:

1. designs the case as ``fbwhq design CASE --target level1`` does (robust design, the c.g. partner) and records
   the arguments of every call of ``checks.robustness``, ``checks.gate_of`` and ``checks.manoeuvre``;
2. loads the *before* versions of the changed modules (``git show REV:src/fbwhq/...``: design/checks.py,
   loops/gate.py, loops/responses.py, loops/margins.py, loops/broken.py, manoeuvre.py) beside the current ones
   as ``*_before`` modules, their imports of each other redirected to the before copies;
3. replays the recorded calls on both, alternately (the order swapped every repeat), and prints the medians,
   the ratio and the largest relative difference of the results (robustness and manoeuvre records must be
   equal, the gate's numbers equal to 1e-9 relative, its verdicts identical), with the load average.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHANGED = ("loops/broken.py", "loops/margins.py", "loops/responses.py", "loops/gate.py", "manoeuvre.py",
           "design/checks.py")
_NAMES = {"broken", "margins", "responses", "gate", "manoeuvre", "checks"}


def load_before(rev: str) -> dict:
    """The CHANGED modules at ``rev`` as ``fbwhq.<...>_before`` modules (their mutual imports redirected)."""
    out = {}
    for path in CHANGED:
        src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:src/fbwhq/{path}"], check=True,
                             capture_output=True, text=True).stdout

        def redirect(m):
            return m.group(1) + m.group(2) + "_before" + m.group(3)

        src = re.sub(r"(from \.+(?:loops\.)?)(" + "|".join(sorted(_NAMES)) + r")(\s+import)", redirect, src)
        parts = path[:-3].split("/")
        name = "fbwhq." + ".".join(parts) + "_before"
        spec = importlib.util.spec_from_loader(name, loader=None)
        mod = importlib.util.module_from_spec(spec)
        mod.__package__ = "fbwhq" + "".join("." + p for p in parts[:-1])
        sys.modules[name] = mod
        exec(compile(src, f"{rev}:src/fbwhq/{path}", "exec"), mod.__dict__)  # noqa: S102 -- our own history
        out[parts[-1]] = mod
    return out


def record(case: str, robust: bool = True):
    from fbwhq import load_model
    from fbwhq.design import checks, design
    from fbwhq.seed.cases import cg_partner

    rec = {"robustness": [], "gate_of": [], "manoeuvre": []}
    orig = {k: getattr(checks, k) for k in rec}

    def wrap(k):
        def f(*a, **kw):
            rec[k].append((a, kw))
            return orig[k](*a, **kw)
        return f

    for k in rec:
        setattr(checks, k, wrap(k))
    try:
        m = load_model(case)
        p = cg_partner(m)
        t = time.perf_counter()
        r = design(m, "level1", robust=robust, cg_partner=None if p is None else (load_model(p) if isinstance(p, str) else p))
        t = time.perf_counter() - t
    finally:
        for k in rec:
            setattr(checks, k, orig[k])
    return rec, r, t


def max_rel(a, b, path="") -> tuple[float, str]:
    """Largest relative difference between two JSON-like records (strings and booleans must be equal)."""
    if isinstance(a, dict):
        if set(a) != set(b):
            return math.inf, path + ": keys differ"
        return max((max_rel(a[k], b[k], f"{path}.{k}") for k in a), default=(0.0, path))
    if isinstance(a, (list, tuple)):
        if len(a) != len(b):
            return math.inf, path + ": lengths differ"
        return max((max_rel(x, y, f"{path}[{i}]") for i, (x, y) in enumerate(zip(a, b))), default=(0.0, path))
    if isinstance(a, bool) or a is None or isinstance(a, str):
        return (0.0 if a == b else math.inf), path
    if hasattr(a, "shape"):
        return max_rel(a.tolist(), b.tolist(), path)
    if isinstance(a, (int, float, complex)):
        if a == b:
            return 0.0, path
        if isinstance(a, float) and math.isnan(a) and math.isnan(b):
            return 0.0, path
        return abs(a - b) / max(abs(a), abs(b)), path
    return (0.0 if a == b else math.inf), path


def record_attempts(cases):
    """Every ``orchestrate._evaluate`` call (one per attempt that produced a controller) and the final checks
    (``step_responses``, ``margin_summary``, ``limit_checks``) of ``fbwhq design CASE --target level1`` (robust
    design, the c.g. partner) for each case: ``{case: {"attempts": [(label, args)], "final": {name: [(a, kw)]}}}``."""
    import types

    from fbwhq import load_model
    from fbwhq.design import checks, design, orchestrate
    from fbwhq.seed.cases import cg_partner

    out = {}
    orig_eval = orchestrate._evaluate
    finals = ("step_responses", "margin_summary", "limit_checks")
    orig = {k: getattr(checks, k) for k in finals}
    for case in cases:
        evals, fin = [], {k: [] for k in finals}

        def wrap_eval(model, res, spec_obj, cls, cat, level, limits, loop_options):
            evals.append((model, types.SimpleNamespace(controller=res.controller), spec_obj, cls, cat, level, limits,
                          loop_options))
            return orig_eval(model, res, spec_obj, cls, cat, level, limits, loop_options)

        def wrap(k):
            def f(*a, **kw):
                fin[k].append((a, kw))
                return orig[k](*a, **kw)
            return f

        orchestrate._evaluate = wrap_eval
        for k in finals:
            setattr(checks, k, wrap(k))
        try:
            m = load_model(case)
            p = cg_partner(m)
            r = design(m, "level1", robust=True,
                       cg_partner=None if p is None else (load_model(p) if isinstance(p, str) else p))
        finally:
            orchestrate._evaluate = orig_eval
            for k in finals:
                setattr(checks, k, orig[k])
        labels = [a["method"] for a in r.attempts if "gate_passed" in a]
        assert len(labels) == len(evals), (labels, len(evals))
        out[case] = {"attempts": list(zip(labels, evals)), "final": fin, "kept": r.method}
    return out


def attempts_main(args):
    """``--attempts``: each attempt's evaluation (aircraft loop, closed-loop grades, acceptance gate) and the final
    checks, before (``--before``) and after, alternately; medians per attempt, per method and in all."""
    from fbwhq.design import checks as new
    from fbwhq.design import orchestrate

    load0 = os.getloadavg()
    rec = record_attempts(args.cases)
    old = load_before(args.before)["checks"]

    def evaluate(mod, model, res, spec, cls, cat, level, limits, lo):
        if mod is new:
            return orchestrate._evaluate(model, res, spec, cls, cat, level, limits, lo)[3].to_dict()
        loop, _ = mod.aircraft_loop(model, res.controller, limits, **lo)
        cl = mod.closed_loop_assessment(loop.closed_loop(), list(loop.states), model, spec, cls, cat)
        return mod.gate_of(model, loop, cl, level, limits).to_dict()

    def final(mod, fin):
        out = []
        for name in ("step_responses", "limit_checks"):
            for a, kw in fin[name]:
                out.append(getattr(mod, name)(*a, **kw))
        return out

    times, results = {}, {}
    for rep in range(args.repeats):
        order = (("before", old), ("after", new)) if rep % 2 == 0 else (("after", new), ("before", old))
        for case, d in rec.items():
            for k, (label, ev) in enumerate(d["attempts"]):
                for tag, mod in order:
                    t = time.perf_counter()
                    results[(case, k, tag)] = evaluate(mod, *ev)
                    times.setdefault((case, k, label), {"before": [], "after": []})[tag].append(time.perf_counter() - t)
            for tag, mod in order:
                t = time.perf_counter()
                results[(case, "final", tag)] = final(mod, d["final"])
                times.setdefault((case, "final", "final checks"), {"before": [], "after": []})[tag].append(
                    time.perf_counter() - t)
    load1 = os.getloadavg()
    print(f"cases {' '.join(args.cases)}: the attempts of `fbwhq design CASE --target level1` (robust design), "
          f"replayed; before = {args.before}; {args.repeats} repeats, medians; load average {load0[0]:.2f} -> "
          f"{load1[0]:.2f}")
    print()
    print("| case | # | attempt | before [ms] | after [ms] | before/after | largest relative difference |")
    print("|---|---|---|---|---|---|---|")
    kinds: dict = {}
    tb = ta = 0.0
    worst = (0.0, "")
    for (case, k, label), tt in times.items():
        b, a = statistics.median(tt["before"]), statistics.median(tt["after"])
        d, where = max_rel(results[(case, k, "before")], results[(case, k, "after")])
        worst = max(worst, (d, f"{case} #{k} {where}"))
        kind = label.split(" ")[0]
        kb, ka = kinds.get(kind, (0.0, 0.0))
        kinds[kind] = (kb + b, ka + a)
        tb, ta = tb + b, ta + a
        print(f"| {case} | {k} | {label} | {b * 1e3:.1f} | {a * 1e3:.1f} | {b / a:.2f}x | {d:.2g} |")
    print()
    print("| attempt kind | before [s] | after [s] | before/after |")
    print("|---|---|---|---|")
    for kind, (b, a) in kinds.items():
        print(f"| {kind} | {b:.3f} | {a:.3f} | {b / a:.2f}x |")
    print(f"| all | {tb:.3f} | {ta:.3f} | {tb / ta:.2f}x |")
    print()
    print(f"largest relative difference over every number of every assessment and final check: {worst[0]:.3g}"
          + (f" at {worst[1]}" if worst[0] else ""))


ALL_CASES = [f"1{c}" for c in "abcdefghij"] + [f"2{c}" for c in "abcdefgh"]


def all_cases_main(args):
    """``--all-cases PICKLE``: the recorded checks of the 18 robust designs, before and after, alternately."""
    import pickle

    path = Path(args.all_cases)
    if path.exists():
        rec = pickle.loads(path.read_bytes())
    else:
        rec = {}
        for case in ALL_CASES:
            r, _, t = record(case)
            r["manoeuvre"] = [((a[:2] + (None,) + a[3:]), kw) for a, kw in r["manoeuvre"]]
            rec[case] = r
            print(f"recorded {case} ({t:.1f} s)", file=sys.stderr)
        path.write_bytes(pickle.dumps(rec))
    from fbwhq.design import checks as new

    old = load_before(args.before)["checks"]

    def calls(mod, case, name):
        r0 = rec[case]
        if hasattr(mod, "_VERDICTS"):   # as in one design: no verdicts of an earlier replay to share
            mod._VERDICTS.clear()
        model, ctl, limits = r0["robustness"][-1][0][:3]
        lo = r0["robustness"][-1][1].get("loop_options") or {}
        out = []
        for a, kw in r0[name]:
            if name == "manoeuvre":
                # the closed-loop function each version's design hands to manoeuvre (session 6: closed_loop_fn)
                close = (mod.closed_loop_fn(model, ctl, limits, lo) if hasattr(mod, "closed_loop_fn") else
                         (lambda Ap: mod.aircraft_loop(model.replace(A=Ap), ctl, limits, **lo)[0].closed_loop()))
                a = a[:2] + (close,) + a[3:]
            r = getattr(mod, name)(*a, **kw)
            out.append(r.to_dict() if name == "gate_of" else r)
        return out

    names = ("gate_of", "robustness", "manoeuvre")
    load0 = os.getloadavg()
    times = {n: {"before": [], "after": []} for n in names}
    res = {}
    for rep in range(args.repeats):
        for n in names:
            order = (("before", old), ("after", new)) if rep % 2 == 0 else (("after", new), ("before", old))
            for tag, mod in order:
                t = time.process_time()
                res[(n, tag)] = {c: calls(mod, c, n) for c in rec}
                times[n][tag].append(time.process_time() - t)
    load1 = os.getloadavg()
    print(f"the recorded checks of the 18 robust designs ({args.all_cases}); before = {args.before}; {args.repeats} "
          f"repeats alternately (order swapped every repeat), medians of CPU seconds; load average {load0[0]:.2f} -> "
          f"{load1[0]:.2f}")
    print()
    print("| check | calls | before [CPU s] | after [CPU s] | before/after | largest relative difference |")
    print("|---|---|---|---|---|---|")
    tb = ta = 0.0
    for n in names:
        b, a = statistics.median(times[n]["before"]), statistics.median(times[n]["after"])
        tb, ta = tb + b, ta + a
        d, where = max_rel(res[(n, "before")], res[(n, "after")])
        k = sum(len(rec[c][n]) for c in rec)
        print(f"| {n} | {k} | {b:.3f} | {a:.3f} | {b / a:.2f}x | {d:.3g}{' at ' + where if d else ''} |")
    print(f"| all three | | {tb:.3f} | {ta:.3f} | {tb / ta:.2f}x | |")
    same = all([c["passed"] for c in x["gate"]] == [c["passed"] for c in y["gate"]]
               and [c["name"] for c in x["gate"]] == [c["name"] for c in y["gate"]]
               for c in rec for x, y in zip(res[("gate_of", "before")][c], res[("gate_of", "after")][c]))
    print()
    print(f"gate verdicts identical: {same}; robustness records identical: "
          f"{res[('robustness', 'before')] == res[('robustness', 'after')]}; manoeuvre records identical: "
          f"{res[('manoeuvre', 'before')] == res[('manoeuvre', 'after')]}")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", default="9ed6903")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--case", default="2e")
    ap.add_argument("--campaign", action="store_true",
                    help="design as report --all --design does (fbwhq.design.design default: robust=False)")
    ap.add_argument("--attempts", nargs="*", metavar="CASE", dest="cases", default=None,
                    help="time each attempt's evaluation (loop, grades, gate) and the final checks of these cases "
                         "(session 5) instead of the three checks")
    ap.add_argument("--all-cases", metavar="PICKLE", default=None,
                    help="record (once) and replay the three checks of all 18 robust designs (session 6)")
    args = ap.parse_args(argv)
    if args.all_cases:
        all_cases_main(args)
        return
    if args.cases is not None:
        attempts_main(args)
        return
    load0 = os.getloadavg()
    rec, res, t_design = record(args.case, robust=not args.campaign)
    from fbwhq.design import checks as new

    old = load_before(args.before)["checks"]
    ctl_args = rec["robustness"][-1][0]
    model, ctl, limits = ctl_args[:3]
    lo = rec["robustness"][-1][1].get("loop_options") or {}

    def close_with(mod):
        def close(Ap):
            return mod.aircraft_loop(model.replace(A=Ap), ctl, limits, **lo)[0].closed_loop()
        return close

    def calls(mod, name):
        out = []
        if hasattr(mod, "_VERDICTS"):   # as in one design: no verdicts of an earlier replay to share
            mod._VERDICTS.clear()
        for a, kw in rec[name]:
            if name == "manoeuvre":
                a = a[:2] + (close_with(mod),) + a[3:]
            r = getattr(mod, name)(*a, **kw)
            out.append(r.to_dict() if name == "gate_of" else r)
        return out

    times = {k: {"before": [], "after": []} for k in rec}
    results = {}
    for rep in range(args.repeats):
        for name in rec:
            order = (("before", old), ("after", new)) if rep % 2 == 0 else (("after", new), ("before", old))
            for tag, mod in order:
                t = time.perf_counter()
                r = calls(mod, name)
                times[name][tag].append(time.perf_counter() - t)
                results[(name, tag)] = r
    load1 = os.getloadavg()
    how = ("fbwhq.design.design(case, 'level1'), non-robust, as the campaign" if args.campaign
           else f"`fbwhq design {args.case} --target level1` (robust design)")
    print(f"case {args.case}: {how}, in-process {t_design:.2f} s; "
          f"before = {args.before}; {args.repeats} repeats, medians; load average {load0[0]:.2f} -> {load1[0]:.2f}")
    print()
    print("| check | calls | before [s] | after [s] | before/after | largest relative difference |")
    print("|---|---|---|---|---|---|")
    tb = ta = 0.0
    for name in rec:
        b, a = statistics.median(times[name]["before"]), statistics.median(times[name]["after"])
        tb, ta = tb + b, ta + a
        d, where = max_rel(results[(name, "before")], results[(name, "after")])
        print(f"| {name} | {len(rec[name])} | {b:.3f} | {a:.3f} | {b / a:.2f}x | {d:.2g}{' at ' + where if d else ''} |")
    print(f"| all three | | {tb:.3f} | {ta:.3f} | {tb / ta:.2f}x | |")
    g_old = [r["gate"] for r in results[("gate_of", "before")]]
    g_new = [r["gate"] for r in results[("gate_of", "after")]]
    same = all([c["passed"] for c in x] == [c["passed"] for c in y] and [c["name"] for c in x] == [c["name"] for c in y]
               for x, y in zip(g_old, g_new))
    print()
    print(f"gate verdicts identical: {same}; robustness records identical: "
          f"{results[('robustness', 'before')] == results[('robustness', 'after')]}; manoeuvre records identical: "
          f"{results[('manoeuvre', 'before')] == results[('manoeuvre', 'after')]}")


if __name__ == "__main__":
    main()
