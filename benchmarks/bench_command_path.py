"""The command-path step of a design: this tree against a base commit's code, in one process.

    PYTHONPATH=src OPENBLAS_NUM_THREADS=1 python benchmarks/bench_command_path.py [--repeats N] [--base REF] [CASES...]

Designs each case (default: all 18 bundled cases) as the campaign does (``fbwhq.design.design(model,
robust=True, cg_partner=...)``, checks on), keeps the arguments of its ``command_path_step`` call, then runs
that step alternately with the base commit's ``fbwhq.loes``, ``fbwhq.equivalent`` and
``fbwhq.synthesis.command`` (``git show REF:path``, loaded under private names beside this tree's modules; the
modules they import are this tree's, which this work does not change) and with this tree's, ``--repeats`` times
each (CPU seconds, time.process_time; medians). Counts the least-squares starts and residual / Jacobian evaluations of both, prints the largest
differences between the two results (strings and booleans must be identical; target_met, reasons and notes are
asserted identical) and writes benchmarks/results/command-path.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import subprocess
import sys
import time
import types
from collections import Counter
from pathlib import Path

from fbwhq import equivalent, loes
from fbwhq.design import orchestrate
from fbwhq.model import load_model
from fbwhq.synthesis import command

ROOT = Path(__file__).resolve().parents[1]
ALL = ("1a", "1b", "1c", "1d", "1e", "1f", "1g", "1h", "1i", "1j", "2a", "2b", "2c", "2d", "2e", "2f", "2g", "2h")


def load_base(ref: str) -> dict:
    """The base commit's loes / equivalent / synthesis.command as modules ``fbwhq._base_*`` (each importing the
    other two base modules)."""
    def src(path):
        return subprocess.run(["git", "-C", str(ROOT), "show", f"{ref}:{path}"], check=True, capture_output=True,
                              text=True).stdout
    mods = {}
    for name, path, subs in (
            ("fbwhq._base_loes", "src/fbwhq/loes.py", []),
            ("fbwhq._base_equivalent", "src/fbwhq/equivalent.py",
             [("from . import loes\n", "from . import _base_loes as loes\n")]),
            ("fbwhq.synthesis._base_command", "src/fbwhq/synthesis/command.py",
             [("from ..equivalent import grade_equivalent", "from .._base_equivalent import grade_equivalent")])):
        code = src(path)
        for a, b in subs:
            if a not in code:
                raise SystemExit(f"{ref}:{path}: expected {a!r} to redirect the import")
            code = code.replace(a, b)
        m = types.ModuleType(name)
        m.__file__, m.__package__ = f"<{ref}:{path}>", name.rsplit(".", 1)[0]
        sys.modules[name] = m
        exec(compile(code, m.__file__, "exec"), m.__dict__)
        mods[name.rsplit("._base_", 1)[1]] = m
    return mods


def capture(case):
    from fbwhq.design import design
    from fbwhq.seed.cases import cg_partner

    got = {}
    real = orchestrate.command_path_step

    def spy(result, model, **kw):
        got["args"] = (result, model, kw)
        return result
    orchestrate.command_path_step = spy
    try:
        m = load_model(case)
        design(m, target="level1", method="auto", cg_partner=cg_partner(m), robust=True)
    finally:
        orchestrate.command_path_step = real
    return got["args"]


def clear(base):
    equivalent.clear_caches()
    if hasattr(base["equivalent"], "clear_caches"):      # the channel memo (session 5) beside the model cache
        base["equivalent"].clear_caches()
    base["equivalent"]._CACHE.clear()


def counted(step, lo, result, model, kw):
    """Starts, starts stopped by the join rule, residual and Jacobian evaluations of one step."""
    from scipy import optimize

    cnt = Counter()
    real_problem, real_ls = lo._problem, optimize.least_squares

    def problem(*a, **k):
        p = real_problem(*a, **k)
        for key in ("resid", "resid_fast", "jac"):
            def g(*x, _f=p[key], _k=key):
                cnt["jac" if _k == "jac" else "resid"] += 1
                return _f(*x)
            p[key] = g
        return p

    def ls(*a, **k):
        r = real_ls(*a, **k)
        cnt["starts"] += 1
        cnt["stopped"] += r.status == -2
        return r
    lo._problem, optimize.least_squares = problem, ls
    try:
        step(result, model, **kw)
    finally:
        lo._problem, optimize.least_squares = real_problem, real_ls
    return cnt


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
            out["num"].append((d, path, "series"))
            return
        for i, (x, y) in enumerate(zip(a, b)):
            walk(x, y, f"{path}[{i}]", out)
    elif isinstance(a, (bool, str, int)) and not isinstance(a, float) or a is None:   # levels, flags, names
        if a != b:
            out["other"].append((path, a, b))
    elif isinstance(a, (int, float)):
        if a == b or (math.isnan(a) and math.isnan(b)):
            return
        if re.search(r"/tau(_e)?$", path) and max(abs(a), abs(b)) < 1e-12:
            out["num"].append((abs(a - b), path, "tau at its bound 0 (absolute, s)"))
        else:
            out["num"].append((abs(a - b) / max(abs(a), abs(b)), path, "value"))
    else:
        out["other"].append((path, type(a).__name__, type(b).__name__))


def kind(path):
    """LOES parameters (and what is computed from them: poles, levels' margins, CAP, dropback) vs the rest."""
    loesish = ("/params/", "/poles/", "/details/", "/values/", "/dropback/", "/bode/gain_loes", "/bode/phase_loes",
               "/bode/phase_hos", "/prefilter_trials", "mismatch")
    return "LOES fit and values from it" if any(w in path for w in loesish) else "other (pilot steps, bandwidth, ...)"


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("cases", nargs="*", default=list(ALL))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--base", default="main")
    ap.add_argument("--helper", default="loes, session 6", help="who ran it (named in the header)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "command-path.md"))
    a = ap.parse_args(argv)
    base = load_base(a.base)
    base_rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", a.base], capture_output=True,
                              text=True).stdout.strip()
    load0 = os.getloadavg()
    rows = []
    for case in a.cases:
        result, model, kw = capture(case)
        runs = {"base": base["command"].command_path_step, "new": command.command_path_step}
        t, outs = {"base": [], "new": []}, {}
        for _ in range(a.repeats):
            for which, step in runs.items():
                clear(base)
                t0 = time.process_time()
                outs[which] = step(result, model, **kw)
                t[which].append(time.process_time() - t0)
        clear(base)
        cnt = {"base": counted(runs["base"], base["loes"], result, model, kw)}
        clear(base)
        cnt["new"] = counted(runs["new"], loes, result, model, kw)
        clear(base)
        r0, r1 = outs["base"], outs["new"]
        assert (r0.target_met, list(r0.reasons), list(r0.notes)) == (r1.target_met, list(r1.reasons), list(r1.notes)), case
        d0, d1 = (json.loads(json.dumps(r.to_dict(), default=float)) for r in (r0, r1))
        out = {"num": [], "other": []}
        walk({"command_path": d0["command_path"], "equivalent": d0["equivalent"]},
             {"command_path": d1["command_path"], "equivalent": d1["equivalent"]}, "", out)
        worst = {}
        for d, p, k in out["num"]:
            key = k if k.startswith("tau") else kind(p)
            if d > worst.get(key, (0.0, ""))[0]:
                worst[key] = (d, p)
        med = {w: statistics.median(v) for w, v in t.items()}
        rows.append((case, med, cnt, out["other"], worst))
        print(case, {w: round(v, 3) for w, v in med.items()}, f"{med['base'] / med['new']:.2f}x",
              "strings/bools differing:", len(out["other"]), file=sys.stderr, flush=True)
    load1 = os.getloadavg()
    tb, tn = sum(r[1]["base"] for r in rows), sum(r[1]["new"] for r in rows)
    lines = ["# The command-path step: this tree against its base (issue 16)", "",
             f"`python benchmarks/bench_command_path.py --repeats {a.repeats} --base {a.base}` ({a.base} = {base_rev}; "
             f"helper \"{a.helper}\"): one process; each case designed as the campaign does (robust, c.g. "
             "partner, checks on), then its `command_path_step` run alternately with the base commit's loes / "
             f"equivalent / synthesis.command and with this tree's; CPU seconds (time.process_time), medians of {a.repeats}. Load average "
             f"(1/5/15 min) before {load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f}, after "
             f"{load1[0]:.2f}/{load1[1]:.2f}/{load1[2]:.2f} (2 shared cores: compare ratios, not seconds).", "",
             "| case | base [CPU s] | this tree [CPU s] | ratio | starts | stopped (joined) | residuals base / now | Jacobians base / now |",
             "|---|---|---|---|---|---|---|---|"]
    for case, med, cnt, _, _ in rows:
        b, n = cnt["base"], cnt["new"]
        lines.append(f"| {case} | {med['base']:.3f} | {med['new']:.3f} | {med['base'] / med['new']:.2f}x | "
                     f"{b['starts']} / {n['starts']} | {n['stopped']} | {b['resid']} / {n['resid']} | {b['jac']} / {n['jac']} |")
    lines.append(f"| **all** | **{tb:.2f}** | **{tn:.2f}** | **{tb / tn:.2f}x** | | | | |")
    lines += ["", "## Same answers", "",
              "Largest differences between the two results (`command_path` and `equivalent` of the design's JSON), "
              "relative (series: to their largest value; a delay at its bound 0: absolute [s]). Strings and booleans "
              "(forms, levels, verdicts, limit flags) must be identical; target_met, reasons and notes are asserted "
              "identical.", ""]
    for case, _, _, other, worst in rows:
        lines.append(f"- **{case}**: strings/booleans differing: {len(other)}{(' ' + str(other[:3])) if other else ''}; "
                     + ("; ".join(f"{k}: {d:.2e} (`{p}`)" for k, (d, p) in sorted(worst.items()))
                        or "every number identical (largest difference 0)"))
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(a.out).with_suffix(".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, a.out)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
