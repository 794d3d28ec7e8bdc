"""Issue 16 (session 5, helper "robust"): the fast paths of the robustness check against their reference paths.

* :func:`fbwhq.design.checks._fast_levels` (the samples' modes named and graded together, no ``Mode`` objects or
  per-sample value dicts) gives the levels and eigenvalues of :func:`~fbwhq.design.checks._mode_rows` +
  :func:`~fbwhq.design.checks._batched_levels` (the per-sample rows, ``robust_verdicts(fast=False)``) on bundled
  cases, and ``robust_verdicts`` the same verdicts (hypothesis over seeds and perturbation sizes);
* a loop the fast path cannot take is left to the per-sample rows (same verdicts);
* the coincident-root cluster rule of the namer applies with the caller's eigenvectors (``eig=``) too: the
  roots of a cluster take the Schur projector, as on the reference path (``clusters=False``, the structured
  SQP's rule, does not).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fbwhq.design import checks
from fbwhq.grading import _load_spec
from fbwhq.loops.robustness import pass_fraction_of, uncertainty_from_model

from synthesis_support import designed_controller as _setup  # noqa: E402


@pytest.fixture(scope="module")
def designs():
    return {"2e-lqr": _setup("2e", "lqr"), "1d-structured": _setup("1d", "structured", variants=((True, True),)),
            "1a-place": _setup("1a", "place")}


def _loops(m, ctl, lim, A, B):
    out = []
    for i in range(len(A)):
        pm = m.replace(A=A[i], B=B[i])
        lp, _ = checks.aircraft_loop(pm, ctl, lim)
        out.append((pm, lp, lp.closed_loop()))
    return out


@pytest.mark.parametrize("name,rel", [("2e-lqr", 0.6), ("1d-structured", 0.4), ("1a-place", 0.4)])
def test_fast_levels_equal_the_per_sample_rows(designs, name, rel):
    m, spec, cls, cat, lim, ctl = designs[name]
    spec_obj = _load_spec(spec)
    A, B, _ = uncertainty_from_model(m, rel=rel).sample(30, seed=3)
    loops = _loops(m, ctl, lim, A, B)
    eigs = checks._eig_stack(np.array([x[2] for x in loops]))
    items = [(i, A_cl, list(lp.states), m, pm.A, eigs[i]) for i, (pm, lp, A_cl) in enumerate(loops)]
    levels, ws, left = checks._fast_levels(spec_obj, cls, cat, items)
    rows, ws_ref = [], {}
    for i, (pm, lp, A_cl) in enumerate(loops):
        w, vals, arr = checks._mode_rows(A_cl, list(lp.states), pm, spec_obj, eig=eigs[i])
        rows.append((i, vals, arr))
        ws_ref[i] = w
    ref, failed = checks._batched_levels(spec_obj, cls, cat, rows)
    assert not failed and not left
    assert levels == ref
    assert [list(levels[i]) for i in levels] == [list(ref[i]) for i in levels]  # the same order of the modes
    assert all(np.array_equal(ws[i], ws_ref[i]) for i in ws)
    graded = [v for lv in ref.values() for v in lv.values()]
    assert len(set(graded)) > 1   # not vacuous: more than one level among the samples


def _same_verdicts(m, spec, cls, cat, lim, ctl, A, B):
    fast = checks.robust_verdicts(m, ctl, lim, spec, cls, cat, 1, A, B)
    ref = checks.robust_verdicts(m, ctl, lim, spec, cls, cat, 1, A, B, fast=False)
    assert fast == ref
    assert [list(v.checks) for v in fast] == [list(v.checks) for v in ref]
    assert pass_fraction_of(fast).to_dict() == pass_fraction_of(ref).to_dict()
    return fast


@pytest.mark.parametrize("name", ["2e-lqr", "1d-structured", "1a-place"])
def test_robust_verdicts_fast_equal_the_reference(designs, name):
    m, spec, cls, cat, lim, ctl = designs[name]
    A, B, _ = uncertainty_from_model(m, rel=0.4).sample(40, seed=20261217)
    v = _same_verdicts(m, spec, cls, cat, lim, ctl, A, B)
    assert 0 < sum(x.passed for x in v) < len(v)   # some samples pass, some fail


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**31 - 1), rel=st.floats(0.05, 0.6))
def test_robust_verdicts_fast_equal_the_reference_on_random_samples(designs, seed, rel):
    m, spec, cls, cat, lim, ctl = designs["2e-lqr"]
    A, B, _ = uncertainty_from_model(m, rel=rel).sample(6, seed=seed)
    _same_verdicts(m, spec, cls, cat, lim, ctl, A, B)


def test_a_loop_the_fast_path_cannot_name_goes_to_the_per_sample_rows(designs, monkeypatch):
    import fbwhq.core.naming as naming

    m, spec, cls, cat, lim, ctl = designs["2e-lqr"]
    A, B, _ = uncertainty_from_model(m, rel=0.4).sample(10, seed=5)
    ref = checks.robust_verdicts(m, ctl, lim, spec, cls, cat, 1, A, B, fast=False)
    real = naming._closed_loop_groups
    calls = []

    def flaky(*a, **kw):
        calls.append(1)
        if len(calls) == 4:
            raise RuntimeError("cannot name this one")
        return real(*a, **kw)

    monkeypatch.setattr(naming, "_closed_loop_groups", flaky)
    spec_obj = _load_spec(spec)
    loops = _loops(m, ctl, lim, A, B)
    eigs = checks._eig_stack(np.array([x[2] for x in loops]))
    _, _, left = checks._fast_levels(spec_obj, cls, cat, [(i, x[2], list(x[1].states), m, x[0].A, eigs[i])
                                                           for i, x in enumerate(loops)])
    assert left == [3]
    calls.clear()
    assert checks.robust_verdicts(m, ctl, lim, spec, cls, cat, 1, A, B) == ref
    assert len(calls) == len(A) + 1   # every sample once on the fast path, the left one again on the rows


def _cluster_loop():
    """A closed loop over the 8 canonical states of case 2e and two actuators of the same bandwidth that nothing
    feeds back into (their rows are -20 on the diagonal): the root -20 twice, a cluster of coincident roots whose
    split between the two actuator states is decided by round-off in the eigenvectors."""
    from fbwhq import load_model

    m = load_model("2e")
    A = np.zeros((10, 10))
    A[:8, :8] = m.A
    A[:8, 8] = m.B[:, 0]
    A[:8, 9] = m.B[:, 1]
    A[8, 8] = A[9, 9] = -20.0
    names = list(m.states) + ["actuator:" + m.inputs[0], "actuator:" + m.inputs[1]]
    return A, names


def test_the_cluster_rule_applies_with_the_callers_eigenvectors(monkeypatch):
    import fbwhq.core.modes as modes
    from fbwhq.core.naming import _closed_loop_groups_reference, closed_loop_groups

    A, names = _cluster_loop()
    eig = checks._eig_vectors(A)
    w = eig[0]
    pair = sorted(np.nonzero(np.abs(w + 20.0) < 1e-9)[0].tolist())
    assert len(pair) == 2   # the cluster exists
    real = modes.spectral_projector
    groups = []
    monkeypatch.setattr(modes, "spectral_projector", lambda A_, e, g, **kw: groups.append(sorted(g)) or real(A_, e, g, **kw))
    g = closed_loop_groups(A, names, eig=eig)
    assert pair in groups   # the cluster took the Schur projector (the rule)
    ref = _closed_loop_groups_reference(A, names)
    assert {k: sorted(v) for k, v in g["airframe"].items()} == {k: sorted(v) for k, v in ref["airframe"].items()}
    assert sorted(map(sorted, g["augmented"].values())) == sorted(map(sorted, ref["augmented"].values()))
    groups.clear()
    closed_loop_groups(A, names, eig=eig, clusters=False)   # the structured SQP's rule: kappa alone
    assert pair not in groups
