"""Clarabel on one thread (fbwhq.synthesis._solvers): the same LMI answers, no Rust thread pool, a forked pool
after an in-process LMI design that does not hang.

Found in session 8 (issue 16's pools): ``design_all(workers=2)`` called after ``lmi_design`` had run in the
calling process hung for ever in a worker's Clarabel solve (py-spy: faer's parallel LDL in
``rayon_core::latch::LockLatch::wait_and_reset``). Clarabel's faer factorisation starts a rayon pool in the
process on its first large enough solve (the process' thread count 3 -> 5 after case 1a's LMI design); a
forked child inherits the pool's state without its threads. Each check runs in a fresh interpreter, so
that no thread pool is started in the test process (whose later tests fork pools).
"""

import os
import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("cvxpy")
pytest.importorskip("clarabel")

ENV = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path), PYTHONWARNINGS="ignore")


def _run(code: str, timeout: float = 300.0) -> str:
    try:
        p = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                           env=ENV, timeout=timeout)
    except subprocess.TimeoutExpired as e:   # the hang this guards against
        pytest.fail(f"timed out after {timeout:.0f} s (a forked worker waiting for a solver's threads?): {e}")
    assert p.returncode == 0, p.stderr[-3000:]
    return p.stdout


def test_lmi_one_thread_same_gains_and_no_thread_pool():
    """Cases 1a and 2e: the LMI design's gain with Clarabel on one thread equals, bit for bit, the one with
    Clarabel's default threads (max_threads = 0: all cores); on one thread the process starts no thread."""
    out = _run("""
        import os, numpy as np
        import fbwhq.synthesis._solvers as S
        from fbwhq.model import load_model
        from fbwhq.design import design
        threads = lambda: len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else -1
        models = [load_model(c) for c in ("1a", "2e")]
        t0 = threads()
        one = [np.asarray(design(m, target="level1", method="lmi").gain, float) for m in models]
        t1 = threads()
        S.CLARABEL_THREADS = 0
        default = [np.asarray(design(m, target="level1", method="lmi").gain, float) for m in models]
        t2 = threads()
        print("equal", all(np.array_equal(a, b) for a, b in zip(one, default)))
        print("threads", t0, t1, t2)
    """)
    lines = dict(line.split(" ", 1) for line in out.strip().splitlines() if " " in line)
    assert lines["equal"] == "True", out
    t0, t1, t2 = (int(x) for x in lines["threads"].split())
    if t0 >= 0:
        assert t1 == t0, f"one-thread solves started {t1 - t0} thread(s)"
        # (Clarabel's default starts its pool here: the switch above really changed the solves)
        assert t2 > t1, "Clarabel's default threads started no pool: this test no longer tells the two apart"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the campaign's pools fork on Linux")
def test_forked_design_pool_after_an_lmi_design_in_the_parent():
    """An LMI design in the parent, then LMI designs on a forked pool of 2 (fbwhq.executors.process_pool, as
    design_all and the campaign use): they finish, with the parent's gains."""
    out = _run("""
        import numpy as np
        from fbwhq.executors import process_pool
        from fbwhq.model import load_model
        from fbwhq.design import design

        def gain(case):
            return np.asarray(design(load_model(case), target="level1", method="lmi").gain, float)

        here = gain("1a")
        with process_pool(2) as ex:
            there = list(ex.map(gain, ["1a", "2e"], timeout=240))
        print("same", bool(np.array_equal(here, there[0])), there[1].shape)
    """, timeout=300.0)
    assert out.strip().startswith("same True"), out
