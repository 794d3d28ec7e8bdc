"""The command path and its equivalent-system fits: fast paths against their reference paths, in one process.

    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_command_path.py [--repeats N] [CASES...]

Designs each case (default 2e 1a 1d) with ``fbwhq.design.design`` (checks on; as ``report --all --design``),
keeps the arguments of its ``command_path_step`` call, then runs that step alternately with the reference
paths (``loes._ANALYTIC``, ``loes._EIG``, ``loes._SCALAR_PULSE``, ``command._LINEAR_STEPS`` all False: the
finite-difference Jacobians and one-residual-per-start ranking, the LAPACK solve per bandwidth frequency, the
numpy dropback recursion, the four clipped RK4 stages at every step) and the fast paths, ``--repeats`` times
each (medians), and times the parts the same way. Prints the largest differences between the two results
(strings and booleans must be identical) and writes benchmarks/results/command-path.md.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import statistics
import sys
import time
from pathlib import Path

from fbwhq import equivalent, loes
from fbwhq.design import orchestrate
from fbwhq.model import load_model
from fbwhq.synthesis import command

FLAGS = ((loes, "_ANALYTIC"), (loes, "_EIG"), (loes, "_SCALAR_PULSE"), (command, "_LINEAR_STEPS"))


@contextlib.contextmanager
def paths(fast: bool):
    old = [getattr(mod, name) for mod, name in FLAGS]
    for mod, name in FLAGS:
        setattr(mod, name, fast)
    equivalent._CACHE.clear()
    try:
        yield
    finally:
        for (mod, name), v in zip(FLAGS, old):
            setattr(mod, name, v)
        equivalent._CACHE.clear()


def capture(case):
    got = {}
    real = orchestrate.command_path_step

    def spy(result, model, **kw):
        got["args"] = (result, model, kw)
        return real(result, model, **kw)
    orchestrate.command_path_step = spy
    try:
        from fbwhq.design import design

        design(load_model(case))
    finally:
        orchestrate.command_path_step = real
    return got["args"]


def parts(result, model):
    """The pieces of the step: pilot model, command path, pitch channel."""
    ctl = result.synthesis.controller
    table = model.extra.get("loop_elements") if isinstance(model.extra, dict) else None
    elements = command.LoopElements.from_dict(table) if table else command.DEFAULT_LOOP_ELEMENTS
    cp = command.design_command_path(model, ctl, elements=elements)
    pm = cp.pilot_model(model)
    return cp, pm, equivalent.pilot_channels(pm)


def count_evaluations(pm, fast):
    """Residual / Jacobian evaluations and least-squares starts of one ``equivalent_fits(pm)``."""
    from collections import Counter

    from scipy import optimize

    cnt = Counter(resid=0, resid_fast=0, jac=0, starts=0)
    real_problem, real_ls = loes._problem, optimize.least_squares

    def problem(*a, **k):
        p = real_problem(*a, **k)
        for key in ("resid", "resid_fast", "jac"):
            def g(*x, _f=p[key], _k=key):
                cnt[_k] += 1
                return _f(*x)
            p[key] = g
        return p

    def ls(*a, **k):
        cnt["starts"] += 1
        return real_ls(*a, **k)
    loes._problem, optimize.least_squares = problem, ls
    try:
        with paths(fast):
            equivalent.equivalent_fits(pm)
    finally:
        loes._problem, optimize.least_squares = real_problem, real_ls
    return dict(cnt)


def timed(f):
    t0 = time.perf_counter()
    out = f()
    return time.perf_counter() - t0, out


def walk(a, b, path, out):
    if isinstance(a, dict):
        assert set(a) == set(b), (path, set(a) ^ set(b))
        for k in a:
            walk(a[k], b[k], f"{path}/{k}", out)
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        nums = [x for x in a if isinstance(x, (int, float)) and not isinstance(x, bool)]
        if len(nums) == len(a) and len(a) > 3:        # a series: difference relative to its largest value
            scale = max(abs(x) for x in a) or 1.0
            d = max(abs(x - y) for x, y in zip(a, b)) / scale
            key = "series " + re.sub(r"/(pitch_stick|roll_stick|pedals|pitch|roll|dutch_roll|q|nz|y)\b", "/*", path)
            out["num"].append((d, path, key))
            return
        for i, (x, y) in enumerate(zip(a, b)):
            walk(x, y, f"{path}[{i}]", out)
    elif isinstance(a, (bool, str, int)) and not isinstance(a, float) or a is None:   # levels, flags, names
        if a != b:
            out["other"].append((path, a, b))
    elif isinstance(a, (int, float)):
        if a == b or (math.isnan(a) and math.isnan(b)):
            return
        d = abs(a - b) / max(abs(a), abs(b))
        if re.search(r"/tau(_e)?$", path) and max(abs(a), abs(b)) < 1e-12:
            out["num"].append((abs(a - b), path, "tau at its bound 0 (absolute, s)"))
        else:
            out["num"].append((d, path, "value"))
    else:
        out["other"].append((path, type(a).__name__, type(b).__name__))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("cases", nargs="*", default=["2e", "1a", "1d"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "command-path.md"))
    a = ap.parse_args(argv)
    load0 = os.getloadavg()
    rows, diffs, counts = [], [], []
    for case in a.cases:
        result, model, kw = capture(case)
        cp, pm, ch = parts(result, model)
        counts.append((case, {fast: count_evaluations(pm, fast) for fast in (False, True)}))
        fit = None
        t = {k: {False: [], True: []} for k in ("step", "fits", "bandwidth", "pilot", "dropback")}
        outs = {}
        for _ in range(a.repeats):
            for fast in (False, True):
                with paths(fast):
                    dt, r = timed(lambda: command.command_path_step(result, model, **kw))
                    t["step"][fast].append(dt)
                    outs[fast] = r
                with paths(fast):
                    dt, fits = timed(lambda: equivalent.equivalent_fits(pm))
                    t["fits"][fast].append(dt)
                    fit = fits["pitch"]
                with paths(fast):
                    t["bandwidth"][fast].append(timed(lambda: loes.pitch_bandwidth(ch["theta"]["system"]))[0])
                with paths(fast):
                    t["pilot"][fast].append(timed(lambda: command.pilot_step_responses(cp, model))[0])
                with paths(fast):
                    if isinstance(fit, loes.LoesFit):
                        fit2 = fit if fit.form == "pitch" else loes.fit_loes(ch["pitch"]["system"], "pitch")
                        t["dropback"][fast].append(timed(lambda: loes.dropback_from_loes(fit2))[0])
        med = {k: {f: statistics.median(v[f]) if v[f] else float("nan") for f in v} for k, v in t.items()}
        rows.append((case, med))
        out = {"num": [], "other": []}
        r0, r1 = outs[False], outs[True]
        walk(r0.command_path, r1.command_path, "", out)
        assert (r0.target_met, list(r0.reasons)) == (r1.target_met, list(r1.reasons)), case
        worst = {}
        for d, p, key in out["num"]:
            if key == "value":
                key = "value " + (p.rsplit("/", 1)[-1] if ("/params/" in p or "mismatch" in p) else
                                  re.sub(r"\[\d+\]", "[]", "/".join(p.split("/")[:4])))
            if d > worst.get(key, (0.0, ""))[0]:
                worst[key] = (d, p)
        diffs.append((case, len(out["other"]), out["other"][:5], sorted(worst.items(), key=lambda kv: -kv[1][0])))
        print(case, {k: (round(v[False], 4), round(v[True], 4)) for k, v in med.items()}, "strings/bools differing:",
              len(out["other"]), file=sys.stderr)
    load1 = os.getloadavg()
    lines = ["# Command path + equivalent-system fits: fast paths against their reference paths (issue 16)", "",
             f"`python benchmarks/bench_command_path.py --repeats {a.repeats} {' '.join(a.cases)}` (helper \"loes\", "
             "session 4): one process, each case designed once (`fbwhq.design.design`, checks on), then its "
             "`command_path_step` and the parts run alternately with the reference paths and the fast paths; "
             f"medians of {a.repeats}. Load average (1/5/15 min) before {load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f}, "
             f"after {load1[0]:.2f}/{load1[1]:.2f}/{load1[2]:.2f} (2 shared cores: compare ratios, not seconds).", "",
             "| case | part | reference [s] | fast [s] | ratio |", "|---|---|---|---|---|"]
    label = {"step": "command_path_step (whole step)", "fits": "equivalent_fits (pilot model, incl. bandwidth, dropback)",
             "bandwidth": "pitch_bandwidth (4000-point grid)", "pilot": "pilot_step_responses (3 inputs, 10 s, 2 ms RK4)",
             "dropback": "dropback_from_loes (pitch LOES, 2 ms)"}
    for case, med in rows:
        for k, v in med.items():
            lines.append(f"| {case} | {label[k]} | {v[False]:.3f} | {v[True]:.3f} | {v[False] / v[True]:.2f}x |")
    lines += ["", "Reference = the code before this work, kept as the switchable reference paths; fast = the default. "
              "Evaluations in one `equivalent_fits` of each pilot loop (residuals include the start ranking's):", ""]
    lines += [f"- {case}: reference {c[False]['resid']} residuals, {c[False]['starts']} least-squares starts; fast "
              f"{c[True]['resid_fast'] + c[True]['resid']} residuals + {c[True]['jac']} analytic Jacobians, "
              f"{c[True]['starts']} starts" for case, c in counts]
    lines += ["", "## Same answers", "",
              "Largest differences between the two `command_path` results (fast vs reference) per kind of number; "
              "series (pilot-step outputs, Bode curves) relative to their largest value, `tau at its bound 0` "
              "absolute [s], others relative. Strings and booleans (forms, levels, verdicts, limit flags) must be "
              "identical; `target_met` and the reasons are asserted identical.", ""]
    for case, n_other, ex, worst in diffs:
        lines.append(f"- **{case}**: strings/booleans differing: {n_other}{(' ' + str(ex)) if ex else ''}")
        shown = worst[:10] + [kv for kv in worst[10:] if any(w in kv[0] + kv[1][1] for w in
                                                            ("mismatch", "bandwidth", "pilot_steps", "tau", "dropback"))]
        for key, (d, p) in shown:
            lines.append(f"  - {key}: {d:.2e} (`{p}`)")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(a.out).with_suffix(".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, a.out)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
