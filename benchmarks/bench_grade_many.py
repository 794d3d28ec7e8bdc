"""Throughput of fbwhq.batch.grade_many against bare LAPACK and a python-control loop (ratios, one run).

    PYTHONPATH=src python benchmarks/bench_grade_many.py [--n 20000] [--repeat 5] [--case 1a]

Two stacks of N perturbed 8x8 models of the case (each non-zero entry times exp(0.3 N(0, 1)),
seeded): "symmetric" (the case's own coupling blocks, zero or round-off in symmetric flight, kept)
and "coupled" (every entry of the longitudinal-lateral coupling blocks set to 0.1 x the largest
entry of its row times N(0, 1): fully coupled). On each, interleaved and repeated ``--repeat``
times in the same process:

* ``fbwhq.grade_many`` (default: the two-block path where the blocks decouple);
* ``grade_many`` on two threads (the stack's halves, joined): does the second core help?
* ``grade_many(structure=False)`` (every model by the 8x8 eigenvector path);
* numpy batched ``eig`` 8x8 with vectors, batched ``eigvals`` 8x8, ``eigvals`` of the two 4x4 blocks;
* python-control ``ss`` + ``damp`` per model (on the first ``--control-n`` models; rate scaled);
* with ``--before REV``: ``grade_many`` of ``src/fbwhq/batch.py`` at git revision REV (the speed-up
  of the current code over it, in the same run).

Each call's wall time (``perf_counter``) and the process's CPU time (``process_time``) are both
recorded: on a loaded machine the CPU-time ratios of the one-thread paths move less than the wall
ones (the two-thread path's CPU time is that of both threads: only its wall ratio means a speed-up).

The medians give the ratios (each row: how many times the rate of grade_many the row's rate is, the
issue's table), with the best times beside them. The machine's load average is recorded before
and after: on a shared machine only the ratios are comparable. Writes
benchmarks/results/grade_many.md and grade_many.json. Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from fbwhq.batch import GradeManyResult, grade_many
from fbwhq.model import load_model

HERE = Path(__file__).parent


def stacks(case: str, n: int, seed: int = 20261214):
    m = load_model(case)
    rng = np.random.default_rng(seed)
    A = m.A[None] * np.exp(0.3 * rng.standard_normal((n, 8, 8)))
    C = A.copy()
    rowmax = np.abs(m.A).max(axis=1)
    noise = rng.standard_normal((n, 8, 8))
    C[:, :4, 4:] = 0.1 * rowmax[:4, None] * noise[:, :4, 4:]
    C[:, 4:, :4] = 0.1 * rowmax[4:, None] * noise[:, 4:, :4]
    return m, {"symmetric": A, "coupled": C}


def _control_loop(A):
    import control

    B, C, D = np.zeros((8, 1)), np.eye(8), np.zeros((8, 1))
    for a in A:
        control.damp(control.ss(a, B, C, D), doprint=False)


def _threads(A, V, cls, cat, pool):
    """grade_many on the two halves of the stack in two threads (numpy releases the GIL in its array
    loops and in LAPACK), joined."""
    h = len(A) // 2
    parts = pool.map(lambda a: grade_many(a, V, aircraft_class=cls, category=cat), (A[:h], A[h:]))
    return GradeManyResult.concatenate(list(parts))


def load_before(rev: str):
    """``fbwhq.batch`` as it was at git revision ``rev`` (its source from ``git show``), imported as
    ``fbwhq._batch_before`` (its relative imports resolve against the current package)."""
    import importlib.util
    import subprocess
    import tempfile

    src = subprocess.run(["git", "-C", str(HERE.parent), "show", f"{rev}:src/fbwhq/batch.py"], check=True,
                         capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp(prefix="batch_before_")) / "batch.py"
    path.write_text(src, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("fbwhq._batch_before", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["fbwhq._batch_before"] = mod
    spec.loader.exec_module(mod)
    return mod


def run(A, V, cls, cat, repeat, control_n, before=None):
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(2)
    paths = {
        "grade_many": lambda: grade_many(A, V, aircraft_class=cls, category=cat),
        "grade_many_2_threads": lambda: _threads(A, V, cls, cat, pool),
        "grade_many_8x8": lambda: grade_many(A, V, aircraft_class=cls, category=cat, structure=False),
        "eig_vectors": lambda: np.linalg.eig(A),
        "eigvals_8x8": lambda: np.linalg.eigvals(A),
        "eigvals_two_4x4": lambda: (np.linalg.eigvals(A[:, :4, :4]), np.linalg.eigvals(A[:, 4:, 4:])),
        "control_loop": lambda: _control_loop(A[:control_n]),
    }
    if before is not None:
        paths["grade_many_before"] = lambda: before.grade_many(A, V, aircraft_class=cls, category=cat)
    for f in paths.values():  # warm-up (spec parsed, imports done)
        f() if f is not paths["control_loop"] else _control_loop(A[:10])
    times = {k: [] for k in paths}
    cpu = {k: [] for k in paths}
    for _ in range(repeat):
        for k, f in paths.items():
            t, c = time.perf_counter(), time.process_time()
            f()
            times[k].append(time.perf_counter() - t)
            cpu[k].append(time.process_time() - c)
    n = len(A)
    count = {k: (control_n if k == "control_loop" else n) for k in paths}
    med = {k: statistics.median(v) for k, v in times.items()}
    rate = {k: count[k] / med[k] for k in paths}
    best_rate = {k: count[k] / min(v) for k, v in times.items()}
    cpu_rate = {k: count[k] / statistics.median(v) for k, v in cpu.items()}
    res = grade_many(A, V, aircraft_class=cls, category=cat)
    pool.shutdown()
    return {"rate_median": rate, "rate_best": best_rate, "seconds": times, "cpu_seconds": cpu,
            "relative_to_grade_many": {k: rate["grade_many"] / rate[k] for k in paths},
            "relative_to_grade_many_cpu": {k: cpu_rate["grade_many"] / cpu_rate[k] for k in paths},
            "fast_rows": float(res.fast.mean()), "fallback_rows": float(res.fallback.mean())}


LABELS = {"grade_many": "`fbwhq.grade_many`",
          "grade_many_2_threads": "`grade_many` on two threads (halves of the stack, joined)",
          "grade_many_8x8": "`grade_many(structure=False)` (8×8 path)",
          "eig_vectors": "numpy batched `eig` 8×8 with vectors", "eigvals_8x8": "numpy batched `eigvals` 8×8",
          "eigvals_two_4x4": "numpy `eigvals` of the two 4×4 blocks",
          "control_loop": "python-control `ss` + `damp` loop",
          "grade_many_before": "`grade_many` of the `--before` revision"}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--control-n", type=int, default=1000, help="models in the python-control loop")
    ap.add_argument("--case", default="1a")
    ap.add_argument("--out", default=str(HERE / "results" / "grade_many"))
    ap.add_argument("--before", default=None, help="git revision whose src/fbwhq/batch.py is also timed")
    args = ap.parse_args(argv)
    before = load_before(args.before) if args.before else None

    import control

    m, st = stacks(args.case, args.n)
    cls = m.condition.aircraft_class or "III"
    cat = m.condition.effective_category or "B"
    load0 = os.getloadavg()
    out = {"benchmark": "grade_many", "case": args.case, "n_models": args.n, "repeat": args.repeat,
           "perturbation": "each non-zero entry x exp(0.3 N(0,1)), seed 20261214; coupled: coupling blocks "
                           "0.1 x row max x N(0,1)",
           "stacks": {}}
    for name, A in st.items():
        out["stacks"][name] = run(A, m.condition.speed, cls, cat, args.repeat, args.control_n, before)
    load1 = os.getloadavg()
    out["environment"] = {"python": sys.version.split()[0], "numpy": np.__version__, "control": control.__version__,
                          "machine": platform.machine(), "cpus": os.cpu_count(), "load_average_before": load0,
                          "load_average_after": load1}
    out["date"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    goals = {"symmetric": {"eig_vectors": 1.5, "control_loop": 5.0}, "coupled": {"eig_vectors": 0.6}}
    lines = [f"# grade_many throughput (`benchmarks/bench_grade_many.py`, {out['date']})", "",
             f"{args.n} perturbed 8×8 models of case {args.case}, each path run {args.repeat} times interleaved "
             f"in one process; rates from the median time (python-control loop on {args.control_n} models). "
             f"{os.cpu_count()} CPUs, load average {load0[0]:.1f} before, {load1[0]:.1f} after (the machine is "
             "shared: compare the ratios, not the rates).", ""]
    for name, r in out["stacks"].items():
        lines += [f"## {name} stacks (fast path on {r['fast_rows']:.0%} of the models, single-model fallback "
                  f"on {r['fallback_rows']:.2%})", "",
                  "| path | rate (median) | rate (best) | `grade_many` relative | relative, CPU time |",
                  "|---|---|---|---|---|"]
        for k, lab in LABELS.items():
            if k not in r["relative_to_grade_many"]:
                continue
            rel, relc = r["relative_to_grade_many"][k], r["relative_to_grade_many_cpu"][k]
            cpu_col = "—" if k == "grade_many_2_threads" else ("1.00×" if k == "grade_many" else f"{relc:.2f}×")
            lines.append(f"| {lab} | {r['rate_median'][k] / 1e3:.1f} k/s | {r['rate_best'][k] / 1e3:.1f} k/s | "
                         f"{'1.00×' if k == 'grade_many' else f'{rel:.2f}×'} | {cpu_col} |")
        for k, g in goals.get(name, {}).items():
            rel, relc = r["relative_to_grade_many"][k], r["relative_to_grade_many_cpu"][k]
            lines.append(f"\nGoal: grade_many ≥ {g}× {LABELS[k]}: measured {rel:.2f}× wall, {relc:.2f}× CPU time "
                         f"({'met' if rel >= g else 'NOT met'} on the wall ratio).")
        lines.append("")
    text = "\n".join(lines) + "\n"
    print(text)
    base = Path(args.out)
    base.parent.mkdir(parents=True, exist_ok=True)
    for path, body in ((base.with_suffix(".md"), text), (base.with_suffix(".json"), json.dumps(out, indent=1) + "\n")):
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(body, encoding="utf-8")
        os.replace(tmp, path)
    print(f"wrote {base.with_suffix('.md')} and {base.with_suffix('.json')}")
    return out


if __name__ == "__main__":
    main()
