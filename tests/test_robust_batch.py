"""Issue 16: the batched robustness verdicts (:func:`fbwhq.design.checks.robust_verdicts`) are the exact path's.

The exact path: :func:`robust_verdict` per sample with the Schur-projector namer (``_eig_vectors`` disabled);
the batched one: participation from eigenvectors and one :func:`fbwhq.core.hq.grade_mode_arrays` call per mode.
Compared sample by sample (every check, the score) and as the pass fraction's whole record.
"""

from __future__ import annotations

import numpy as np
import pytest

from fbwhq.design import checks
from fbwhq.loops.robustness import Verdict, pass_fraction, pass_fraction_of, uncertainty_from_model


from synthesis_support import designed_controller as _setup  # noqa: E402


@pytest.mark.parametrize("case,method,opts,rel", [("1d", "structured", {"variants": ((True, True),)}, 0.2),
                                                  ("2e", "lqr", {}, 0.5)])
def test_batched_verdicts_equal_the_exact_path(case, method, opts, rel, monkeypatch):
    m, spec, cls, cat, lim, ctl = _setup(case, method, **opts)
    A, B, _ = uncertainty_from_model(m, rel=rel).sample(40, seed=7)
    batched = checks.robust_verdicts(m, ctl, lim, spec, cls, cat, 1, A, B)
    exact_fn = checks.robust_verdict(m, ctl, lim, spec, cls, cat, 1)
    with monkeypatch.context() as mp:
        mp.setattr(checks, "_eig_vectors", lambda A_: None)  # the Schur-projector namer, grade_modes per sample
        exact = [exact_fn(A[i], B[i]) for i in range(len(A))]
        whole = pass_fraction(exact_fn, A, B).to_dict()
    assert batched == exact
    assert pass_fraction_of(batched).to_dict() == whole
    # the comparison is not vacuous: some samples fail, some pass
    assert 0 < sum(v.passed for v in batched) < len(batched)


def test_a_non_finite_sample_raises_as_on_the_exact_path():
    from fbwhq.errors import FbwhqError

    m, spec, cls, cat, lim, ctl = _setup("2e", "lqr")
    A, B, _ = uncertainty_from_model(m, rel=0.2).sample(3, seed=1)
    A = A.copy()
    A[1, 0, 0] = np.nan
    with pytest.raises(FbwhqError, match="A holds nan"):
        checks.robust_verdicts(m, ctl, lim, spec, cls, cat, 1, A, B)
    with pytest.raises(FbwhqError, match="A holds nan"):
        pass_fraction(checks.robust_verdict(m, ctl, lim, spec, cls, cat, 1), A, B)


def test_pass_fraction_of_counts_errors_as_pass_fraction_does():
    from fbwhq.loops.robustness import sample_verdict

    def verdict(A, B):
        if A[0, 0] > 0:
            raise RuntimeError("cannot judge")
        return {"x": A[0, 0] < -1}

    A = np.array([[[-2.0]], [[1.0]], [[-0.5]]])
    r1 = pass_fraction(verdict, A)
    r2 = pass_fraction_of([sample_verdict(verdict, a) for a in A])
    assert r1 == r2 and r1.errors == 1 and r1.passed == 1
