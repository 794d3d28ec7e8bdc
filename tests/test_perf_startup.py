"""Issue 16: the command line runs BLAS single-threaded (fbwhq._startup.BLAS_THREAD_VARIABLES); a library
import, or a caller's own setting, is left alone."""

import os
import subprocess
import sys

CODE = "import sys; sys.argv = [{argv!r}]; import fbwhq, os; print(os.environ.get('OPENBLAS_NUM_THREADS'))"


def _run(argv, env_extra=None):
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")}
    env.update(env_extra or {})
    r = subprocess.run([sys.executable, "-c", CODE.format(argv=argv)], capture_output=True, text=True, env=env,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_command_line_sets_one_blas_thread():
    assert _run("fbwhq") == "1"


def test_library_import_and_caller_setting_left_alone():
    assert _run("script.py") == "None"
    assert _run("fbwhq", {"OPENBLAS_NUM_THREADS": "2"}) == "2"


def test_analyse_path_imports_no_optimiser_or_solver():
    """Issue 16 (`fbwhq analyse 1a` <= 1.5x `import numpy, scipy.linalg`): the analyse/grade path imports
    neither scipy.optimize (LOES fits import it when they run) nor control, casadi, cvxpy or matplotlib."""
    code = ("import sys, io, contextlib; sys.argv = ['fbwhq', 'analyse', '1a']\n"
            "from fbwhq import cli\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    rc = cli.main(['analyse', '1a'])\n"
            "heavy = [m for m in ('scipy.optimize', 'control', 'casadi', 'cvxpy', 'matplotlib') if m in sys.modules]\n"
            "print(rc, heavy)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "0 []", r.stdout


def test_design_path_imports_no_report_or_unused_solver():
    """Issue 16 (`fbwhq design 2e --target level1` <= 2x its dependency imports): the design command imports
    no report code (its elapsed-time notice is fbwhq._io.elapsed_notice, not fbwhq.report.campaign's) and
    neither CasADi nor cvxpy when no method that needs them runs (2e: structured, then LQR; docs/design.md)."""
    code = ("import sys, io, contextlib; sys.argv = ['fbwhq', 'design', '2e']\n"
            "from fbwhq import cli\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    rc = cli.main(['design', '2e', '--target', 'level1', '--json'])\n"
            "unneeded = sorted(m for m in sys.modules if m.split('.')[0] in ('casadi', 'cvxpy')\n"
            "                  or m == 'fbwhq.report' or m.startswith('fbwhq.report.') or m == 'fbwhq.plots')\n"
            "print(rc, 'control' in sys.modules, unneeded)")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "0 True []", r.stdout


def test_importing_fbwhq_design_imports_no_optimiser_or_solver():
    """`import fbwhq.design` (reading a design file, a warm campaign) pays for no optimiser: scipy.optimize
    comes with the manoeuvre points when they are computed or printed, the solvers with their methods."""
    code = ("import sys\nimport fbwhq.design\nfrom fbwhq.design import read_design, DesignResult\n"
            "print(sorted(m for m in ('scipy.optimize', 'control', 'casadi', 'cvxpy', 'clarabel', 'matplotlib',\n"
            "                         'fbwhq.manoeuvre', 'fbwhq.report') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]", r.stdout
