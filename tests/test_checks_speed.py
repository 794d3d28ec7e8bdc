"""Issue 16 (session 6, helper "checks"): the fast paths of the design checks against their reference paths.

* the c.g. grid of the manoeuvre check (``checks._target_on_grid``) with its well-conditioned points named and graded
  together by ``checks._fast_levels``: per point the levels of ``_mode_rows`` + ``_batched_levels`` (the session-5
  path, ``fast=False``) and the same booleans as that path and as ``closed_loop_assessment`` per point
  (``batched=False``), on bundled designs over a grid reaching 0.6 m.a.c. beyond the c.g. pair;
* a point the fast path leaves is judged by ``_mode_rows`` (the same booleans).
"""

from __future__ import annotations

import numpy as np
import pytest

from fbwhq import load_model
from fbwhq.design import checks
from fbwhq.grading import _load_spec
from fbwhq.seed.cases import cg_partner

from synthesis_support import designed_controller as _setup  # noqa: E402


@pytest.fixture(scope="module")
def designs():
    return {"2e-lqr": _setup("2e", "lqr"), "1d-structured": _setup("1d", "structured", variants=((True, True),)),
            "1a-place": _setup("1a", "place")}


def _grid(design):
    m, spec, cls, cat, lim, ctl = design
    p = cg_partner(m)
    p = load_model(p) if isinstance(p, str) else p
    a, b = sorted([m, p], key=lambda x: x.condition.cg)
    x1, x2 = a.condition.cg, b.condition.cg
    dA = (b.A - a.A) / (x2 - x1)
    names = list(checks.aircraft_loop(m, ctl, lim)[0].states)

    def close(Ap):
        return checks.aircraft_loop(m.replace(A=Ap), ctl, lim)[0].closed_loop()

    xs = np.unique(np.concatenate([np.linspace(x1 - 0.6, x2 + 0.6, 31), [x1, x2]]))
    return a, x1, dA, xs, close, names


@pytest.mark.parametrize("name", ["2e-lqr", "1d-structured", "1a-place"])
def test_cg_grid_fast_levels_equal_the_per_point_rows(designs, name):
    """The grid points as _target_on_grid hands them to _fast_levels (model ``a``, plant A(x), the batched eig):
    per point the levels and eigenvalues of _mode_rows (model a.replace(A=A(x))) + _batched_levels."""
    m, spec, cls, cat, lim, ctl = designs[name]
    a, x1, dA, xs, close, names = _grid(designs[name])
    spec_obj = _load_spec(spec)
    A_xs = [a.A + (x - x1) * dA for x in xs]
    A_cls = [np.asarray(close(A_x), float) for A_x in A_xs]
    eigs = checks._eig_stack(np.array(A_cls))
    items = [(k, A_cls[k], names, a, A_xs[k], e) for k, e in enumerate(eigs)
             if e is not None and np.linalg.cond(e[2]) <= checks.GRID_EIG_COND]
    assert len(items) > len(xs) // 2   # the fast path carries most of the grid
    levels, ws, left = checks._fast_levels(spec_obj, cls, cat, items)
    assert not left
    rows, ws_ref = [], {}
    for k, A_cl, _, _, A_x, e in items:
        w, vals, arr = checks._mode_rows(A_cl, names, a.replace(A=A_x), spec_obj, eig=e)
        rows.append((k, vals, arr))
        ws_ref[k] = w
    ref, failed = checks._batched_levels(spec_obj, cls, cat, rows)
    assert not failed
    assert levels == ref
    assert [list(levels[k]) for k in levels] == [list(ref[k]) for k in levels]
    assert all(np.array_equal(ws[k], ws_ref[k]) for k in ws)
    graded = {v for lv in ref.values() for v in lv.values()}
    assert len(graded) > 1   # not vacuous: the grid goes far enough for the levels to change


@pytest.mark.parametrize("name", ["2e-lqr", "1d-structured", "1a-place"])
def test_target_on_grid_fast_equals_the_session5_path_and_the_exact_path(designs, name, monkeypatch):
    m, spec, cls, cat, lim, ctl = designs[name]
    a, x1, dA, xs, close, names = _grid(designs[name])
    seen = []
    orig = checks._fast_levels

    def counting(spec_obj, cls_, cat_, items):
        seen.append(len(items))
        return orig(spec_obj, cls_, cat_, items)

    monkeypatch.setattr(checks, "_fast_levels", counting)
    for level in (1, 2, 3):
        fast = checks._target_on_grid(a, x1, dA, xs, close, names, spec, cls, cat, level)
        old = checks._target_on_grid(a, x1, dA, xs, close, names, spec, cls, cat, level, fast=False)
        ref = checks._target_on_grid(a, x1, dA, xs, close, names, spec, cls, cat, level, batched=False)
        assert fast == old == ref, (name, level)
    assert seen and min(seen) > 0   # the fast path was taken
    assert any(len(set(checks._target_on_grid(a, x1, dA, xs, close, names, spec, cls, cat, lv))) == 2
               for lv in (1, 2, 3))   # met somewhere and lost elsewhere on the grid, at some level


def test_a_grid_point_the_fast_path_leaves_goes_to_the_per_point_rows(designs, monkeypatch):
    m, spec, cls, cat, lim, ctl = designs["2e-lqr"]
    a, x1, dA, xs, close, names = _grid(designs["2e-lqr"])
    ref = checks._target_on_grid(a, x1, dA, xs, close, names, spec, cls, cat, 1, fast=False)
    orig = checks._fast_levels

    def leave_odd(spec_obj, cls_, cat_, items):
        lv, ws, left = orig(spec_obj, cls_, cat_, items)
        odd = [k for k in lv if k % 2]
        for k in odd:
            lv.pop(k)
            ws.pop(k)
        return lv, ws, sorted(left + odd)

    monkeypatch.setattr(checks, "_fast_levels", leave_odd)
    assert checks._target_on_grid(a, x1, dA, xs, close, names, spec, cls, cat, 1) == ref


@pytest.mark.parametrize("name", ["2e-lqr", "1d-structured", "1a-place"])
def test_closed_loop_fn_equals_aircraft_loop_bit_for_bit_on_the_cg_grid(designs, name):
    """checks.closed_loop_fn (the nominal loop as a template once it reproduced a loop off the nominal A) against
    aircraft_loop(...).closed_loop() rebuilt at every c.g. of a grid reaching 0.6 m.a.c. beyond the pair, and the
    manoeuvre record with it against the record with the loop rebuilt each time."""
    m, spec, cls, cat, lim, ctl = designs[name]
    a, x1, dA, xs, close_ref, names = _grid(designs[name])
    close = checks.closed_loop_fn(m, ctl, lim)
    assert np.array_equal(close(m.A), close_ref(m.A))   # the nominal A first: not the template's trial
    for x in xs:
        A_x = a.A + (x - x1) * dA
        assert np.array_equal(close(A_x), close_ref(A_x)), (name, x)
    p = cg_partner(m)
    p = load_model(p) if isinstance(p, str) else p
    level = 1
    new = checks.manoeuvre(m, p, checks.closed_loop_fn(m, ctl, lim), names, spec, cls, cat, level)
    ref = checks.manoeuvre(m, p, checks.closed_loop_fn(m, ctl, lim, template=False), names, spec, cls, cat, level)
    assert new == ref


def test_closed_loop_fn_tries_the_template_off_the_nominal_a_only(designs, monkeypatch):
    m, spec, cls, cat, lim, ctl = designs["2e-lqr"]
    tried = []
    orig = checks._LoopTemplate.of

    def of(*args):
        t = orig(*args)
        tried.append(t)
        return t

    monkeypatch.setattr(checks._LoopTemplate, "of", staticmethod(of))
    close = checks.closed_loop_fn(m, ctl, lim)
    close(m.A)
    close(m.A.copy())
    assert tried == []   # the nominal A cannot show whether the controller reads the plant
    A2 = m.A * 1.01
    assert np.array_equal(close(A2), checks.aircraft_loop(m.replace(A=A2), ctl, lim)[0].closed_loop())
    assert len(tried) == 1 and tried[0] is not None   # a state feedback: the template applies
    close(m.A * 0.99)
    assert len(tried) == 1


def test_closed_loop_fn_without_template_for_a_controller_that_reads_the_plant(designs, monkeypatch):
    """A loop gain that depends on the plant (as the structured SAS's n_z signal does): the template's trial fails,
    every later call rebuilds the loop (the same closed loops as aircraft_loop)."""
    m, spec, cls, cat, lim, ctl = designs["2e-lqr"]
    orig = checks.aircraft_loop

    def reading(model, controller, limits, **kw):
        loop, notes = orig(model, controller, limits, **kw)
        C = np.array(loop.C)
        C[0, 0] += 1e-3 * float(model.A[0, 0])   # a gain that reads the plant's A
        import dataclasses
        return dataclasses.replace(loop, C=C), notes

    monkeypatch.setattr(checks, "aircraft_loop", reading)
    close = checks.closed_loop_fn(m, ctl, lim)
    for f in (1.0, 1.02, 0.97, 1.05):
        A = m.A * f
        assert np.array_equal(close(A), reading(m.replace(A=A), ctl, lim)[0].closed_loop())
