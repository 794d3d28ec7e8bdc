"""Stability margins at the actuator inputs: classical (both directions), delay and disk margins.

Conventions (docs/loops.md):

- The loop is closed by negative unit feedback ``u = -y``; the characteristic equation of a SISO loop is
  ``1 + k L(s) = 0`` with nominal ``k = 1``.
- **Gain margins** are factors ``k`` on the loop gain at which the closed loop loses stability, read at
  the phase crossovers (``Im L(jw) = 0``, ``Re L(jw) < 0``, including ``w = 0`` when ``L(0)`` is finite),
  ``k = -1 / L(jw_pc)``. The *upward* margin is the smallest ``k > 1`` (a gain increase of
  ``20 log10 k`` dB, positive); the *downward* margin the largest ``k < 1`` (a gain reduction, negative
  dB; it exists when the open loop is unstable or conditionally stable). No crossing: infinite.
  Each finite margin is verified by the closed-loop eigenvalues at ``k (1 -/+ 1e-4)``.
- **Phase margin** at each gain crossover (``|L(jw_gc)| = 1``): ``PM = wrap(angle L(jw_gc) + 180 deg)``
  in ``(-180, 180]`` deg: the extra phase *lag* that puts ``L(jw_gc)`` on ``-1``. Positive = room for
  lag (delay); negative = a phase *lead* of ``|PM|`` destabilises (typical of loops with unstable open-loop
  poles at their lower crossovers; the closed loop may still be stable). The reported phase margin is the
  one of smallest ``|PM|``. No crossover: infinite.
- **Delay margin** of a loop: the smallest pure delay that destabilises it,
  ``min over crossovers of ((PM mod 360 deg) in rad) / w_gc`` [s]; infinite without a gain crossover.
- **Frequency range**: ``[w_lo, w_hi]`` with ``w_hi = max(100, 10 * max |eigenvalue|)`` over the loop's
  ``A`` and ``A_cl``, ``w_lo = min(1e-4, 0.1 * smallest nonzero |eigenvalue|)`` (not below 1e-7), plus
  ``w = 0``. Crossings above ``w_hi`` are not searched (none is physical there; python-control's
  crossings at 1e7 rad/s are round-off): a margin is infinite when no crossing exists in the range.
- **Disk margins** (balanced, skew sigma = 0), Seiler, Packard & Gahinet, "An Introduction to Disk
  Margins [Lecture Notes]", IEEE Control Systems Magazine 40(5):78-95, Oct. 2020: the loop tolerates
  every simultaneous multiplicative perturbation ``L -> L F`` with ``F = diag((1 + d_i/2)/(1 - d_i/2))``,
  ``|d_i| < alpha``; ``alpha_max = 1 / max_w mu_Delta(S(jw) - I/2)``, ``S = (I + L)^-1``, ``Delta`` complex
  diagonal. For one loop ``mu = |S - 1/2| = |(1 - L)/(1 + L)| / 2``. The disk gives the gain range
  ``[(1 - a/2)/(1 + a/2), (1 + a/2)/(1 - a/2)]`` and phase ``+/- 2 atan(a/2)``. ``mu`` is computed by its
  D-scaled upper bound ``min_D sigma_max(D M D^-1)`` (exact for up to three complex scalar blocks:
  Doyle 1982, IEE Proc. D 129(6)); the lower bound ``max_Q rho(Q M)`` over diagonal unitary ``Q`` is
  computed at the worst frequency as a check. An unstable nominal closed loop has disk margin 0.
- **Infinite margins** are ``math.inf`` in Python; in ``to_dict()`` every margin is a table
  ``{"factor", "dB", "deg", "s", "frequency", "infinite"}`` with ``null`` values and ``"infinite": true``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import FbwhqError

__all__ = ["LoopMargins", "MarginReport", "frequency_range", "freqresp", "point_response", "siso_margins", "loop_margins",
           "margins_at_inputs", "disk_margin_siso", "multiloop_disk_margin", "disk_gain_phase", "DISK_CITATION"]

DISK_CITATION = ("Seiler, P.; Packard, A.; Gahinet, P. An Introduction to Disk Margins [Lecture Notes]. "
                 "IEEE Control Systems Magazine 40(5):78-95, October 2020 (balanced disk, skew 0)")
W_HI_FLOOR = 100.0      # [rad/s] the top of the range is at least this
W_HI_FACTOR = 10.0      # times the fastest eigenvalue of the loop or the closed loop
W_LO_CEIL = 1e-4        # [rad/s]
N_GRID = 3000
VERIFY_REL = 1e-4


#: numpy's own linear-algebra kernels (singular values, eigenvalues, solve) called without the wrappers of
#: :func:`numpy.linalg.svd`, :func:`~numpy.linalg.eigvals`, :func:`~numpy.linalg.solve` where they are called thousands
#: of times on small matrices (:func:`_sigma_of`, :func:`_mu_lower`, :func:`point_response`): the same LAPACK calls on the
#: same numbers, bit for bit (tests/test_gate_speed.py). False, or a numpy without them: the public functions.
DIRECT_KERNELS = True
try:  # numpy keeps its gufuncs here (numpy 2: svd; 1.26 names it svd_n, not used); absent: the public functions
    from numpy.linalg import _umath_linalg as _ul
except ImportError:  # pragma: no cover -- another numpy
    _ul = None
_SVD_N, _EIGVALS, _SOLVE = (getattr(_ul, k, None) for k in ("svd", "eigvals", "solve"))


def _checked_kernels(svd, eigvals, solve):
    """The kernels that give what the public functions give on a small complex matrix (a numpy whose private
    gufuncs take other arguments, or compute something else, falls back to the public functions, kernel by kernel)."""
    M = np.array([[1.0 + 0.5j, -2.0], [0.25j, 3.0 - 1.0j]])
    rhs = np.array([[1.0 + 0.0j], [2.0 - 1.0j]])
    checks = ((svd, lambda k: k(M, signature="D->d"), lambda: np.linalg.svd(M, compute_uv=False)),
              (eigvals, lambda k: k(M, signature="D->D"), lambda: np.linalg.eigvals(M)),
              (solve, lambda k: k(M[None], rhs[None], signature="DD->D")[0], lambda: np.linalg.solve(M, rhs)))
    out = []
    for kernel, call, public in checks:
        try:
            ok = kernel is not None and np.array_equal(np.asarray(call(kernel)), np.asarray(public()))
        except Exception:  # noqa: BLE001 -- another signature: not used
            ok = False
        out.append(kernel if ok else None)
    return tuple(out)


_SVD_N, _EIGVALS, _SOLVE = _checked_kernels(_SVD_N, _EIGVALS, _SOLVE)


def _fin(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _margin_dict(**kw):
    d = {k: _fin(v) if isinstance(v, (int, float)) or v is None else v for k, v in kw.items()}
    d["infinite"] = any(isinstance(v, float) and math.isinf(v) for k, v in kw.items() if k != "frequency")
    return d


# ------------------------------------------------------------------------ frequency response
def freqresp(A, B, C, D, w) -> np.ndarray:
    """``C (jw I - A)^-1 B + D`` at the frequencies ``w`` [rad/s]: shape ``(len(w), p_out, p_in)``.

    Batched :func:`numpy.linalg.solve`; agrees with :func:`control.frequency_response` (tested).
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    C = np.asarray(C, float)
    D = np.asarray(D, float)
    w = np.atleast_1d(np.asarray(w, float))
    N = A.shape[0]
    if N == 0:
        return np.broadcast_to(D.astype(complex), (len(w),) + D.shape).copy()
    M = 1j * w[:, None, None] * np.eye(N)[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (len(w),) + B.shape))
    return C[None] @ X + D[None]


def point_response(A, B, C, D):
    """``f(x) = freqresp(A, B, C, D, [x])[0]`` for one frequency ``x`` at a time (the refinements call it hundreds
    of times per loop): the matrices converted once, the same operations as :func:`freqresp` on the same numbers."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    C = np.asarray(C, float)
    D = np.asarray(D, float)
    N = A.shape[0]
    # numpy's solve kernel without the wrapper of numpy.linalg.solve (DIRECT_KERNELS; the same call on the same numbers;
    # a result that is not finite goes through the wrapper, which raises as before)
    kernel = _SOLVE if DIRECT_KERNELS else None
    if N == 0 or kernel is None:
        return lambda x: freqresp(A, B, C, D, [x])[0]
    eye, A1 = np.eye(N)[None], A[None]
    Bc = np.broadcast_to(B.astype(complex), (1,) + B.shape)
    C1, D1 = C[None], D[None]
    solve, errstate = np.linalg.solve, np.errstate

    def f(x):
        M = 1j * np.array([float(x)])[:, None, None] * eye - A1
        with errstate(invalid="ignore"):   # a singular matrix: NaN here, then the wrapper raises
            X = kernel(M, Bc, signature="DD->D")
        if not np.isfinite(X).all():
            X = solve(M, Bc)  # singular: raises as freqresp does
        return (C1 @ X + D1)[0]
    return f


#: The frequency grids of the margins by one eigen-decomposition (:func:`grid_response`); False: by
#: :func:`freqresp` (the reference path, tests/test_checks_perf.py).
MODAL_GRID = True
#: :func:`grid_response` uses the eigen-decomposition only where the eigenvector matrix is this well
#: conditioned and no frequency comes within GRID_GAP x max(1, |lambda|max) of an eigenvalue.
GRID_COND = 1e6
GRID_GAP = 1e-6


def grid_response(A, B, C, D, w) -> np.ndarray:
    """:func:`freqresp` on a frequency grid by one eigen-decomposition ``A = V diag(lambda) V^-1``:
    ``L(jw) = (C V) diag(1 / (jw - lambda)) (V^-1 B) + D``, O(N) per frequency instead of a solve. Falls back to
    :func:`freqresp` where ``V`` is ill conditioned (:data:`GRID_COND`) or a frequency is within
    :data:`GRID_GAP` of an eigenvalue on the axis. The grid values only bracket crossings and start the
    refinements, which evaluate :func:`freqresp` itself; agrees with it to round-off (tested)."""
    A = np.asarray(A, float)
    w = np.atleast_1d(np.asarray(w, float))
    if not MODAL_GRID or A.shape[0] == 0:
        return freqresp(A, B, C, D, w)
    lam, V = np.linalg.eig(A)
    scale = max(1.0, float(np.max(np.abs(lam))))
    if not (np.all(np.isfinite(lam)) and np.linalg.cond(V) <= GRID_COND):
        return freqresp(A, B, C, D, w)
    gap = 1j * w[:, None] - lam[None, :]
    if np.min(np.abs(gap)) <= GRID_GAP * scale:
        return freqresp(A, B, C, D, w)
    Bt = np.linalg.solve(V, np.asarray(B, float).astype(complex))
    Ct = np.asarray(C, float) @ V
    return np.einsum("ok,wk,ki->woi", Ct, 1.0 / gap, Bt) + np.asarray(D, float)[None]


def frequency_range(*matrices) -> tuple[float, float]:
    """``(w_lo, w_hi)`` [rad/s] from the eigenvalues of the given state matrices (see module docstring)."""
    mags = np.concatenate([np.abs(np.linalg.eigvals(np.asarray(M, float))) for M in matrices if np.size(M)]
                          or [np.zeros(0)])
    mags = mags[np.isfinite(mags)]
    w_hi = max(W_HI_FLOOR, W_HI_FACTOR * float(mags.max())) if mags.size else W_HI_FLOOR
    nz = mags[mags > 1e-9]
    w_lo = max(1e-7, min(W_LO_CEIL, 0.1 * float(nz.min()))) if nz.size else W_LO_CEIL
    return w_lo, w_hi


def _grid(A, w_lo, w_hi, n=N_GRID):
    ev = np.linalg.eigvals(A) if np.size(A) else np.zeros(0)
    extra = []
    for z in ev:
        m = abs(z.imag) if abs(z.imag) > 0 else abs(z)
        if w_lo < m < w_hi:
            extra += [m * f for f in (0.98, 0.995, 1.0, 1.005, 1.02)]
    w = np.unique(np.concatenate([np.logspace(math.log10(w_lo), math.log10(w_hi), n), np.array(extra)]))
    return w


def _closed_stable(A, b, c, d, k) -> bool:
    """Is ``1 + k L`` stable? (eigenvalues of ``A - k b (1 + k d)^-1 c`` strictly in the left half plane)."""
    den = 1.0 + k * float(d[0, 0])
    if den == 0:
        return False
    Acl = A - (k / den) * (b @ c)
    return bool(np.all(np.linalg.eigvals(Acl).real < 0)) if Acl.size else True


# ------------------------------------------------------------------------ SISO margins
@dataclass(frozen=True)
class LoopMargins:
    """Margins of one SISO loop (SI: rad/s, s; gains as factors, phases in degrees). See module docstring."""

    name: str
    closed_loop_stable: bool
    gain_up: float                 # factor > 1 or inf
    gain_up_frequency: float | None
    gain_down: float               # factor < 1, or 0.0 when no reduction destabilises
    gain_down_frequency: float | None
    phase_margin_deg: float        # smallest |PM| (signed) or inf
    phase_crossover_frequency: float | None  # the gain crossover w_gc of that PM
    delay_margin: float            # [s] or inf
    delay_margin_frequency: float | None
    disk_margin: float             # alpha (balanced) or 0 if unstable
    disk_margin_frequency: float | None
    phase_crossovers: tuple = ()   # ((w, k), ...) every phase crossover in range
    gain_crossovers: tuple = ()    # ((w, PM_deg, delay_s), ...)
    verified: dict = field(default_factory=dict)
    frequency_range: tuple = ()
    notes: tuple = ()

    @property
    def gain_up_dB(self) -> float:
        return 20.0 * math.log10(self.gain_up) if math.isfinite(self.gain_up) else math.inf

    @property
    def gain_down_dB(self) -> float:
        return 20.0 * math.log10(self.gain_down) if self.gain_down > 0 else -math.inf

    @property
    def gain_margin_dB(self) -> float:
        """The smaller of the two gain margins in |dB| (the classical "gain margin", both directions)."""
        return min(abs(self.gain_up_dB), abs(self.gain_down_dB))

    def to_dict(self) -> dict:
        dg_lo, dg_hi, dpm = disk_gain_phase(self.disk_margin)
        return {
            "name": self.name, "closed_loop_stable": self.closed_loop_stable,
            "gain_margin_up": _margin_dict(factor=self.gain_up, dB=self.gain_up_dB, frequency=self.gain_up_frequency),
            "gain_margin_down": _margin_dict(factor=self.gain_down if self.gain_down > 0 else 0.0,
                                             dB=self.gain_down_dB, frequency=self.gain_down_frequency),
            "gain_margin_dB": _fin(self.gain_margin_dB),
            "phase_margin": _margin_dict(deg=self.phase_margin_deg, frequency=self.phase_crossover_frequency),
            "delay_margin": _margin_dict(s=self.delay_margin, frequency=self.delay_margin_frequency),
            "disk_margin": {"alpha": float(self.disk_margin), "frequency": _fin(self.disk_margin_frequency),
                            "gain_range": [_fin(dg_lo), _fin(dg_hi)], "phase_deg": _fin(dpm)},
            "phase_crossovers": [{"frequency": float(w), "gain_factor": float(k)} for w, k in self.phase_crossovers],
            "gain_crossovers": [{"frequency": float(w), "phase_margin_deg": float(p), "delay_s": _fin(t)}
                                for w, p, t in self.gain_crossovers],
            "verified": dict(self.verified), "frequency_range": list(self.frequency_range),
            "notes": list(self.notes),
        }


def disk_gain_phase(alpha: float):
    """Gain range and phase of the balanced disk of size ``alpha``: ``(g_lo, g_hi, phase_deg)``.

    ``g_hi = (1 + a/2)/(1 - a/2)`` (inf for ``a >= 2``), ``g_lo = 1 / g_hi``, phase ``2 atan(a/2)`` [deg].
    """
    a = float(alpha)
    if a <= 0:
        return 1.0, 1.0, 0.0
    g_hi = math.inf if a >= 2 else (1 + a / 2) / (1 - a / 2)
    return (0.0 if math.isinf(g_hi) else 1.0 / g_hi), g_hi, math.degrees(2 * math.atan(a / 2))


def _refine(f, a, b):
    from scipy.optimize import brentq  # noqa: PLC0415

    try:
        return brentq(f, a, b, xtol=1e-12, rtol=1e-12, maxiter=200)
    except ValueError:
        return 0.5 * (a + b)


def _maximise(f, w, i, bound=None):
    """Local refinement of a grid maximum of ``f`` at ``w[i]`` (bounded scalar search in log w).

    ``bound``: ``bound(x) >= f(x)`` (cheap): where the search's maximum reaches ``bound(w[i])``, it is kept without
    evaluating ``f(w[i])`` (the comparison below could only keep it too: the same answer)."""
    from scipy.optimize import minimize_scalar  # noqa: PLC0415

    lo = w[max(i - 1, 0)]
    hi = w[min(i + 1, len(w) - 1)]
    if hi <= lo or lo <= 0:
        return w[i], f(w[i])
    r = minimize_scalar(lambda t: -f(math.exp(t)), bounds=(math.log(lo), math.log(hi)), method="bounded",
                        options={"xatol": 1e-10})
    if bound is not None and SKIP_BOUNDED_END and -r.fun >= bound(w[i]):
        return math.exp(r.x), -r.fun
    fw = f(w[i])   # once (f is deterministic; for the multi-loop bound each value is an optimisation)
    if -r.fun >= fw:
        return math.exp(r.x), -r.fun
    return w[i], fw


#: :func:`_maximise` keeps the search's maximum without the last evaluation at the grid point where a cheap
#: upper bound of that value shows it cannot win (False: always evaluated, the reference; tests/test_gate_speed.py).
SKIP_BOUNDED_END = True


def disk_margin_siso(A, b, c, d, w=None, *, stable: bool | None = None, Lw=None):
    """Balanced disk margin ``alpha`` of one loop and its frequency ``(alpha, w_alpha)``.

    ``alpha = 2 / max_w |(1 - L)/(1 + L)|`` (module docstring), 0 when the closed loop is unstable.
    ``Lw``: ``L`` on the grid ``w`` when the caller has it (:func:`siso_margins`; the same values as
    :func:`freqresp` computes here, frequency by frequency).
    """
    A, b, c, d = (np.atleast_2d(np.asarray(x, float)) for x in (A, b, c, d))
    if stable is None:
        stable = _closed_stable(A, b, c, d, 1.0)
    if not stable:
        return 0.0, None
    if w is None:
        lo, hi = frequency_range(A, A - b @ c / (1 + d[0, 0]))
        w = np.concatenate([[0.0], _grid(A, lo, hi)]) if _finite_dc(A) else _grid(A, lo, hi)

    at = point_response(A, b, c, d)

    def mu(x):
        L = at(x)[0, 0]
        return abs((1 - L) / (1 + L)) / 2

    if Lw is None or len(Lw) != len(w):
        Lw = freqresp(A, b, c, d, w)[:, 0, 0]
    vals = np.abs((1 - Lw) / (1 + Lw)) / 2
    # |S - 1/2| -> 1/2 where L -> 0 (alpha 2) and where |L| -> inf; the max is at least that
    i = int(np.argmax(vals))
    wm, m = _maximise(mu, w, i) if w[i] > 0 else (w[i], vals[i])
    return (1.0 / m if m > 0 else math.inf), float(wm)


def _finite_dc(A) -> bool:
    if not np.size(A):
        return True
    return bool(np.min(np.abs(np.linalg.eigvals(A))) > 1e-10 * max(1.0, np.abs(A).max()))


def siso_margins(A, b, c, d=None, *, name: str = "loop", w_range=None) -> LoopMargins:
    """All margins of the SISO loop ``L(s) = c (sI - A)^-1 b + d`` closed by ``u = -y`` (module docstring).

    Parameters
    ----------
    A, b, c, d : array_like
        Shapes ``(N, N)``, ``(N, 1)``, ``(1, N)``, ``(1, 1)`` (``d`` default 0).
    w_range : (float, float), optional
        ``(w_lo, w_hi)`` [rad/s]; default :func:`frequency_range` of ``A`` and ``A_cl``.
    """
    A = np.atleast_2d(np.asarray(A, float))
    N = A.shape[0]
    b = np.asarray(b, float).reshape(N, 1)
    c = np.asarray(c, float).reshape(1, N)
    d = np.zeros((1, 1)) if d is None else np.asarray(d, float).reshape(1, 1)
    if 1.0 + d[0, 0] == 0:
        raise FbwhqError(f"loop {name!r}: 1 + D = 0: the loop u = -y is not well posed")
    Acl = A - b @ c / (1.0 + d[0, 0])
    stable = bool(np.all(np.linalg.eigvals(Acl).real < 0))
    lo, hi = w_range if w_range is not None else frequency_range(A, Acl)
    if not (0 < lo < hi):
        raise FbwhqError(f"w_range = {w_range!r}: expected 0 < w_lo < w_hi [rad/s]")
    w = _grid(A, lo, hi)
    dc = _finite_dc(A)
    # L at 0 (finite DC gain) and on the grid in one batched solve: the disk margin below reuses it
    Lw0 = grid_response(A, b, c, d, np.concatenate([[0.0], w]) if dc else w)[:, 0, 0]
    Lw = Lw0[1:] if dc else Lw0
    notes = []

    at = point_response(A, b, c, d)

    def L1(x):
        return at(x)[0, 0]

    # ---- phase crossovers: Im L = 0 with Re L < 0
    pcs = []
    if dc:
        L0 = float(Lw0[0].real)
        if L0 < 0:
            pcs.append((0.0, -1.0 / L0))
    im = Lw.imag
    sgn = np.sign(im)
    sgn[sgn == 0] = 1.0  # an exact zero on the grid: the bracket on one side finds it (brentq accepts f(a) = 0)
    for i in np.nonzero(sgn[:-1] * sgn[1:] < 0)[0]:
        if Lw[i].real >= 0 and Lw[i + 1].real >= 0:
            continue
        if min(abs(Lw[i]), abs(Lw[i + 1])) > 1e8:  # a pole on the axis, not a crossing
            continue
        wx = _refine(lambda x: L1(x).imag, w[i], w[i + 1])
        Lx = L1(wx)
        if Lx.real < 0:
            pcs.append((float(wx), float(-1.0 / Lx.real)))
    up = [(k, wx) for wx, k in pcs if k > 1.0]
    down = [(k, wx) for wx, k in pcs if k < 1.0]
    g_up, w_up = min(up) if up else (math.inf, None)
    g_dn, w_dn = max(down) if down else (0.0, None)

    # ---- gain crossovers: |L| = 1
    gcs = []
    lm = np.log(np.maximum(np.abs(Lw), 1e-300))
    s2 = np.sign(lm)
    s2[s2 == 0] = 1.0
    for i in np.nonzero(s2[:-1] * s2[1:] < 0)[0]:
        wx = _refine(lambda x: math.log(max(abs(L1(x)), 1e-300)), w[i], w[i + 1])
        ph = math.degrees(np.angle(L1(wx)))
        pm = (ph + 180.0 + 180.0) % 360.0 - 180.0   # in [-180, 180)
        if pm == -180.0:
            pm = 180.0
        lag = math.radians(pm % 360.0)
        gcs.append((float(wx), float(pm), lag / wx if wx > 0 else math.inf))
    if abs(Lw[-1]) >= 1:
        notes.append(f"|L| = {abs(Lw[-1]):.3g} >= 1 at the top of the range {hi:.4g} rad/s: crossings above it "
                     "are not searched")
    if gcs:
        wpm, pm, _ = min(gcs, key=lambda g: abs(g[1]))
        wdm, _, dm = min(gcs, key=lambda g: g[2])
    else:
        wpm, pm, wdm, dm = None, math.inf, None, math.inf

    alpha, walpha = disk_margin_siso(A, b, c, d, np.concatenate([[0.0], w]) if dc else w, stable=stable, Lw=Lw0)
    verified = {}
    if stable:
        if math.isfinite(g_up):
            verified["gain_up"] = (_closed_stable(A, b, c, d, g_up * (1 - VERIFY_REL))
                                   and not _closed_stable(A, b, c, d, g_up * (1 + VERIFY_REL)))
        if g_dn > 0:
            verified["gain_down"] = (_closed_stable(A, b, c, d, g_dn * (1 + VERIFY_REL))
                                     and not _closed_stable(A, b, c, d, g_dn * (1 - VERIFY_REL)))
        if not all(verified.values()):
            notes.append("a gain margin is not confirmed by the closed-loop eigenvalues at k(1 -/+ 1e-4): the "
                         "stable gain range is not an interval around 1 bounded by the nearest crossings")
    else:
        notes.append("the nominal closed loop is unstable: the margins are not stability margins")
    return LoopMargins(name=name, closed_loop_stable=stable, gain_up=float(g_up), gain_up_frequency=w_up,
                       gain_down=float(g_dn), gain_down_frequency=w_dn, phase_margin_deg=float(pm),
                       phase_crossover_frequency=wpm, delay_margin=float(dm), delay_margin_frequency=wdm,
                       disk_margin=float(alpha), disk_margin_frequency=walpha,
                       phase_crossovers=tuple(sorted(pcs)), gain_crossovers=tuple(gcs), verified=verified,
                       frequency_range=(float(lo), float(hi)), notes=tuple(notes))


def loop_margins(loop, j, *, w_range=None) -> LoopMargins:
    """Margins of loop ``j`` (index or input name) of a :class:`~fbwhq.loops.broken.LoopAtInputs`,
    the other loops closed."""
    A, b, c, d = loop.siso(j)
    name = loop.inputs[j] if not isinstance(j, str) else j
    if w_range is None:
        w_range = frequency_range(loop.A, loop.closed_loop())
    return siso_margins(A, b, c, d, name=name, w_range=w_range)


# ------------------------------------------------------------------------ multi-loop disk margin
def _mu_upper(M: np.ndarray, d0=None, stop_below=None):
    """``min_D sigma_max(D M D^-1)`` over positive diagonal ``D`` (convex in log D) and the optimal log D.

    ``stop_below``: the simplex stops as soon as its best vertex falls below this value (the returned bound is
    then that vertex, not the minimum; every D gives an upper bound, so the minimum is below it too). The path
    up to the stop is the one without it (the call-back only reads the best vertex), so a call that does not stop
    returns the same value as ``stop_below=None``.
    """
    from scipy.optimize import minimize  # noqa: PLC0415

    p = M.shape[0]
    if p == 1:
        return float(abs(M[0, 0])), np.zeros(0)

    f = _sigma_of(M)

    x0 = np.zeros(p - 1) if d0 is None else d0
    best = (f(x0), x0)
    # Osborne-type start: balance |M|
    x1 = (_osborne_start if OSBORNE_DIRECT else _osborne_start_reference)(M)
    if np.all(np.isfinite(x1)) and f(x1) < best[0]:
        best = (f(x1), x1)
    if stop_below is None:
        cb = None
    else:
        if best[0] < stop_below:
            return best

        def cb(intermediate_result):
            if intermediate_result.fun < stop_below:
                raise StopIteration
    r = minimize(f, best[1], method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 4000},
                 callback=cb)
    if r.fun < best[0]:
        best = (float(r.fun), r.x)
    return best


def _osborne_start_reference(M: np.ndarray) -> np.ndarray:
    """The Osborne-type balancing of ``|M|`` :func:`_mu_upper` starts from (30 sweeps): ``log(e_i / e_0)``, i >= 1."""
    absM = np.abs(M) + 1e-300
    e = np.ones(M.shape[0])
    with np.errstate(all="ignore"):
        for _ in range(30):
            r = np.sqrt((absM.sum(0) - np.diag(absM) + 1e-300) / (absM.sum(1) - np.diag(absM) + 1e-300))
            e = np.clip(e * np.sqrt(r), 1e-150, 1e150)
            absM = np.abs(M) * e[:, None] / e[None, :]
        return np.log(e[1:] / e[0])


def _osborne_start(M: np.ndarray) -> np.ndarray:
    """:func:`_osborne_start_reference`'s numbers with less call overhead (called once per :func:`_mu_upper`): ``|M|``
    once (the same values each sweep), the diagonal as a view (``np.diag`` copies the same values), ``clip`` as
    ``minimum(maximum(x, lo), hi)`` (the same for every non-NaN x; NaN stays NaN in both), the same sums, roots and
    products in the same order (tests/test_margins_speed.py: bit for bit)."""
    A0 = np.abs(M)
    absM = A0 + 1e-300
    e = np.ones(M.shape[0])
    sqrt, maximum, minimum = np.sqrt, np.maximum, np.minimum
    with np.errstate(all="ignore"):
        for _ in range(30):
            dg = absM.diagonal()
            r = sqrt((absM.sum(0) - dg + 1e-300) / (absM.sum(1) - dg + 1e-300))
            e = minimum(maximum(e * sqrt(r), 1e-150), 1e150)
            absM = A0 * e[:, None] / e[None, :]
        return np.log(e[1:] / e[0])


#: :func:`_mu_upper`'s Osborne start by :func:`_osborne_start` (False: :func:`_osborne_start_reference`).
OSBORNE_DIRECT = True


def _sigma_of(M: np.ndarray):
    """``f(x) = sigma_max(D M D^-1)``, ``D = diag(1, exp(x))``: the function :func:`_mu_upper` minimises (called
    thousands of times by the simplex). ``(ed[:, None] * M) / ed[None, :]`` into one buffer (the same two ufuncs on
    the same numbers), the largest singular value by numpy's kernel directly (:data:`DIRECT_KERNELS`); a result that
    is not finite (no convergence) is computed again by :func:`numpy.linalg.svd`, which raises as before."""
    M = np.asarray(M)
    p = M.shape[0]
    ed = np.ones(p)
    svd = np.linalg.svd
    if not (DIRECT_KERNELS and _SVD_N is not None and M.dtype == np.complex128 and M.ndim == 2):
        def f(x):
            ed[1:] = np.exp(x)
            return float(svd((ed[:, None] * M) / ed[None, :], compute_uv=False)[0])
        return f
    buf = np.empty_like(M)
    col, row = ed[:, None], ed[None, :]
    mul, div, exp, kernel = np.multiply, np.divide, np.exp, _SVD_N

    def f(x):
        exp(x, out=ed[1:])
        mul(col, M, out=buf)
        div(buf, row, out=buf)
        s = kernel(buf, signature="D->d")[0]
        if not math.isfinite(s):
            return float(svd(buf, compute_uv=False)[0])
        return float(s)
    return f


#: :func:`_osborne_bounds` with the diagonal and the short sums written out (False: ``where(...).sum``, ``sum(1)``,
#: ``sum(2)``, the reference). They only screen frequencies; the sweep's answer does not depend on them being these
#: numbers, and they are (tests/test_gate_speed.py).
OSBORNE_SUMS = True


def _osborne_bounds(Mw: np.ndarray) -> np.ndarray:
    """``sigma_max(D M D^-1)`` at the Osborne-balanced ``D`` of each ``M`` of a stack ``(n, p, p)`` (the
    iteration :func:`_mu_upper` starts from, vectorised over the stack): an upper bound of each ``mu``."""
    n, p, _ = Mw.shape
    if p == 1:
        return np.abs(Mw[:, 0, 0])
    absM0 = np.abs(Mw)
    absM = absM0 + 1e-300
    e = np.ones((n, p))
    eye = np.eye(p, dtype=bool)
    with np.errstate(all="ignore"):
        for _ in range(30):
            if OSBORNE_SUMS:
                # the diagonal itself (the masked row sums add zeros to it: the same numbers) and the column and row
                # sums added in numpy's order for these short axes (one after the other; tests/test_gate_speed.py)
                dg = np.diagonal(absM, axis1=1, axis2=2)
                cs, rs = absM[:, 0, :], absM[:, :, 0]
                for k in range(1, p):
                    cs = cs + absM[:, k, :]
                    rs = rs + absM[:, :, k]
            else:
                dg = np.where(eye[None], absM, 0.0).sum(2)
                cs, rs = absM.sum(1), absM.sum(2)
            r = np.sqrt((cs - dg + 1e-300) / (rs - dg + 1e-300))
            e = np.clip(e * np.sqrt(r), 1e-150, 1e150)
            absM = absM0 * e[:, :, None] / e[:, None, :]
        x = np.log(e / e[:, :1])
        s = np.exp(x)
        v = np.linalg.norm(s[:, :, None] * Mw / s[:, None, :], 2, axis=(1, 2))
    return np.where(np.all(np.isfinite(x), axis=1) & np.isfinite(v), v, np.inf)


def _mu_lower(M: np.ndarray, n_phase: int = 180):
    """``max_Q rho(Q M)`` over diagonal unitary ``Q`` (phases on a grid, then refined): a lower bound of mu,
    and the diagonal ``Delta`` (``|Delta_ii| = 1/mu``) with ``det(I - Delta M) = 0`` that attains it."""
    from itertools import product  # noqa: PLC0415

    from scipy.optimize import minimize  # noqa: PLC0415

    p = M.shape[0]
    if p == 1:
        m = complex(M[0, 0])
        return float(abs(m)), np.array([1.0 / m if m != 0 else 0.0])
    # phases per free angle: the full grid for 2 loops, >= 24 for 3, 24 for 4 or more (24^(p-1) products; the
    # expression read max(24, ... if p == 3 else 12) before, which is 24 for p >= 4: written out, same values)
    n = n_phase if p == 2 else max(24, int(round(n_phase ** (1 / (p - 1)) * 2))) if p == 3 else 24

    eigvals = np.linalg.eigvals
    direct = DIRECT_KERNELS and _EIGVALS is not None

    def rho(th):
        q = np.exp(1j * np.concatenate([[0.0], th]))
        X = q[:, None] * M
        if direct and X.dtype == np.complex128:
            # numpy's eigenvalue kernel without the wrapper of numpy.linalg.eigvals (same call, same numbers); a
            # non-finite matrix or result: the wrapper, which raises as before
            lam = _EIGVALS(X, signature="D->D")
            r = float(np.max(np.abs(lam)))
            if math.isfinite(r) and np.isfinite(X).all():
                return r
        return float(np.max(np.abs(eigvals(X))))

    grid = np.linspace(0, 2 * np.pi, n, endpoint=False)
    # the phase grid at once: one batched eigvals (the same LAPACK call per matrix as rho), the first maximum
    ths = np.array(list(product(grid, repeat=p - 1)))
    q = np.exp(1j * np.concatenate([np.zeros((len(ths), 1)), ths], axis=1))
    vals = np.max(np.abs(np.linalg.eigvals(q[:, :, None] * M[None])), axis=1)
    k = int(np.argmax(vals))
    best, arg = float(vals[k]), ths[k].copy()
    r = minimize(lambda t: -rho(t), arg, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-13})
    th = r.x if -r.fun > best else arg
    q = np.exp(1j * np.concatenate([[0.0], th]))
    lam = np.linalg.eigvals(q[:, None] * M)
    lam = lam[np.argmax(np.abs(lam))]
    # Q M v = lam v  =>  Delta M v = v for Delta = Q / lam
    return float(abs(lam)), q / lam


#: The frequency sweep of :func:`multiloop_disk_margin` by :func:`_sweep_fast` (bounds screen and cut the
#: optimisations); False: :func:`_sweep_reference` (every frequency optimised; tests/test_margins_perf.py).
FAST_SWEEP = True
#: Relative slack on a screening bound: a frequency is skipped only when a bound times (1 + SCREEN_SLACK) is below
#: the running maximum (the optimised value of a frequency is the simplex's, above the true minimum by its tolerance).
SCREEN_SLACK = 1e-9


def _sigma_scaled(Mw: np.ndarray, x) -> np.ndarray:
    """``sigma_max(D M D^-1)`` for every ``M`` of a stack ``(n, p, p)`` at one ``D = diag(1, exp(x))``."""
    e = np.concatenate([[1.0], np.exp(np.asarray(x, float))])
    with np.errstate(all="ignore"):
        v = np.linalg.norm(e[None, :, None] * Mw / e[None, None, :], 2, axis=(1, 2))
    return np.where(np.isfinite(v), v, np.inf)


def _sweep_order(Mw: np.ndarray):
    """sigma_max of each ``M`` and the order of the reference sweep (descending sigma_max): the maximum of the
    per-frequency bounds, among equal values the first in this order."""
    sig = np.linalg.norm(Mw, 2, axis=(1, 2))
    return sig, np.argsort(-sig)


def _sweep_reference(Mw: np.ndarray):
    """The reference sweep: :func:`_mu_upper` at every frequency; ``(max, index, log D)`` of the first maximum in
    the order of :func:`_sweep_order`."""
    _, order = _sweep_order(Mw)
    best, ibest, dbest = -1.0, None, None
    for i in order:
        v, dx = _mu_upper(Mw[i])
        if v > best:
            best, ibest, dbest = v, i, dx
    return best, ibest, dbest


def _sweep_fast(Mw: np.ndarray):
    """:func:`_sweep_reference`'s answer with fewer optimisations: branch and bound over the frequencies.

    Every diagonal ``D`` gives an upper bound ``sigma_max(D M D^-1)`` of mu at every frequency, so each frequency
    carries the least bound known so far (sigma_max, the Osborne-balanced D, and then the D of every optimisation
    done, applied to the whole grid). The frequency of largest bound is optimised next; its simplex stops as soon
    as its best vertex is below the running maximum (its minimum is below that vertex: it cannot be the maximum);
    the sweep ends when no bound (times 1 + SCREEN_SLACK) reaches the running maximum. The frequencies never
    finished are those whose optimised value could not have been the reference's first maximum."""
    n = len(Mw)
    sig, order = _sweep_order(Mw)
    rank = np.empty(n, int)
    rank[order] = np.arange(n)
    # sigma_max is the value of the simplex's own start (D = I): a bound of its result with no slack; the other
    # D's bound the true minimum, which the simplex reaches to its tolerance: with the slack
    bound = np.minimum(sig, _osborne_bounds(Mw) * (1 + SCREEN_SLACK))
    bound[np.isnan(bound)] = np.inf  # no bound known: the frequency is optimised, as the reference does
    open_ = np.ones(n, bool)
    best, ibest, dbest = -1.0, None, None
    while True:
        # still open: a bound above the maximum, or equal to it and earlier in the reference order (a tie there wins)
        alive = open_ & ((bound > best) | ((bound == best) & (rank < (rank[ibest] if ibest is not None else n))))
        if not alive.any():
            break
        i = int(np.flatnonzero(alive)[np.argmax(bound[alive])])
        open_[i] = False
        v, dx = _mu_upper(Mw[i], stop_below=best if ibest is not None else None)
        if v > best or (v == best and rank[i] < rank[ibest]):
            best, ibest, dbest = v, i, dx
        if len(dx):
            # the new D's bound where it can still matter (a closed frequency keeps its last bound)
            j = np.flatnonzero(open_ & (bound >= best))
            bound[j] = np.minimum(bound[j], _sigma_scaled(Mw[j], dx) * (1 + SCREEN_SLACK))
    return best, ibest, dbest


def multiloop_disk_margin(loop, *, w=None, w_range=None) -> dict:
    """Simultaneous (multi-loop) balanced disk margin at the inputs of a :class:`LoopAtInputs`.

    Returns ``{"alpha", "frequency", "gain_range", "phase_deg", "mu_upper", "mu_lower",
    "closed_loop_stable", "method", "citation"}``: ``alpha = 1 / max_w mu(S - I/2)``; ``mu_upper`` and
    ``mu_lower`` are the two bounds at the worst frequency (equal for up to 3 loops, to the optimiser's
    tolerance). An unstable nominal closed loop gives ``alpha = 0``.

    The sweep optimises the D-scaled bound only where it could be the maximum (:func:`_sweep_fast`: every D
    found bounds mu at every frequency; the answer is the reference's, :func:`_sweep_reference`, which optimises
    every frequency), then refines the worst frequency by a bounded scalar search.
    """
    p = loop.n_inputs
    Acl = loop.closed_loop()
    stable = bool(np.all(np.linalg.eigvals(Acl).real < 0))
    method = ("alpha = 1 / max_w mu(S - I/2), S = (I + L)^-1, Delta complex diagonal; mu by its D-scaled "
              "upper bound (exact for <= 3 blocks), frequency sweep + local refinement")
    if not stable:
        return {"alpha": 0.0, "frequency": None, "gain_range": [1.0, 1.0], "phase_deg": 0.0, "mu_upper": None,
                "mu_lower": None, "closed_loop_stable": False, "method": method, "citation": DISK_CITATION,
                "note": "the nominal closed loop is unstable"}
    if w is None:
        lo, hi = w_range if w_range is not None else frequency_range(loop.A, Acl)
        w = _grid(loop.A, lo, hi, n=600)
        if _finite_dc(loop.A):
            w = np.concatenate([[0.0], w])
    I = np.eye(p)

    at = point_response(loop.A, loop.B, loop.C, loop.D)

    def Mof(x):
        L = at(x)
        return np.linalg.inv(I + L) - I / 2

    # the solve path (not grid_response): the D-scaling starts of the refinement come from these values, and the
    # worst perturbation of the mu lower bound (not unique) moves with round-off in them
    Lw = freqresp(loop.A, loop.B, loop.C, loop.D, w)
    Mw = np.linalg.inv(I[None] + Lw) - I[None] / 2
    best, ibest, dbest = (_sweep_fast if FAST_SWEEP else _sweep_reference)(Mw)
    # local refinement in frequency
    if w[ibest] > 0:
        # bound: the value at the simplex's start (dbest), which _mu_upper's result never exceeds
        wm, m = _maximise(lambda x: _mu_upper(Mof(x), dbest)[0], w, ibest,
                          bound=(lambda x: _sigma_of(Mof(x))(dbest)) if p > 1 else None)
    else:
        wm, m = w[ibest], best
    lower, delta = _mu_lower(Mof(wm))
    alpha = 1.0 / m if m > 0 else math.inf
    g_lo, g_hi, ph = disk_gain_phase(alpha)
    F = (1 + delta / 2) / (1 - delta / 2)  # the loop gains L -> L F that put a closed-loop pole at j w
    return {"alpha": float(alpha), "frequency": float(wm), "gain_range": [_fin(g_lo), _fin(g_hi)],
            "phase_deg": _fin(ph), "mu_upper": float(m), "mu_lower": float(lower), "closed_loop_stable": True,
            "worst_perturbation": {"inputs": list(loop.inputs), "gain_factor": [float(abs(f)) for f in F],
                                   "phase_deg": [float(np.degrees(np.angle(f))) for f in F],
                                   "note": "complex loop-gain factors F_i at the frequency: det(I + L(jw) F) = 0"},
            "method": method, "citation": DISK_CITATION}


# ------------------------------------------------------------------------ all loops
@dataclass(frozen=True)
class MarginReport:
    """Loop-at-a-time margins at every actuator input and the simultaneous disk margin."""

    loops: dict            # input name -> LoopMargins
    multiloop: dict        # multiloop_disk_margin(...)
    frequency_range: tuple

    def min_loop_disk_margin(self) -> float:
        return min(m.disk_margin for m in self.loops.values())

    def to_dict(self) -> dict:
        mm = dict(self.multiloop)
        mm["infinite"] = bool(math.isinf(mm["alpha"]))
        mm["alpha"] = _fin(mm["alpha"])
        return {"loops": {k: v.to_dict() for k, v in self.loops.items()}, "multiloop_disk_margin": mm,
                "frequency_range": list(self.frequency_range),
                "conventions": "docs/loops.md: loop at a time = one input broken, the others closed; PM > 0 = room "
                               "for extra phase lag; infinite margins are null with infinite = true",
                "citation": DISK_CITATION}


def margins_at_inputs(loop, *, w_range=None) -> MarginReport:
    """Loop-at-a-time margins at each input of ``loop`` (a :class:`LoopAtInputs`) and the multi-loop disk
    margin, over one frequency range (default :func:`frequency_range` of ``loop.A`` and ``A_cl``)."""
    if w_range is None:
        w_range = frequency_range(loop.A, loop.closed_loop())
    loops = {name: loop_margins(loop, j, w_range=w_range) for j, name in enumerate(loop.inputs)}
    return MarginReport(loops=loops, multiloop=multiloop_disk_margin(loop, w_range=w_range),
                        frequency_range=tuple(float(x) for x in w_range))
