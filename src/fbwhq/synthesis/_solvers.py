"""How the synthesis methods call Clarabel: on one thread.

Clarabel's sparse LDL factorisation (faer, chosen by its ``direct_solve_method = "auto"`` for the larger
KKT systems of the LMI designs) otherwise starts a Rust (rayon) thread pool in the calling process on its
first large enough solve. A process forked after that (the campaign's and ``design_all``'s pools fork)
inherits the pool's state but not its threads, and its first parallel factorisation waits for them for
ever: seen as ``design_all(workers=2)`` hanging in a worker's ``lmi_design`` after an ``lmi_design`` in the
parent. One thread per process is also what a pool of one busy process per core should use (as
:func:`fbwhq.executors.blas_threads` does for BLAS). The answers are the same: the 18 bundled cases' LMI
gains bit for bit (tests/test_solver_threads.py).
"""

from __future__ import annotations

#: Clarabel's ``max_threads`` for every solve fbwhq makes (0 would be Clarabel's default: all cores).
CLARABEL_THREADS = 1


def clarabel_cvxpy_options(solver: str) -> dict:
    """The keyword options for ``cvxpy.Problem.solve(solver=solver, ...)``: Clarabel's thread count when
    ``solver`` is Clarabel, nothing for another solver."""
    return {"max_threads": CLARABEL_THREADS} if str(solver).upper() == "CLARABEL" else {}
