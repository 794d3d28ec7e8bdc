"""Manoeuvre points: the c.g. positions where a mode loses its stability.

Two kinds (Campos & Marques 2021 §3.3, Table 13): of the *first* kind where an oscillatory mode's
real part crosses zero (a conjugate pair on the imaginary axis), of the *second* kind where a real
root crosses zero.

Two methods:

``paper``
    The seed's Eqs. (45)-(47): linear interpolation in the c.g. ``x`` of one mode quantity between
    the two c.g. positions, ``x* = (x1 q2 - x2 q1) / (q2 - q1)``. The text says ``q`` is the damping
    ratio for a mode oscillatory at both c.g. positions (Eq. 46c) and the larger real root
    ``lambda+`` for a split mode (Eq. 47). With ``quantity="real_part"`` the governing real part is
    interpolated for every mode, which is what reproduces most of Table 12 (see
    ``src/fbwhq/data/campos2021/audit.md``).
``exact``
    The stability matrix is interpolated (and extrapolated) linearly in ``x`` between the two models,
    ``A(x) = A1 + (x - x1)/(x2 - x1) (A2 - A1)``, and the zeros of the characteristic polynomial's
    constant term (second kind) and of its Hurwitz determinant (first kind) are found by
    root-finding (:func:`exact_points`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from .analysis import modes_of
from .errors import ModelError
from .model import LATERAL_STATES, LONGITUDINAL_STATES, LinearModel

__all__ = ["ManoeuvrePoint", "manoeuvre_points", "paper_points", "exact_points", "linear_zero", "pair_problems",
           "describe_cg_range", "PAIR_FIELDS", "PAIR_RTOL"]

#: Flight-condition fields two models of a c.g. pair must share (everything but the c.g.) [-].
PAIR_FIELDS = ("speed", "altitude", "mass", "mach", "flaps", "flight_phase", "category", "aircraft_class")
#: Relative tolerance on the numeric fields of :data:`PAIR_FIELDS` (the bundled files print 10 digits) [-].
PAIR_RTOL = 1e-6


def _design_of(model: LinearModel):
    """The design file a bundled case belongs to (``bwb1``, ``bwb2``), else None."""
    from .model import list_cases

    try:
        rows = {r["id"]: r for r in list_cases(None)}
    except Exception:  # noqa: BLE001 - no bundled list: nothing to compare
        return None
    row = rows.get(model.id)
    return None if row is None or model.provenance not in ("published", "reconstructed") else row.get("design")


def pair_problems(model_a: LinearModel, model_b: LinearModel) -> list[str]:
    """Why two models are not a c.g. pair of one aircraft in one flight condition, one sentence each
    (empty: they are). Manoeuvre points interpolate A linearly in the c.g. between the two models,
    which means something only when nothing but the c.g. differs."""
    out = []
    da, db = _design_of(model_a), _design_of(model_b)
    if da and db and da != db:
        out.append(f"different aircraft ({da}, {db}): {model_a.id} is {da}, {model_b.id} is {db}")
    ca, cb = model_a.condition, model_b.condition
    for f in PAIR_FIELDS:
        va, vb = getattr(ca, f, None), getattr(cb, f, None)
        if va is None or vb is None:
            continue
        if isinstance(va, (int, float)) and isinstance(vb, (int, float)):
            same = abs(va - vb) <= PAIR_RTOL * max(abs(va), abs(vb), 1e-300)
        else:
            same = va == vb
        if not same:
            out.append(f"condition.{f} differs: {va!r} ({model_a.id}) vs {vb!r} ({model_b.id})")
    return out


def describe_cg_range(rng, contiguous: bool | None, pair_cg, grid: tuple[float, float] | None = None) -> str:
    """A c.g. range [fraction of m.a.c.] in words: where it was extrapolated beyond the pair's c.g.
    positions ``pair_cg``, where it ends at the searched grid's edge ``grid`` (so it may go on
    beyond), and whether it is contiguous. ``rng`` None: nowhere on the grid."""
    if not rng:
        where = f" ({grid[0]:.3f} to {grid[1]:.3f})" if grid else ""
        return f"nowhere on the grid searched{where}"
    lo, hi = float(rng[0]), float(rng[1])
    x1, x2 = sorted(float(x) for x in pair_cg)
    txt = f"{lo:.3f} to {hi:.3f} m.a.c."
    notes = []
    if lo < x1 or hi > x2:
        notes.append(f"beyond the pair's {x1:.3f}/{x2:.3f} the matrix is extrapolated linearly")
    if grid is not None:
        tol = 1e-6 * max(1.0, abs(grid[0]), abs(grid[1]))  # the grid is rounded to 6 decimals
        edges = [e for e, x in (("lower", lo), ("upper", hi)) if abs(x - (grid[0] if e == "lower" else grid[1])) <= tol]
        if edges:
            notes.append(f"ends at the {' and '.join(edges)} edge of the grid searched ({grid[0]:.3f} to "
                         f"{grid[1]:.3f}), so it may extend further")
    if contiguous is False:
        notes.append("not contiguous: the target is lost somewhere inside this interval")
    return txt + (f" ({'; '.join(notes)})" if notes else "")



def linear_zero(x1: float, q1: float, x2: float, q2: float) -> float:
    """The seed's Eq. (46c)/(47): zero of the line through ``(x1, q1)`` and ``(x2, q2)``.

    ``x* = (x1 q2 - x2 q1) / (q2 - q1)`` [unit of x]; NaN when ``q1 == q2``.
    """
    if q1 == q2:
        return float("nan")
    return (x1 * q2 - x2 * q1) / (q2 - q1)


@dataclass(frozen=True)
class ManoeuvrePoint:
    """One manoeuvre point.

    Attributes
    ----------
    mode : str
        Mode that loses its stability [-].
    kind : int
        1 (oscillatory, real part of a pair crosses zero) or 2 (a real root crosses zero) [-].
    cg : float
        c.g. position of the crossing [fraction of m.a.c.].
    within : bool
        True if the point lies between the two models' c.g. positions (interpolated), False if
        extrapolated [-].
    method : str
        ``paper`` or ``exact`` [-].
    quantity : str
        What was interpolated or tracked [-].
    direction : str
        ``aft`` if the mode is unstable aft of the point, ``forward`` otherwise [-].
    """

    mode: str
    kind: int
    cg: float
    within: bool
    method: str
    quantity: str
    direction: str = ""

    def to_dict(self) -> dict:
        return {"mode": self.mode, "kind": self.kind, "cg": self.cg, "within": self.within,
                "method": self.method, "quantity": self.quantity, "direction": self.direction}


def _pair(model_a: LinearModel, model_b: LinearModel):
    for m in (model_a, model_b):
        if m.condition.cg is None:
            raise ModelError(f"{m.id}: condition.cg is needed for manoeuvre points")
    if model_a.states != model_b.states:
        raise ModelError(f"{model_a.id} and {model_b.id} have different states "
                         f"{list(model_a.states)} / {list(model_b.states)}")
    xa, xb = model_a.condition.cg, model_b.condition.cg
    if xa == xb:
        raise ModelError(f"{model_a.id} and {model_b.id} have the same c.g. ({xa}); two positions are needed")
    return (model_a, model_b) if xa < xb else (model_b, model_a)


def _governing(mode) -> float:
    return float(np.max(mode.eigenvalues.real))


def paper_points(model_a: LinearModel, model_b: LinearModel, quantity: str = "text") -> list[ManoeuvrePoint]:
    """The seed's linear-interpolation estimate, one point per mode (Eqs. 45-47).

    Parameters
    ----------
    quantity : {"text", "real_part"}
        ``text``: damping ratio for a mode oscillatory at both positions, else the larger real root
        (as the seed's text states); ``real_part``: the governing real part for every mode.
    """
    if quantity not in ("text", "real_part"):
        raise ModelError(f"quantity = {quantity!r}, expected 'text' or 'real_part'")
    a, b = _pair(model_a, model_b)
    x1, x2 = a.condition.cg, b.condition.cg
    ma, mb = modes_of(a.A, a.states), modes_of(b.A, b.states)
    out = []
    for name in ma:
        if name not in mb:
            continue
        both_osc = ma[name].oscillatory and mb[name].oscillatory
        if quantity == "text" and both_osc:
            q1, q2, what, kind = ma[name].zeta, mb[name].zeta, "zeta", 1
            unstable_aft = q2 < q1
        else:
            q1, q2 = _governing(ma[name]), _governing(mb[name])
            what = "real_part" if both_osc else "lambda_plus"
            kind = 1 if both_osc else 2
            unstable_aft = q2 > q1
        if q1 == q2:
            continue
        x = linear_zero(x1, q1, x2, q2)
        out.append(ManoeuvrePoint(name, kind, float(x), bool(x1 <= x <= x2), "paper", what,
                                  "aft" if unstable_aft else "forward"))
    return out


def _hurwitz_minor(coeffs: np.ndarray) -> float:
    """Hurwitz determinant Delta_(n-1) of ``s^n + a1 s^(n-1) + ... + an`` (``coeffs = [1, a1, .., an]``).

    With ``an != 0`` it vanishes exactly when a pair of roots lies on the imaginary axis
    (Routh-Hurwitz; Gantmacher 1959, Vol. II, Ch. XV).
    """
    n = len(coeffs) - 1
    if n < 2:
        return 1.0
    a = lambda k: coeffs[k] if 0 <= k <= n else 0.0  # noqa: E731
    H = np.array([[a(2 * (j + 1) - (i + 1)) for j in range(n - 1)] for i in range(n - 1)])
    return float(np.linalg.det(H))


def _poly_stack(M: np.ndarray) -> np.ndarray:
    """Real characteristic-polynomial coefficients ``[1, a1, .., an]`` of each matrix of the stack ``M``
    (K, n, n): :func:`numpy.poly` vectorised (batched eigenvalues, the same product of ``(s - lambda)``
    factors in the same order), equal to ``np.real(np.poly(M[k]))`` to round-off."""
    w = np.linalg.eigvals(M)
    K, n = w.shape
    c = np.zeros((K, n + 1), complex)
    c[:, 0] = 1.0
    for j in range(n):
        c[:, 1:j + 2] = c[:, 1:j + 2] - w[:, j:j + 1] * c[:, 0:j + 1]
    return c.real


def _hurwitz_minor_stack(coeffs: np.ndarray) -> np.ndarray:
    """:func:`_hurwitz_minor` of each row of ``coeffs`` (K, n + 1): the matrices built at once, one batched det."""
    K, n1 = coeffs.shape
    n = n1 - 1
    if n < 2:
        return np.ones(K)
    i = np.arange(n - 1)[:, None]
    j = np.arange(n - 1)[None, :]
    k = 2 * (j + 1) - (i + 1)
    ok = (k >= 0) & (k <= n)
    H = np.where(ok[None], coeffs[:, np.clip(k, 0, n)], 0.0)
    return np.linalg.det(H)


def _grid_tests(A1: np.ndarray, dA: np.ndarray, dx: np.ndarray) -> dict:
    """The two crossing tests of :func:`exact_points` on the whole grid ``A1 + dx dA``: kind 2 the constant
    term ``an``, kind 1 the Hurwitz determinant (``{2: (K,), 1: (K,)}``)."""
    c = _poly_stack(A1[None, :, :] + dx[:, None, None] * dA[None, :, :])
    return {2: c[:, -1], 1: _hurwitz_minor_stack(c)}


def exact_points(model_a: LinearModel, model_b: LinearModel, cg_range=(-0.5, 1.5),
                 n_grid: int = 401, *, grid_batched: bool = True) -> list[ManoeuvrePoint]:
    """c.g. positions where a root of the interpolated matrix ``A(x)`` reaches the imaginary axis.

    For each half of the model (longitudinal and lateral blocks; the whole matrix if it has only
    one), with ``s^n + a1 s^(n-1) + ... + an`` the characteristic polynomial of the block at ``x``:

    * second kind, a real root at the origin: ``an(x) = det(-A(x)) = 0``;
    * first kind, a conjugate pair at ``+/- i Omega``: the Hurwitz determinant ``Delta_(n-1)(x) = 0``
      with the pair found on the axis there.

    Both are smooth functions of ``x`` (polynomials for the linear family), so their zeros are found
    on a grid and refined with Brent's method; no mode tracking is needed. The mode is named by
    identifying the modes (from eigenvectors) at the crossing itself: near a neutral point the
    phugoid and short period exchange roots, and the root that crosses is named for what it is
    there.

    Parameters
    ----------
    cg_range : (float, float)
        c.g. interval searched [fraction of m.a.c.].
    n_grid : int
        Grid points before refinement [-].
    grid_batched : bool
        Evaluate the grid for all points at once (default; :func:`_grid_tests`); False: one
        :func:`numpy.poly` per point (the reference path, tests/test_checks_perf.py).
    """
    a, b = _pair(model_a, model_b)
    x1, x2 = a.condition.cg, b.condition.cg
    dA = (b.A - a.A) / (x2 - x1)
    lo, hi = min(cg_range[0], x1), max(cg_range[1], x2)
    xs = np.linspace(lo, hi, n_grid)
    halves = [LONGITUDINAL_STATES, LATERAL_STATES] if a.has_longitudinal and a.has_lateral else [a.states]

    def A_at(x):
        return a.A + (x - x1) * dA

    out = []
    for half in halves:
        idx = [a.index(s) for s in half]

        def poly(x, idx=idx):
            return np.real(np.poly(A_at(x)[np.ix_(idx, idx)]))

        tests = {2: lambda x: poly(x)[-1], 1: lambda x: _hurwitz_minor(poly(x))}
        grid = _grid_tests(a.A[np.ix_(idx, idx)], dA[np.ix_(idx, idx)], xs - x1) if grid_batched else None
        for kind, f in tests.items():
            # the signs on the grid bracket the zeros; brentq refines them with the scalar f
            vals = grid[kind] if grid is not None else np.array([f(x) for x in xs])
            for i in np.nonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)[0]:
                x = scipy.optimize.brentq(f, xs[i], xs[i + 1], xtol=1e-12)
                w = np.linalg.eigvals(A_at(x))
                k = int(np.argmin(np.abs(w.real) + (0 if kind == 2 else 1) * (np.abs(w.imag) < 1e-9)))
                z = w[k]
                if abs(z.real) > 1e-6 * max(1.0, abs(z)) or (kind == 1 and abs(z.imag) < 1e-9):
                    continue  # a Hurwitz zero with no root on the axis (another minor's sign change)
                modes = modes_of(A_at(x), a.states)
                name = next((n for n, m in modes.items() if np.min(np.abs(m.eigenvalues - z)) < 1e-9 * max(1, abs(z))),
                            "unnamed")
                wd = np.linalg.eigvals(A_at(x + 1e-6))
                after = wd[int(np.argmin(np.abs(wd - z)))].real  # the crossing root just aft
                out.append(ManoeuvrePoint(name, kind, float(x), bool(x1 <= x <= x2), "exact",
                                          "real_part" if kind == 1 else "real_root",
                                          "aft" if after > 0 else "forward"))
    return sorted(out, key=lambda p: p.cg)


def manoeuvre_points(model_a: LinearModel, model_b: LinearModel, method: str = "exact", **kw):
    """Manoeuvre points of a c.g. pair by ``method`` ``"paper"`` or ``"exact"``."""
    if method == "paper":
        return paper_points(model_a, model_b, **kw)
    if method == "exact":
        return exact_points(model_a, model_b, **kw)
    raise ModelError(f"method = {method!r}, expected 'paper' or 'exact'")
