"""Issue 16 (session 5): the LQR weight search's fast paths give the answers of their reference paths.

* ``lqr._RootScreen`` (a failed verdict from the closed-loop roots alone): never True where ``satisfied`` is True,
  on every closed loop the bundled searches screen and on random perturbations of them (hypothesis);
* ``lqr_design`` against ``lqr._lqr_design_reference`` (every visit re-solved by ``control.lqr`` and checked by
  ``satisfied``): the same K to the bit, verdicts, violations, multipliers, history, notes and effort, at the
  margins the design uses (0.2; 1d also at 0.1, where its search never meets the targets);
* ``peak_demand`` against ``lqr._peak_demand_reference`` (the sample-by-sample recursion): the same peaks.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st_

from fbwhq import load_model
from fbwhq.core.constants import CANONICAL_STATES
from fbwhq.criteria import load_spec
from fbwhq.grading import resolve_class_category
from fbwhq.synthesis import lqr as lq
from fbwhq.synthesis.contract import DEFAULT_DEFLECTION, input_limits
from fbwhq.synthesis.from_spec import open_loop_inputs, targets_from_spec
from fbwhq.synthesis.targets import DesignTargets, ModeTarget, satisfied

CASES = ["1a", "1b", "1d", "1g", "2e", "2h"]


def _problem(case, margin=0.2):
    m = load_model(case)
    spec = load_spec("mil-f-8785c")
    cls, cat = resolve_class_category(m, None, None)
    _, oli = open_loop_inputs(m, spec, cls, cat)
    tg, _ = targets_from_spec(spec, cls, cat, 1, margin=margin, **oli)
    return m, tg


def _scales(m):
    lim = input_limits(m)
    return (lim.get("deflection_by_input") or DEFAULT_DEFLECTION, math.radians(20))


def _kw(m, input_max):
    return {"inputs": list(m.inputs), "speed": m.condition.speed, "input_max": input_max}


class _Spy:
    """Records the closed loops each screen judges."""

    def __init__(self, monkeypatch):
        self.screens = []
        unreachable = lq._RootScreen.unreachable

        def spy_screen(screen, A_cl):
            r = unreachable(screen, A_cl)
            self.screens.append((np.array(A_cl), r))
            return r

        monkeypatch.setattr(lq._RootScreen, "unreachable", spy_screen)


@pytest.mark.parametrize("case,margin", [(c, 0.2) for c in CASES] + [("1d", 0.1)])
def test_lqr_search_equals_reference_search(case, margin, monkeypatch):
    spy = _Spy(monkeypatch)
    m, tg = _problem(case, margin)
    for im in _scales(m):
        ref = lq._lqr_design_reference(m.A, m.B, list(m.states), tg, **_kw(m, im))
        new = lq.lqr_design(m.A, m.B, list(m.states), tg, **_kw(m, im))
        assert np.array_equal(new.K, ref.K)
        assert (new.ok, new.violations, new.margin_ok) == (ref.ok, ref.violations, ref.margin_ok)
        assert new.rho == ref.rho and new.history == ref.history and new.notes == ref.notes
        assert new.effort == ref.effort
        np.testing.assert_allclose(new.eigenvalues, np.linalg.eigvals(m.A - m.B @ new.K), rtol=1e-12, atol=1e-12)
    if case != "1d":  # 1d never meets the targets: no bisection, nothing screened
        assert sum(r for _, r in spy.screens) > 0


@pytest.mark.parametrize("case", CASES)
def test_root_screen_never_rejects_a_closed_loop_that_meets_the_targets(case, monkeypatch):
    spy = _Spy(monkeypatch)
    m, tg = _problem(case)
    for im in _scales(m):
        lq.lqr_design(m.A, m.B, list(m.states), tg, demand=False, **_kw(m, im))
    states = list(m.states)
    verdicts = [(r, satisfied(A_cl, states, tg, use_margin=True, tol=1e-9)[0]) for A_cl, r in spy.screens]
    assert not any(r and ok for r, ok in verdicts)
    if case != "1d":
        # the screen decides most of the bisection's failed sets (that is what it saves)
        failed = [r for r, ok in verdicts if not ok]
        assert sum(failed) >= 0.5 * len(failed) > 0


def _perturbed_loops():
    out = []
    for case in ("1a", "2e", "2h"):
        m, tg = _problem(case)
        K = lq.lqr_design(m.A, m.B, list(m.states), tg, demand=False, speed=m.condition.speed,
                          inputs=list(m.inputs)).K
        out.append((m, K))
    return out


_LOOPS = None


@settings(max_examples=120, deadline=None)
@given(st_.integers(0, 2), st_.integers(0, 2 ** 32 - 1), st_.floats(0.0, 0.4), st_.floats(0.3, 3.0),
       st_.floats(0.0, 0.05))
def test_root_screen_is_sound_on_perturbed_closed_loops(which, seed, margin, k_scale, noise):
    # invariant: unreachable(A_cl) implies not satisfied(A_cl, use_margin=True); on closed loops of bundled
    # cases with scaled gains, relative noise on A and targets at random margins
    global _LOOPS
    if _LOOPS is None:
        _LOOPS = _perturbed_loops()
    m, K = _LOOPS[which]
    rng = np.random.default_rng(seed)
    A = np.asarray(m.A, float) * (1 + noise * rng.normal(size=m.A.shape))
    A_cl = A - np.asarray(m.B, float) @ (k_scale * K)
    _, tg = _problem(m.id, margin)
    if lq._targets_unreachable(A_cl, list(m.states), tg):
        assert not satisfied(A_cl, list(m.states), tg, use_margin=True, tol=1e-9)[0]


@settings(max_examples=150, deadline=None)
@given(st_.integers(0, 2 ** 32 - 1), st_.sampled_from([CANONICAL_STATES[:4], CANONICAL_STATES[4:], CANONICAL_STATES]))
def test_root_screen_is_sound_on_random_systems_and_targets(seed, states):
    rng = np.random.default_rng(seed)
    n = len(states)
    A = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-1, 1, size=(n, 1))
    names = {4: ("phugoid", "short_period") if "u" in states else ("dutch_roll", "roll", "spiral"),
             8: ("phugoid", "short_period", "dutch_roll", "roll", "spiral")}[n]
    modes = {}
    for k in names:
        if k in ("roll", "spiral"):
            modes[k] = ModeTarget(real_max=float(rng.uniform(-2, 0.1)))
        else:
            modes[k] = ModeTarget(zeta_min=float(rng.uniform(0, 0.5)), omega_n_min=float(rng.uniform(0, 1)),
                                  omega_n_max=float(rng.uniform(1, 10)), zeta_max=float(rng.uniform(0.8, 2.0)))
    tg = DesignTargets(modes, margin=float(rng.uniform(0, 0.3)))
    if lq._targets_unreachable(A, list(states), tg):
        assert not satisfied(A, list(states), tg, use_margin=True, tol=1e-9)[0]


def test_root_screen_abstains_where_its_premises_fail():
    m, tg = _problem("2e")
    K = lq.lqr_design(m.A, m.B, list(m.states), tg, demand=False, speed=m.condition.speed, inputs=list(m.inputs)).K
    A_cl = np.asarray(m.A - m.B @ K, float)
    far = DesignTargets({"short_period": ModeTarget(omega_n_min=1e3)}, margin=0.0)  # met by no root
    assert lq._targets_unreachable(A_cl, list(m.states), far)
    # states not in canonical order: name the modes instead
    order = [4, 5, 6, 7, 0, 1, 2, 3]
    assert not lq._targets_unreachable(A_cl[np.ix_(order, order)], [m.states[i] for i in order], far)
    # a defective (repeated) root: abstain
    J = np.array([[-1.0, 1.0], [0.0, -1.0]])
    Ad = np.zeros((4, 4))
    Ad[:2, :2], Ad[2:, 2:] = J, np.array([[-2.0, 3.0], [-3.0, -2.0]])
    far4 = DesignTargets({"short_period": ModeTarget(omega_n_min=1e3)}, margin=0.0)
    assert not lq._targets_unreachable(Ad, list(CANONICAL_STATES[:4]), far4)


@pytest.mark.parametrize("case", CASES)
def test_peak_demand_equals_sample_by_sample_recursion(case):
    m, tg = _problem(case)
    K = lq.lqr_design(m.A, m.B, list(m.states), tg, demand=False, speed=m.condition.speed, inputs=list(m.inputs)).K
    xm = lq.default_state_max(list(m.states), m.condition.speed)
    for k in (1.0, 0.3):  # the design's gain, and a weaker one (slower modes, longer horizons)
        ref = lq._peak_demand_reference(m.A, m.B, k * K, list(m.states), list(m.inputs), xm)
        assert lq.peak_demand(m.A, m.B, k * K, list(m.states), list(m.inputs), xm) == ref
