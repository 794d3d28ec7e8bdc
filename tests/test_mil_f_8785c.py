"""Reference, boundary and property tests of the bundled MIL-F-8785C spec and the grader.

Every expected number is read from MIL-F-8785C (5 Nov 1980); printed page = PDF page of the scan.
"""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fbwhq.core.hq import grade_all, grade_mode
from fbwhq.criteria import CATEGORIES, CLASSES, SpecError, list_specs, load_spec

SPEC = load_spec("mil-f-8785c")
WORST = 4  # Level code of "worse than Level 3" (fbwhq.core.constants.LEVEL_WORSE)


def rank(level):
    assert level is not None, "a graded mode always has a Level"
    return level


def bound(mode, quantity, cls, cat, level, spec=SPEC, phase=None):
    """(min, max) of the single criterion on ``quantity`` at ``level`` for cls/cat."""
    hits = [c for c in spec.select(mode, cls, cat)
            if c.quantity == quantity and c.level == level
            and (c.flight_phases is None if phase is None else phase in (c.flight_phases or ()))]
    assert len(hits) <= 1, hits
    return (hits[0].min, hits[0].max) if hits else None


# ------------------------------------------------------------------ reference tests
def test_mil_f_8785c_identity():
    assert "mil-f-8785c" in list_specs()
    assert SPEC.id == "mil-f-8785c" and SPEC.version == "1980-11-05"
    assert SPEC.cap_convention == "omega_n_sq_over_n_alpha"
    assert all(c.source.startswith("MIL-F-8785C") for c in SPEC.criteria)


def test_mil_f_8785c_phugoid_3_2_1_2():
    # 3.2.1.2, p. 12: Level 1 zeta_p at least 0.04; Level 2 at least 0; Level 3 T2 at least 55 s.
    for cls in CLASSES:
        for cat in CATEGORIES:
            assert bound("phugoid", "zeta", cls, cat, 1) == (0.04, None)
            assert bound("phugoid", "zeta", cls, cat, 2) == (0.0, None)
            assert bound("phugoid", "time_to_double", cls, cat, 3) == (55.0, None)
    # An unstable oscillatory phugoid: T2 = ln2/(-zeta omega_n).
    g = grade_mode(SPEC, "phugoid", {"zeta": -0.01, "omega_n": 0.1}, "III", "B")
    assert g.level == 3 and math.isclose(g.value, -0.01)  # deciding: zeta for Level 2
    g = grade_mode(SPEC, "phugoid", {"zeta": -0.2, "omega_n": 0.1}, "III", "B")
    assert g.level == 4 and math.isclose(g.value, math.log(2) / 0.02)


@pytest.mark.parametrize("cat, l1, l2, l3", [
    # Table IV, p. 13: Category A and C / Category B; Level 3 has no maximum ('-').
    ("A", (0.35, 1.30), (0.25, 2.00), (0.15, None)),
    ("C", (0.35, 1.30), (0.25, 2.00), (0.15, None)),
    ("B", (0.30, 2.00), (0.20, 2.00), (0.15, None)),
])
def test_mil_f_8785c_table_iv(cat, l1, l2, l3):
    for cls in CLASSES:
        assert bound("short_period", "zeta", cls, cat, 1) == l1
        assert bound("short_period", "zeta", cls, cat, 2) == l2
        assert bound("short_period", "zeta", cls, cat, 3) == l3


def test_mil_f_8785c_cap_figure_1():
    # Figure 1 (Category A), p. 14: CAP lines 0.28/3.6 (L1), 0.16/10.0 (L2), 0.16 (L3);
    # omega_nsp floors 1.0 (L1) and 0.6 (L2); no n/alpha floor.
    for cls in CLASSES:
        assert bound("cap", "cap", cls, "A", 1) == (0.28, 3.6)
        assert bound("cap", "cap", cls, "A", 2) == (0.16, 10.0)
        assert bound("cap", "cap", cls, "A", 3) == (0.16, None)
        assert bound("cap", "omega_n", cls, "A", 1) == (1.0, None)
        assert bound("cap", "omega_n", cls, "A", 2) == (0.6, None)
        assert bound("cap", "omega_n", cls, "A", 3) is None
        assert all(bound("cap", "n_alpha", cls, "A", lv) is None for lv in (1, 2, 3))


def test_mil_f_8785c_cap_figure_2():
    # Figure 2 (Category B), p. 15: CAP lines only: 0.085/3.6, 0.038/10.0, 0.038.
    for cls in CLASSES:
        assert bound("cap", "cap", cls, "B", 1) == (0.085, 3.6)
        assert bound("cap", "cap", cls, "B", 2) == (0.038, 10.0)
        assert bound("cap", "cap", cls, "B", 3) == (0.038, None)
        for lv in (1, 2, 3):
            assert bound("cap", "omega_n", cls, "B", lv) is None
            assert bound("cap", "n_alpha", cls, "B", lv) is None


@pytest.mark.parametrize("cls, w1, na1, w2, na2, w3", [
    # Figure 3 (Category C), p. 16: class-specific boxes (values read off the grid; 0.86 and
    # 1.7 are not on grid lines, see docs/mil-f-8785c.md) and the Level 3 note (> 0.6 rad/s).
    ("I", 0.86, 2.7, 0.6, 1.7, 0.6),
    ("II-C", 0.86, 2.7, 0.6, 1.7, 0.6),
    ("IV", 0.86, 2.7, 0.6, 1.7, 0.6),
    ("II-L", 0.7, 2.0, 0.4, 1.0, None),
    ("III", 0.7, 2.0, 0.4, 1.0, None),
])
def test_mil_f_8785c_cap_figure_3(cls, w1, na1, w2, na2, w3):
    assert bound("cap", "cap", cls, "C", 1) == (0.16, 3.6)
    assert bound("cap", "cap", cls, "C", 2) == (0.096, 10.0)
    assert bound("cap", "cap", cls, "C", 3) == (0.096, None)
    assert bound("cap", "omega_n", cls, "C", 1) == (w1, None)
    assert bound("cap", "n_alpha", cls, "C", 1) == (na1, None)
    assert bound("cap", "omega_n", cls, "C", 2) == (w2, None)
    assert bound("cap", "n_alpha", cls, "C", 2) == (na2, None)
    assert bound("cap", "omega_n", cls, "C", 3) == (None if w3 is None else (w3, None))
    assert bound("cap", "n_alpha", cls, "C", 3) is None


def test_mil_f_8785c_cap_from_omega_and_n_alpha():
    # CAP = omega_nsp^2/(n/alpha) (right-hand scale of Figures 1-3).
    g = grade_mode(SPEC, "cap", {"omega_n": 2.0, "n_alpha": 10.0}, "IV", "A")
    assert g.level == 1
    g = grade_mode(SPEC, "cap", {"omega_n": 1.5, "n_alpha": 10.0}, "IV", "A")  # CAP 0.225
    assert g.level == 2 and g.criterion["id"] == "cap-A-L1"
    assert math.isclose(g.margin, 0.225 - 0.28)


_TABLE_VI = [
    # (level, category, classes, min zeta_d, min zeta_d*omega_nd, min omega_nd): Table VI, p. 22
    (1, "A", ("I", "IV"), 0.19, 0.35, 1.0),
    (1, "A", ("II-L", "II-C", "III"), 0.19, 0.35, 0.4),
    (1, "B", CLASSES, 0.08, 0.15, 0.4),
    (1, "C", ("I", "II-C", "IV"), 0.08, 0.15, 1.0),
    (1, "C", ("II-L", "III"), 0.08, 0.10, 0.4),
    (2, "A", CLASSES, 0.02, 0.05, 0.4),
    (2, "B", CLASSES, 0.02, 0.05, 0.4),
    (2, "C", CLASSES, 0.02, 0.05, 0.4),
    (3, "A", CLASSES, 0.0, 0.0, 0.4),  # Level 3 product '-' (0, raised by the increment)
    (3, "B", CLASSES, 0.0, 0.0, 0.4),
    (3, "C", CLASSES, 0.0, 0.0, 0.4),
]


@pytest.mark.parametrize("level, cat, classes, z, zw, w", _TABLE_VI)
def test_mil_f_8785c_table_vi(level, cat, classes, z, zw, w):
    for cls in classes:
        assert bound("dutch_roll", "zeta", cls, cat, level) == (z, None)
        assert bound("dutch_roll", "zeta_omega_n", cls, cat, level) == (zw, None)
        assert bound("dutch_roll", "omega_n", cls, cat, level) == (w, None)
    # Row 'A (CO and GA), IV': zeta_d 0.4, omega_nd 1.0, product '-'.
    assert bound("dutch_roll", "zeta", "IV", "A", 1, phase="CO") == (0.4, None)
    assert bound("dutch_roll", "omega_n", "IV", "A", 1, phase="GA") == (1.0, None)
    assert bound("dutch_roll", "zeta_omega_n", "IV", "A", 1, phase="CO") is None


@pytest.mark.parametrize("level, k", [(1, 0.014), (2, 0.009), (3, 0.005)])
def test_mil_f_8785c_table_vi_phi_beta_increment(level, k):
    # Text below Table VI, p. 22: when omega_nd^2 |phi/beta|_d > 20 (rad/s)^2 the minimum
    # zeta_d*omega_nd is increased by k (omega_nd^2 |phi/beta|_d - 20).
    for c in SPEC.criteria:
        if c.mode == "dutch_roll" and c.quantity == "zeta_omega_n" and c.level == level:
            assert c.increment is not None
            assert (c.increment.quantity, c.increment.threshold, c.increment.coefficient) == (
                "omega_n2_phi_beta", 20.0, k)
    # Category B Level 1: omega_nd = 2, |phi/beta| = 7.5 -> 30, required 0.15 + 0.014*10 = 0.29.
    base = {"omega_n": 2.0, "phi_beta": 7.5}
    assert grade_mode(SPEC, "dutch_roll", {**base, "zeta": 0.146}, "I", "B").level == 1
    g = grade_mode(SPEC, "dutch_roll", {**base, "zeta": 0.144}, "I", "B")
    assert g.level == 2 and g.criterion["id"] == "dr-zw-L1-B-I-II-IV"
    assert math.isclose(g.criterion["min"], 0.29) and math.isclose(g.margin, 0.288 - 0.29)
    # below the threshold nothing changes
    g = grade_mode(SPEC, "dutch_roll", {"omega_n": 2.0, "phi_beta": 4.0, "zeta": 0.081},
                   "I", "B")
    assert g.level == 1 and not g.notes


def test_mil_f_8785c_table_vi_class_iii_zeta_cap():
    # Table VI footnote *, p. 22: a zeta_d of 0.7 is the maximum required for Class III.
    v = {"zeta": 0.75, "omega_n": 0.45}  # zeta*omega = 0.3375 < 0.35 (Category A Level 1)
    assert grade_mode(SPEC, "dutch_roll", v, "III", "A").level == 1
    assert grade_mode(SPEC, "dutch_roll", v, "II-L", "A").level == 2
    assert grade_mode(SPEC, "dutch_roll", {"zeta": 0.69, "omega_n": 0.45}, "III", "A").level == 2


def test_mil_f_8785c_table_vi_co_ga_row():
    v = {"zeta": 0.3, "omega_n": 2.0}
    g = grade_mode(SPEC, "dutch_roll", v, "IV", "A")
    assert g.level == 1 and any("CO, GA" in n for n in g.notes)
    g = grade_mode(SPEC, "dutch_roll", v, "IV", "A", flight_phase="CO")
    assert g.level == 2 and g.criterion["id"] == "dr-zeta-L1-A-COGA-IV"
    assert grade_mode(SPEC, "dutch_roll", v, "IV", "A", flight_phase="RC").level == 1


_TABLE_VII = [
    # (category, classes, L1, L2, L3): Table VII, p. 23 (max tau_R, s)
    ("A", ("I", "IV"), 1.0, 1.4, 10.0),
    ("A", ("II-L", "II-C", "III"), 1.4, 3.0, 10.0),
    ("B", CLASSES, 1.4, 3.0, 10.0),
    ("C", ("I", "II-C", "IV"), 1.0, 1.4, 10.0),
    ("C", ("II-L", "III"), 1.4, 3.0, 10.0),
]


@pytest.mark.parametrize("cat, classes, l1, l2, l3", _TABLE_VII)
def test_mil_f_8785c_table_vii(cat, classes, l1, l2, l3):
    for cls in classes:
        assert bound("roll", "time_constant", cls, cat, 1) == (None, l1)
        assert bound("roll", "time_constant", cls, cat, 2) == (None, l2)
        assert bound("roll", "time_constant", cls, cat, 3) == (None, l3)


def test_mil_f_8785c_table_vii_unstable_roll_root():
    g = grade_mode(SPEC, "roll", {"time_constant": -0.5}, "IV", "A")
    assert g.level == 4 and any("divergent" in n for n in g.notes)


@pytest.mark.parametrize("cat, l1, l2, l3", [
    # Table VIII, p. 23: minimum time to double amplitude, s ('greater than').
    ("A", 12.0, 8.0, 4.0), ("C", 12.0, 8.0, 4.0), ("B", 20.0, 8.0, 4.0),
])
def test_mil_f_8785c_table_viii(cat, l1, l2, l3):
    for cls in CLASSES:
        assert bound("spiral", "time_to_double", cls, cat, 1) == (l1, None)
        assert bound("spiral", "time_to_double", cls, cat, 2) == (l2, None)
        assert bound("spiral", "time_to_double", cls, cat, 3) == (l3, None)
    for stable in (None, math.inf):
        assert grade_mode(SPEC, "spiral", {"time_to_double": stable}, "I", cat).level == 1


def test_mil_f_8785c_roll_spiral_3_3_1_4():
    # 3.3.1.4, p. 23: none allowed in CO/GA-type phases (Category A); B and C: zeta*omega
    # must exceed 0.5 / 0.3 / 0.15 rad/s.
    for cat in ("B", "C"):
        assert bound("roll_spiral", "zeta_omega_n", "III", cat, 1) == (0.5, None)
        assert bound("roll_spiral", "zeta_omega_n", "III", cat, 2) == (0.3, None)
        assert bound("roll_spiral", "zeta_omega_n", "III", cat, 3) == (0.15, None)
        g = grade_mode(SPEC, "roll_spiral", {"zeta": 0.5, "omega_n": 0.8}, "III", cat)
        assert g.level == 2
        assert grade_mode(SPEC, "roll_spiral", {"present": False}, "III", cat).level == 1
    assert grade_mode(SPEC, "roll_spiral", {"zeta": 0.9, "omega_n": 3.0}, "IV", "A").level == 4
    assert grade_mode(SPEC, "roll_spiral", {"present": False}, "IV", "A").level == 1


# ------------------------------------------------------------------ boundary tests
def _nominal(spec, mode, cls, cat, phase):
    """A value per quantity inside every bound of every Level (quantities set independently)."""
    out = {}
    crits = [c for c in spec.select(mode, cls, cat)
             if c.flight_phases is None or phase in c.flight_phases]
    for qn in {c.quantity for c in crits}:
        los = [c.min for c in crits if c.quantity == qn and c.min is not None]
        his = [c.max for c in crits if c.quantity == qn and c.max is not None]
        lo, hi = (max(los) if los else None), (min(his) if his else None)
        if lo is not None and hi is not None:
            out[qn] = 0.5 * (lo + hi)
        elif lo is not None:
            out[qn] = lo + 0.5 * max(abs(lo), 0.1)
        else:
            out[qn] = 0.5 * hi
    return out


def _boundary_cases(spec):
    for c in spec.criteria:
        for cls in c.classes:
            for cat in c.categories:
                for side in ("min", "max"):
                    if getattr(c, side) is not None:
                        yield pytest.param(spec, c, cls, cat, side,
                                           id=f"{spec.id}:{c.id}:{cls}:{cat}:{side}")


def check_boundary(spec, c, cls, cat, side):
    phase = c.flight_phases[0] if c.flight_phases else None
    values = _nominal(spec, c.mode, cls, cat, phase)
    assert grade_mode(spec, c.mode, values, cls, cat, phase).level == 1
    b = getattr(c, side)
    if c.quantity == "present":
        inside, outside, at = 0.0, 1.0, None
    else:
        eps = 1e-6 * max(1.0, abs(b))
        inside, outside = (b + eps, b - eps) if side == "min" else (b - eps, b + eps)
        at = b
    g_in = grade_mode(spec, c.mode, {**values, c.quantity: inside}, cls, cat, phase)
    assert g_in.level <= c.level, (c.id, g_in)
    g_out = grade_mode(spec, c.mode, {**values, c.quantity: outside}, cls, cat, phase)
    assert rank(g_out.level) > c.level, (c.id, g_out)
    assert g_out.criterion is not None and g_out.criterion["source"]
    if at is not None:
        g_at = grade_mode(spec, c.mode, {**values, c.quantity: at}, cls, cat, phase)
        if c.strict:
            assert rank(g_at.level) > c.level, (c.id, "strict bound must exclude equality")
        else:
            assert g_at.level <= c.level


@pytest.mark.parametrize("spec, c, cls, cat, side", list(_boundary_cases(SPEC)))
def test_mil_f_8785c_boundaries(spec, c, cls, cat, side):
    check_boundary(spec, c, cls, cat, side)


# ------------------------------------------------------------------ property tests
classes = st.sampled_from(CLASSES)
cats = st.sampled_from(CATEGORIES)
frac = st.floats(0.0, 1.0)


def _lv(mode, v, cls, cat):
    return rank(grade_mode(SPEC, mode, v, cls, cat).level)


@settings(max_examples=150, deadline=None)
@given(cls=classes, cat=cats, z=st.floats(-0.5, 1.5), dz=st.floats(0, 1),
       w=st.floats(0.01, 2.0))
def test_property_phugoid(cls, cat, z, dz, w):
    assert _lv("phugoid", {"zeta": z + dz, "omega_n": w}, cls, cat) <= _lv(
        "phugoid", {"zeta": z, "omega_n": w}, cls, cat)


@settings(max_examples=150, deadline=None)
@given(cls=classes, cat=cats, z=st.floats(-0.5, 4.0), t=frac)
def test_property_short_period(cls, cat, z, t):
    better = z + t * (0.8 - z)  # towards a point inside every Level 1 band of Table IV
    assert _lv("short_period", {"zeta": better}, cls, cat) <= _lv(
        "short_period", {"zeta": z}, cls, cat)


@settings(max_examples=150, deadline=None)
@given(cls=classes, cat=cats, cap=st.floats(0.001, 30.0), t=frac, w=st.floats(0.05, 5.0),
       dw=st.floats(0, 3), na=st.floats(0.2, 50.0), dna=st.floats(0, 20))
def test_property_cap(cls, cat, cap, t, w, dw, na, dna):
    worse = {"cap": cap, "omega_n": w, "n_alpha": na}
    better = {"cap": cap + t * (1.0 - cap), "omega_n": w + dw, "n_alpha": na + dna}
    assert _lv("cap", better, cls, cat) <= _lv("cap", worse, cls, cat)


@settings(max_examples=150, deadline=None)
@given(cls=classes, cat=cats, z=st.floats(-0.2, 1.0), dz=st.floats(0, 0.5),
       w=st.floats(0.05, 4.0), dw=st.floats(0, 2.0), pb=st.floats(0.0, 20.0),
       dpb=st.floats(0, 20.0))
def test_property_dutch_roll(cls, cat, z, dz, w, dw, pb, dpb):
    # Higher damping (at fixed omega_nd and |phi/beta|) is never worse; lower |phi/beta| is never
    # worse; without |phi/beta|, higher omega_nd is never worse. (With a large |phi/beta|, a
    # higher omega_nd can be worse: that is the 3.3.1.1 increment, not a grader defect.)
    assert _lv("dutch_roll", {"zeta": z + dz, "omega_n": w, "phi_beta": pb}, cls, cat) <= _lv(
        "dutch_roll", {"zeta": z, "omega_n": w, "phi_beta": pb}, cls, cat)
    assert _lv("dutch_roll", {"zeta": z, "omega_n": w, "phi_beta": pb}, cls, cat) <= _lv(
        "dutch_roll", {"zeta": z, "omega_n": w, "phi_beta": pb + dpb}, cls, cat)
    assert _lv("dutch_roll", {"zeta": z, "omega_n": w + dw}, cls, cat) <= _lv(
        "dutch_roll", {"zeta": z, "omega_n": w}, cls, cat)


@settings(max_examples=150, deadline=None)
@given(cls=classes, cat=cats, tau=st.floats(-5.0, 20.0).filter(lambda x: abs(x) > 1e-6),
       t=st.floats(0.01, 1.0))
def test_property_roll(cls, cat, tau, t):
    better = tau * t if tau > 0 else abs(tau) + 0.01  # any convergent root beats a divergent one
    assert _lv("roll", {"time_constant": better}, cls, cat) <= _lv(
        "roll", {"time_constant": tau}, cls, cat)


@settings(max_examples=150, deadline=None)
@given(cls=classes, cat=cats, t2=st.floats(0.1, 100.0), dt=st.floats(0, 100.0))
def test_property_spiral(cls, cat, t2, dt):
    assert _lv("spiral", {"time_to_double": t2 + dt}, cls, cat) <= _lv(
        "spiral", {"time_to_double": t2}, cls, cat)
    assert _lv("spiral", {"time_to_double": None}, cls, cat) <= _lv(
        "spiral", {"time_to_double": t2}, cls, cat)


@settings(max_examples=150, deadline=None)
@given(cls=classes, cat=cats, z=st.floats(0.0, 1.0), w=st.floats(0.0, 3.0),
       dz=st.floats(0, 1.0))
def test_property_roll_spiral(cls, cat, z, w, dz):
    assert _lv("roll_spiral", {"zeta": z + dz, "omega_n": w}, cls, cat) <= _lv(
        "roll_spiral", {"zeta": z, "omega_n": w}, cls, cat)
    assert _lv("roll_spiral", {"present": False}, cls, cat) <= _lv(
        "roll_spiral", {"zeta": z, "omega_n": w}, cls, cat)


# ------------------------------------------------------------------ grader behaviour
def test_missing_quantity_is_not_evaluated():
    g = grade_mode(SPEC, "cap", {"omega_n": 2.0}, "III", "C")  # no n/alpha -> no CAP
    assert g.status == "incomplete" and g.level == 4
    assert any("cap-C-L3" in s for s in g.not_evaluated)
    assert any("n_alpha" in s for s in g.not_evaluated)


def test_unknown_inputs_raise():
    with pytest.raises(ValueError, match="omega"):
        grade_mode(SPEC, "roll", {"omega": 1.0}, "I", "A")
    with pytest.raises(ValueError, match="aircraft_class"):
        grade_mode(SPEC, "roll", {"time_constant": 1.0}, "V", "A")
    with pytest.raises(ValueError, match="category"):
        grade_mode(SPEC, "roll", {"time_constant": 1.0}, "I", "D")
    with pytest.raises(ValueError, match="time_to_double"):
        grade_mode(SPEC, "spiral", {"time_to_double": -3.0}, "I", "A")
    with pytest.raises(ValueError, match="flight_phase"):
        grade_mode(SPEC, "roll", {"time_constant": 1.0}, "I", "A", flight_phase="PA")


def test_class_ii_generic():
    # Category B roll: Table VII does not distinguish II-L/II-C; Category C does.
    assert grade_mode(SPEC, "roll", {"time_constant": 1.2}, "II", "B").level == 1
    with pytest.raises(ValueError, match="II-L"):
        grade_mode(SPEC, "roll", {"time_constant": 1.2}, "II", "C")


def test_grade_all_and_to_dict():
    res = grade_all(SPEC, {
        "phugoid": {"zeta": 0.05, "omega_n": 0.1},
        "short_period": {"zeta": 0.7, "omega_n": 3.0},
        "cap": {"omega_n": 3.0, "n_alpha": 20.0},
        "dutch_roll": {"zeta": 0.2, "omega_n": 1.5, "phi_beta": 3.0},
        "roll": {"time_constant": 0.5},
        "spiral": {"time_to_double": None},
        "roll_spiral": {"present": False},
    }, "IV", "A", flight_phase="CO")
    assert {m: g.level for m, g in res.items()} == {
        "phugoid": 1, "short_period": 1, "cap": 1, "dutch_roll": 2, "roll": 1, "spiral": 1,
        "roll_spiral": 1}
    text = json.dumps([g.to_dict() for g in res.values()], allow_nan=False)
    assert "MIL-F-8785C" in text


# ------------------------------------------------------------------ spec validation
GOOD = """
schema_version = 1
id = "t"
title = "t"
document = "t"
version = "1"

[[criterion]]
id = "{id}"
mode = "{mode}"
quantity = "{quantity}"
level = {level}
min = {min}
max = {max}
classes = {classes}
categories = {categories}
source = "{source}"
"""
DEFAULTS = dict(id="e1", mode="roll", quantity="time_constant", level=1, min=0.0, max=1.0,
                classes='["I"]', categories='["A"]', source="somewhere, p. 1")


def _write(tmp_path, text):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


def test_spec_validation_good(tmp_path):
    s = load_spec(_write(tmp_path, GOOD.format(**DEFAULTS)))
    assert s.criteria[0].classes == ("I",) and s.criteria[0].max == 1.0


def test_load_spec_parses_a_changed_file_again(tmp_path):
    """load_spec keeps parsed specs keyed on the file's bytes (issue 16): the same bytes give the same
    spec as a fresh parse, an edited file is parsed again, a bad edit is refused."""
    from fbwhq.criteria.spec import parse_spec
    from fbwhq._io import parse_toml

    p = _write(tmp_path, GOOD.format(**DEFAULTS))
    a, b = load_spec(p), load_spec(p)
    assert a is b and a == parse_spec(parse_toml(p.read_text(), str(p)), str(p))
    p.write_text(GOOD.format(**{**DEFAULTS, "max": 2.0}))
    assert load_spec(p).criteria[0].max == 2.0
    p.write_text(GOOD.format(**{**DEFAULTS, "min": 3.0}))
    with pytest.raises(SpecError):
        load_spec(p)
    assert load_spec("mil-f-8785c") is load_spec("mil-f-8785c")


@pytest.mark.parametrize("key, value, needle", [
    ("mode", "wobble", "'wobble'"),
    ("quantity", "colour", "'colour'"),
    ("classes", '["V"]', "'V'"),
    ("categories", '["D"]', "'D'"),
    ("level", 4, "level = 4"),
    ("min", 2.0, "min = 2.0 > max = 1.0"),
    ("source", "", "source"),
])
def test_spec_validation_errors(tmp_path, key, value, needle):
    p = _write(tmp_path, GOOD.format(**{**DEFAULTS, key: value}))
    with pytest.raises(SpecError) as e:
        load_spec(p)
    msg = str(e.value)
    assert "bad.toml" in msg and "criterion[0]" in msg and "'e1'" in msg and needle in msg


def test_spec_validation_structure(tmp_path):
    base = GOOD.format(**DEFAULTS)
    cases = [
        (base.replace("version = \"1\"", "version = \"1\"\ncolour = 1"), "colour"),
        (base + 'flavour = "x"\n', "flavour"),
        (base.replace("schema_version = 1", "schema_version = 2"), "schema_version"),
        (base.replace('source = "somewhere, p. 1"', ""), "missing 'source'"),
        (base.replace("min = 0.0\nmax = 1.0", ""), "neither 'min' nor 'max'"),
        (base + base[base.index("[[criterion]]"):], "used twice"),
        (base + "[[criterion\n", "malformed TOML"),
        (base.replace('id = "t"', 'id = "t"\ncap_convention = "x"'), "cap_convention"),
    ]
    for text, needle in cases:
        with pytest.raises(SpecError, match=needle) as e:
            load_spec(_write(tmp_path, text))
        assert "bad.toml" in str(e.value)


def test_spec_unknown_name():
    with pytest.raises(SpecError, match="mil-f-8785c"):
        load_spec("no-such-spec")
    assert issubclass(SpecError, ValueError)
