"""Issue 16 (session 6, helper "checks"): the mu upper bound's Osborne start with less call overhead.

``margins._osborne_start`` gives ``margins._osborne_start_reference``'s numbers bit for bit: on the S - I/2 matrices
of bundled designs' loops over their whole frequency grid, and on random complex matrices of 2 to 4 loops with rows
scaled over many decades, zero rows and columns (hypothesis); the multi-loop disk margin is the same dict with it on
and off.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fbwhq.design import checks
from fbwhq.loops import margins as mg

from synthesis_support import designed_controller as _setup  # noqa: E402


@pytest.fixture(scope="module")
def loops():
    out = {}
    for name, d in {"2e-lqr": _setup("2e", "lqr"),
                    "1d-structured": _setup("1d", "structured", variants=((True, True),))}.items():
        m, spec, cls, cat, lim, ctl = d
        out[name] = checks.aircraft_loop(m, ctl, lim)[0]
    return out


def _grid_matrices(loop):
    lo, hi = mg.frequency_range(loop.A, loop.closed_loop())
    w = np.concatenate([[0.0], mg._grid(loop.A, lo, hi, n=600)])
    I = np.eye(loop.n_inputs)
    Lw = mg.freqresp(loop.A, loop.B, loop.C, loop.D, w)
    return np.linalg.inv(I[None] + Lw) - I[None] / 2


@pytest.mark.parametrize("name", ["2e-lqr", "1d-structured"])
def test_osborne_start_bit_for_bit_on_the_loop_grid(loops, name):
    Mw = _grid_matrices(loops[name])
    assert Mw.shape[1] == 3
    for M in Mw:
        assert np.array_equal(mg._osborne_start(M), mg._osborne_start_reference(M), equal_nan=True)


@settings(max_examples=200, deadline=None)
@given(st.integers(2, 4), st.integers(0, 2**32 - 1), st.lists(st.integers(-200, 200), min_size=4, max_size=4),
       st.sampled_from(["none", "row", "col"]))
def test_osborne_start_bit_for_bit_on_random_matrices(p, seed, exps, zero):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(p, p)) + 1j * rng.normal(size=(p, p))
    M = (10.0 ** np.array(exps[:p], float))[:, None] * M
    if zero == "row":
        M[p - 1] = 0
    elif zero == "col":
        M[:, 0] = 0
    assert np.array_equal(mg._osborne_start(M), mg._osborne_start_reference(M), equal_nan=True)


def test_multiloop_disk_margin_is_the_same_with_the_reference_start(loops, monkeypatch):
    loop = loops["2e-lqr"]
    new = mg.multiloop_disk_margin(loop)
    monkeypatch.setattr(mg, "OSBORNE_DIRECT", False)
    ref = mg.multiloop_disk_margin(loop)
    assert new == ref
    assert 0 < new["alpha"] < np.inf
