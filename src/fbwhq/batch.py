"""Vectorised modal analysis and grading of many 8-state models at once, and mode tracking.

``grade_many(A, speed)`` does for a stack ``A`` of shape (N, 8, 8) (canonical states ``u, w, q,
theta, v, p, r, phi``, SI) what :func:`fbwhq.grading.grade` does for one model, in one batched
linear-algebra pass and with array operations throughout (no Python loop over the models):

1. ``numpy.linalg.eig`` on the stack gives the eigenvalues ``w`` (N, 8) and right eigenvectors
   ``R``; the left ones are ``L = inv(R)``; the participation factor of state ``k`` in eigenvalue
   ``i`` is ``pf[i, k] = L[i, k] R[k, i]``.
2. For a group of distinct eigenvalues the diagonal of the spectral projector used by
   :func:`fbwhq.core.modes.identify_modes` is the sum of their participation factors, so the
   same group participations, and so the same choices, follow from summed ``pf``: the most
   longitudinal 4-set (of the 70 4-subsets of 8 roots, those closed under conjugation), the
   phugoid (pair with the largest ``u`` share), the Dutch roll (largest ``v`` share), roll
   (real root with the larger ``p`` share) and spiral, or a coupled roll-spiral pair.
3. Mode parameters (:func:`fbwhq.core.modes.mode_parameters`) and criterion values
   (:func:`fbwhq.grading.mode_values`, :func:`fbwhq.core.hq.derive_quantities`) are computed on
   arrays, and every criterion of the spec (``Spec.select``) is evaluated on the arrays with the
   semantics of :func:`fbwhq.core.hq.grade_mode` (strict bounds, ``increment``, ``unless``, an
   unavailable quantity is not met, Levels cumulative).

Models the eigenvector route cannot settle are handed to the single-model path, so that results
stay identical to it: an eigenvector matrix with 1-norm condition number above ``1e10`` (near
defective), roots that are coincident or whose conjugate pairing is not clean, and choices whose
two best candidates differ by less than a round-off tolerance (``1e-9 + 1e-13 cond``). Which
models took that path is in ``result.fallback``.

``track_modes`` (or ``grade_many(..., track=True)``) keeps each mode's roots across a sweep by a
minimum-cost assignment of consecutive models' eigenvalues. Running ``grade_many`` in chunks on
an executor (processes, threads, Dask) is :mod:`fbwhq.executors` (``sweep``, ``grade_sweep``; still
importable from here). See ``docs/batch.md``.

The grading rules are not here: the levels come from :func:`fbwhq.core.hq.grade_mode_arrays`, the
same function :func:`fbwhq.grading.grade` runs with N = 1.
"""

from __future__ import annotations

import functools
import itertools
import math
import os
from dataclasses import dataclass, field, replace

import numpy as np

from .core import modes as _core_modes
from .core.modes import mode_parameters_array
from .core.constants import (
    CANONICAL_STATES,
    G0,
    GRADED,
    LEVEL_NOT_GRADED,
    LEVEL_WORSE,
    LN2,
    MODE_ORDER,
    MODE_SIZES,
)
from .core.hq import check_class_category, grade_mode_arrays, mode_values_arrays, select_criteria
from .errors import FbwhqError

__all__ = ["grade_many", "GradeManyResult", "track_modes", "MODE_NAMES", "LEVEL_WORSE_THAN_3",
           "LEVEL_NOT_GRADED", "COUPLING_SHIFT"]

#: Modes identified (:data:`fbwhq.core.constants.MODE_ORDER`) and their number of roots.
MODE_NAMES = MODE_ORDER
_SIZES = MODE_SIZES
#: Level code for "worse than Level 3" (the same 4 as everywhere: :data:`fbwhq.core.constants.LEVEL_WORSE`).
LEVEL_WORSE_THAN_3 = LEVEL_WORSE
# LEVEL_NOT_GRADED (0, from fbwhq.core.constants): a mode the model does not have or that the spec
# does not grade, in the integer arrays only (absent from ``HQAssessment.levels``, with a reason in
# ``HQAssessment.not_graded``, in the single-model path).

COND_LIMIT = 1e10
#: :data:`fbwhq.core.modes.AMBIGUOUS_SHARE`: below this difference of the speed shares the
#: phugoid / short-period naming falls back to the short-period approximation (None: no such rule).
AMBIGUOUS_SHARE = getattr(_core_modes, "AMBIGUOUS_SHARE", None)
_U, _W, _V, _P, _PHI = 0, 1, 4, 5, 7
_NSTATE = 8
_PARAMS = ("omega_n", "zeta", "Omega", "period", "time_constant", "time_to_half", "time_to_double")

# candidate groups: all 4-subsets (longitudinal set) and 2-subsets (pairs) of the 8 roots
_SUB4 = np.array([[i in c for i in range(_NSTATE)] for c in itertools.combinations(range(_NSTATE), 4)])
_PAIRS = np.array(list(itertools.combinations(range(_NSTATE), 2)))
_PI, _PJ = _PAIRS[:, 0], _PAIRS[:, 1]
_PAIR_ID = -np.ones((_NSTATE, _NSTATE), dtype=int)
_PAIR_ID[_PI, _PJ] = _PAIR_ID[_PJ, _PI] = np.arange(len(_PAIRS))
_SUB4F = _SUB4.astype(float)
_SUB4FT = np.ascontiguousarray(_SUB4F.T)
_SUB4_IDX = np.array([np.flatnonzero(c) for c in _SUB4])    # (70, 4): the roots of each 4-subset
_SUB4_CMP = np.array([np.flatnonzero(~c) for c in _SUB4])   # (70, 4): the other four
_EYE = np.eye(_NSTATE, dtype=bool)
# _CLOSED[code, c]: 4-subset c keeps together every adjacent pair (i, i+1) whose bit i is set in code
_BITS = (np.arange(1 << (_NSTATE - 1))[:, None] >> np.arange(_NSTATE - 1)[None, :]) & 1 == 1   # (128, 7)
_CLOSED = ~(_BITS[:, None, :] & (_SUB4[None, :, :-1] != _SUB4[None, :, 1:])).any(axis=2)           # (128, 70)




def _pair_union_table():
    """``[long, lat][code, c, k]``: pair ``k`` of ``_BPAIRS`` within the roots of 4-subset ``c`` (long)
    or of its complement (lat) is a conjugate pair or two real roots, for the 7-bit code of the
    conjugate pairs at columns (i, i + 1) (bit i set: a pair there)."""
    codes = np.arange(1 << (_NSTATE - 1))
    up = np.zeros((len(codes), _NSTATE), bool)
    up[:, :-1] = _BITS
    cplx = up.copy()
    cplx[:, 1:] |= up[:, :-1]
    ar = np.arange(_NSTATE)
    partner = np.where(up, ar + 1, np.where(cplx, ar - 1, ar))          # (128, 8)
    out = []
    for sets in (_SUB4_IDX, _SUB4_CMP):
        bp = np.array([[0, 1], [2, 3], [0, 2], [1, 3], [0, 3], [1, 2]])
        gi, gj = sets[:, bp[:, 0]], sets[:, bp[:, 1]]                      # (70, 6)
        ci, cj = cplx[:, gi], cplx[:, gj]                                   # (128, 70, 6)
        out.append((ci & (partner[:, gi] == gj[None])) | (~ci & ~cj))
    return out


_PAIR_UNION = _pair_union_table()


# --------------------------------------------------------------------------- result


@dataclass(frozen=True, eq=False)
class GradeManyResult:
    """Modes and levels of N models (arrays over the models).

    Attributes
    ----------
    modes : dict
        Mode name -> dict of arrays: ``eigenvalues`` (N, k) complex (sorted as in the single-model
        path: real part ascending, then imaginary part descending), ``omega_n``, ``zeta``,
        ``Omega``, ``period``, ``time_constant``, ``time_to_half``, ``time_to_double`` (N,) float
        [SI; NaN where the single-model path gives None], ``oscillatory`` (N,) bool,
        ``present`` (N,) bool (``roll`` and ``spiral`` or ``roll_spiral``). Rows where the mode
        is absent hold NaN. The participation of the states is :meth:`participation`.
    levels : dict
        Graded mode (``phugoid``, ``short_period``, ``cap``, ``dutch_roll``, ``roll``,
        ``spiral``, ``roll_spiral``) -> int array (N,): 1, 2, 3, 4 = worse than Level 3, 0 = not
        graded (mode absent, or no criterion for the class and category).
    eigenvalues : ndarray (N, 8) complex
        All roots, in ``numpy.linalg.eig`` order.
    indices : dict
        Mode name -> int array (N, k) of positions in ``eigenvalues`` (-1 where absent).
    fallback : ndarray (N,) bool
        Models graded by the single-model path (see module docstring).
    n_alpha : ndarray (N,)
        ``-V A[:, 1, 1] / g`` [g/rad] (NaN without a speed).
    phi_beta : ndarray (N, 8)
        ``|phi/beta|`` of every root's right eigenvector (beta = v / V) [-].
    tracked : bool
        Whether the names were carried along the stack by :func:`track_modes`.
    coalesced : dict
        After tracking: mode -> bool (N,), True where the roots carried under the name are not a
        conjugate pair, a real pair or a real root (two modes' roots have merged).
    fast : ndarray (N,) bool
        Models named and graded from the two 4x4 blocks (decoupled longitudinal and lateral
        motion); their ``eigenvalues`` are the longitudinal block's roots then the lateral
        block's, and ``phi_beta`` is NaN for the longitudinal roots.
    row_reasons : dict
        Model index -> why it is not graded at all (non-finite entries); every level 0 there.
    """

    modes: dict
    levels: dict
    eigenvalues: np.ndarray
    indices: dict
    fallback: np.ndarray
    n_alpha: np.ndarray
    phi_beta: np.ndarray
    spec: str
    aircraft_class: str
    category: str
    tracked: bool = False
    coalesced: dict = field(default_factory=dict)
    fast: np.ndarray | None = None
    row_reasons: dict = field(default_factory=dict)
    _spec_obj: object = None
    _speed: np.ndarray | None = None
    _q: np.ndarray | None = None
    _fb_part: dict = field(default_factory=dict)
    #: (N,) bool: rows that could not be graded at all (NaN/inf or huge entries, a bad speed, a
    #: row the identification failed on); their levels are LEVEL_NOT_GRADED, modes absent.
    invalid: np.ndarray | None = None
    #: row -> why it is not graded (every mode of that row gets this reason).
    invalid_reasons: dict = field(default_factory=dict)
    #: row -> {mode: reason} for modes whose roots could not be assigned (a defective or repeated
    #: eigenvalue cluster split between modes: :func:`fbwhq.core.modes.undetermined_modes`).
    unidentified: dict = field(default_factory=dict)

    def participation(self, name: str) -> np.ndarray:
        """Share of each state in mode ``name`` (N, 8): the group spectral-projector diagonal
        ``|Re diag P|`` normalised to sum to one, as ``Mode.participation`` [-]; NaN where absent."""
        pf = _pf_from_q(self.eigenvalues, self._q) if self.tracked else self._q
        out = _group_participation(pf, self.indices[name])
        if not self.tracked:
            for n, parts in self._fb_part.items():
                out[n] = parts.get(name, np.nan)
        return out

    def __len__(self) -> int:
        return int(self.eigenvalues.shape[0])

    def _level_counts(self) -> dict:
        """Graded mode -> {level text: number of models} (0 = not graded)."""
        from .core.constants import level_text

        out = {}
        for k, v in self.levels.items():
            vals, counts = np.unique(np.asarray(v), return_counts=True)
            out[k] = {("not graded" if int(x) == LEVEL_NOT_GRADED else level_text(int(x))): int(c)
                      for x, c in zip(vals, counts)}
        return out

    def __repr__(self) -> str:
        w = self.worst
        hist = ", ".join(f"{int(x)}: {int(c)}" for x, c in zip(*np.unique(w, return_counts=True)))
        return (f"<GradeManyResult {len(self)} models, {self.spec}, class {self.aircraft_class}, category "
                f"{self.category}; worst level counts {{{hist}}} (0 = not graded, 4 = worse than 3)>")

    def _repr_html_(self) -> str:
        from html import escape

        counts = self._level_counts()
        cols = ["1", "2", "3", "worse than 3", "not graded"]
        rows = "".join(f"<tr><td>{escape(k)}</td>" + "".join(f"<td style='text-align:right'>{c.get(x, 0)}</td>"
                                                           for x in cols) + "</tr>" for k, c in counts.items())
        return (f"<div><b>{len(self)} models</b>: {escape(self.spec)}, class {escape(self.aircraft_class)}, category "
                f"{escape(self.category)} (models per level)<table><thead><tr><th>mode</th>"
                + "".join(f"<th>{x}</th>" for x in cols) + f"</tr></thead><tbody>{rows}</tbody></table></div>")

    @property
    def worst(self) -> np.ndarray:
        """Worst level of each model over its graded modes (4 = some mode worse than Level 3;
        :data:`LEVEL_NOT_GRADED` = 0 where no mode is graded, the single path's None)."""
        return np.max(np.stack([v for v in self.levels.values()]), axis=0)

    def model_levels(self, i: int) -> dict:
        """Levels of model ``i`` as the single-model ``HQAssessment.levels``: graded modes only,
        1, 2, 3 or 4 (worse than Level 3)."""
        return {k: int(v[i]) for k, v in self.levels.items() if int(v[i]) != LEVEL_NOT_GRADED}

    def model_not_graded(self, i: int) -> dict:
        """Modes of model ``i`` that are not graded, and why (as ``HQAssessment.not_graded``)."""
        from .grading import not_graded_reason

        if int(i) in self.invalid_reasons:
            return {k: self.invalid_reasons[int(i)] for k in self.levels}
        if i in self.row_reasons:
            return {k: self.row_reasons[i] for k in self.levels}
        present = {k for k, d in self.modes.items() if d["present"][i]}
        out = {}
        for k, v in self.levels.items():
            if int(v[i]) != LEVEL_NOT_GRADED:
                continue
            base = "short_period" if k == "cap" else k
            if base in self.unidentified.get(int(i), {}):
                out[k] = ("no CAP: short period " if k == "cap" else "") + self.unidentified[int(i)][base]
                continue
            if k == "roll_spiral" and "roll" in present:
                out[k] = ("no coupled roll-spiral oscillation (separate roll and spiral roots); "
                          "MIL-F-8785C 3.3.1.3 met, not graded")
            elif base not in present:
                out[k] = not_graded_reason(k, present)
            else:
                out[k] = (f"spec {self.spec!r} has no criterion for {k}, class {self.aircraft_class}, "
                          f"category {self.category}")
        return out

    def model_modes(self, i: int) -> dict:
        """Mode parameters of model ``i`` as plain dicts (None where undefined), modes present only."""
        out = {}
        for name, d in self.modes.items():
            if not d["present"][i]:
                continue
            row = {"eigenvalues": d["eigenvalues"][i].copy(), "oscillatory": bool(d["oscillatory"][i])}
            for p in _PARAMS:
                x = float(d[p][i])
                row[p] = None if math.isnan(x) else x
            out[name] = row
        return out

    @classmethod
    def concatenate(cls, results) -> "GradeManyResult":
        """Join results of consecutive chunks (same spec, class and category) into one."""
        results = list(results)
        r0 = results[0]
        cat = lambda xs: np.concatenate(list(xs), axis=0)  # noqa: E731
        modes = {n: {k: cat(r.modes[n][k] for r in results) for k in r0.modes[n]} for n in r0.modes}
        return replace(
            r0, modes=modes,
            levels={n: cat(r.levels[n] for r in results) for n in r0.levels},
            eigenvalues=cat(r.eigenvalues for r in results),
            indices={n: cat(r.indices[n] for r in results) for n in r0.indices},
            fallback=cat(r.fallback for r in results),
            fast=cat(np.zeros(len(r), bool) if r.fast is None else r.fast for r in results),
            row_reasons={k + off: v for r, off in zip(results, np.cumsum([0] + [len(r) for r in results]))
                         for k, v in r.row_reasons.items()},
            n_alpha=cat(r.n_alpha for r in results),
            phi_beta=cat(r.phi_beta for r in results),
            coalesced={n: cat(r.coalesced[n] for r in results) for n in r0.coalesced},
            _speed=cat(r._speed for r in results), _q=cat(r._q for r in results),
            _fb_part={k + off: v for r, off in zip(results, np.cumsum([0] + [len(r) for r in results]))
                      for k, v in r._fb_part.items()},
            invalid=cat(r.invalid if r.invalid is not None else np.zeros(len(r), bool) for r in results),
            invalid_reasons={int(k + off): v for r, off in zip(results, np.cumsum([0] + [len(r) for r in results]))
                             for k, v in r.invalid_reasons.items()},
            unidentified={int(k + off): v for r, off in zip(results, np.cumsum([0] + [len(r) for r in results]))
                          for k, v in r.unidentified.items()},
        )


# --------------------------------------------------------------------------- identification


def _inv_stack(R: np.ndarray):
    """inv of each matrix of the stack; singular ones get NaN (and so go to the fallback)."""
    try:
        return np.linalg.inv(R)
    except np.linalg.LinAlgError:
        L = np.empty_like(R)
        for n in range(R.shape[0]):  # only when some eigenvector matrix is exactly singular
            try:
                L[n] = np.linalg.inv(R[n])
            except np.linalg.LinAlgError:
                L[n] = np.nan
        return L


def _best(score: np.ndarray, gap_tol: np.ndarray):
    """Index of the best candidate per row, and whether the runner-up is within ``gap_tol``."""
    rows = np.arange(score.shape[0])
    best = np.argmax(score, axis=1)
    top = score[rows, best]
    s2 = score.copy()
    s2[rows, best] = -np.inf
    second = s2.max(axis=1)
    ambiguous = ~(top - second > gap_tol) | ~np.isfinite(top)
    return best, ambiguous


def _identify(w: np.ndarray, R: np.ndarray, A: np.ndarray):
    """Batched :func:`fbwhq.core.modes.identify_modes` on the eigen-decompositions (N, 8), (N, 8, 8).

    Returns mode indices ``{name: (N, k)}`` (-1 where absent), per-mode group participation
    ``{name: (N, 8)}``, and a mask of the models that must go to the single-model path.
    """
    N, n = w.shape
    rows = np.arange(N)
    # Left eigenvectors in real arithmetic: for a conjugate pair (r, conj r) at columns (i, i+1),
    # as LAPACK returns them, Rr holds (Re r, Im r) there, so R = Rr T with T = [[1, 1], [i, -i]]
    # and inv(R) = T^-1 inv(Rr). With Q = inv(Rr) and q[i, k] = Q[i, k] Rr[k, i], the participation
    # factor Re(L[i, k] R[k, i]) of a real root is q[i, k] and of each root of a pair (q_i + q_i+1)/2.
    Rr = np.where((w.imag < 0)[:, None, :], -R.imag, R.real)
    Q = _inv_stack(Rr)
    q = Q * np.swapaxes(Rr, 1, 2)
    Qf, Rf = Q.reshape(N, -1), Rr.reshape(N, -1)
    cond = np.sqrt(np.einsum("ij,ij->i", Qf, Qf) * np.einsum("ij,ij->i", Rf, Rf))  # Frobenius >= 2-norm
    bad = ~np.isfinite(cond) | (cond > COND_LIMIT) | ~np.all(np.isfinite(w), axis=1)
    gap_tol = 1e-9 + 1e-13 * np.where(np.isfinite(cond), cond, 0.0)

    # atoms (fbwhq.core.modes._atoms): roots within tol = 1e-7 max|w| of each other are merged, a
    # complex root with its conjugate. Handled here: every atom a real root or a conjugate pair,
    # by a margin of 10 x tol; anything closer goes to the single-model path.
    re, im = w.real, w.imag
    tol = 1e-7 * np.maximum(np.sqrt(re * re + im * im).max(axis=1), 1e-12)
    cplx = im != 0
    ar = np.arange(n)
    partner = np.where(im > 0, np.minimum(ar + 1, n - 1), np.where(im < 0, np.maximum(ar - 1, 0), ar))
    flat = (rows * n)[:, None]                          # row offsets for flat takes (faster than fancy pairs)
    pw = np.take(w.reshape(-1), flat + partner)
    clean = np.all(~cplx | ((pw.real == re) & (pw.imag == -im) & (np.abs(im) > 10 * tol[:, None])), axis=1)
    is_atom_pair = (partner[:, _PI] == _PJ) & cplx[:, _PI]  # (N, 28): the conjugate pairs
    dre = re[:, _PI] - re[:, _PJ]
    dim = im[:, _PI] - im[:, _PJ]
    d2 = np.where(is_atom_pair, np.inf, dre * dre + dim * dim)
    clean &= d2.min(axis=1) > (10 * tol) ** 2
    bad |= ~clean

    # group participations |Re(pf_i + pf_j)| normalised, only where a rule needs them: each atom
    # (a real root, or a conjugate pair: q_i + q_partner; for a real root 2 q_i, the same shares),
    # then the six pairs inside the chosen longitudinal set and the six inside the lateral set.
    # (BLAS is avoided on the big arrays: a threaded GEMM stalls on a busy machine; einsum sums
    # without BLAS.)
    pi, pj = _PI, _PJ
    q2 = q.reshape(N * n, n)
    qa = np.take(q2, flat + partner, axis=0)              # (N, 8 roots, 8 states): |q + q_partner|
    qa += q
    np.abs(qa, out=qa)
    sa_ = np.einsum("nik->ni", qa)
    weight = np.where(sa_ > 0, np.einsum("nik->ni", qa[:, :, :4]) / np.where(sa_ > 0, sa_, 1.0), 0.0)
    weight = np.where(cplx, 0.5 * weight, weight)      # an atom's longitudinal share, spread over its roots

    # 1. longitudinal set: 4-subsets closed under conjugation, largest summed longitudinal share
    # conjugate pairs sit at adjacent columns (i, i+1) (checked above): a 7-bit code of where they
    # are indexes the table of the 4-subsets that keep every pair together
    code = (im[:, :-1] > 0).astype(np.int64) @ (1 << np.arange(n - 1))
    closed = _CLOSED[code]  # (N, 70)
    score = np.where(closed, (weight[:, None, :] @ _SUB4FT)[:, 0, :], -np.inf)
    b, amb = _best(score, gap_tol)
    bad |= amb
    in_long = _SUB4[b]  # (N, 8)
    Lset, Tset = _SUB4_IDX[b], _SUB4_CMP[b]             # (N, 4): the longitudinal and lateral roots

    def pair_shares(S, state):
        """Share of ``state`` in the six pairs of the root sets ``S`` (N, 4), and whether each pair
        is a union of atoms (a conjugate pair or two real roots)."""
        g = np.take(q2, flat + S[:, _BA], axis=0)       # (N, 6, 8): the pairs' first roots' rows ...
        g += np.take(q2, flat + S[:, _BB], axis=0)      # ... plus their second roots'
        np.abs(g, out=g)
        gs = np.einsum("npk->np", g)
        share = np.where(gs > 0, g[:, :, state] / np.where(gs > 0, gs, 1.0), g[:, :, state])
        return share

    # which of the six pairs of each set are unions of atoms: a table over the pair code (which roots
    # have a conjugate partner next to them, as checked above) and the set; rows whose roots are not
    # clean go to the single-model path, whatever this says
    okl, okt = _PAIR_UNION[0][code, b], _PAIR_UNION[1][code, b]

    # 2. phugoid: pair inside the longitudinal set with the largest u share; short period the rest
    su = pair_shares(Lset, _U)
    kph, amb = _best(np.where(okl, su, -np.inf), gap_tol)
    bad |= amb
    # strongly coupled phugoid and short period (speed shares within AMBIGUOUS_SHARE): the short
    # period is the pair nearest the roots of the short-period approximation (w, q sub-block)
    du = su[rows, kph] - su[rows, kph ^ 1]
    if AMBIGUOUS_SHARE is None:
        ambiguous = np.zeros(N, bool)
    else:
        bad |= ~(np.abs(du - AMBIGUOUS_SHARE) > gap_tol)
        ambiguous = du < AMBIGUOUS_SHARE
    if np.any(ambiguous):
        a = np.flatnonzero(ambiguous)
        spa = _eig2(A[a, _W, _W], A[a, _W, 2], A[a, 2, _W], A[a, 2, 2])  # (m, 2)
        wa, La = w[a], Lset[a]
        ra = np.arange(len(a))[:, None]
        z0, z1 = wa[ra, La[:, _BA]], wa[ra, La[:, _BB]]        # (m, 6)
        s0, s1 = spa[:, :1], spa[:, 1:]
        dist = np.minimum(np.abs(z0 - s0) + np.abs(z1 - s1), np.abs(z0 - s1) + np.abs(z1 - s0))
        bs, amb_s = _best(np.where(okl[a], -dist, -np.inf), gap_tol[a])  # nearest = largest -dist
        bad[a] |= amb_s
        kph[a] = bs ^ 1
    ph = np.take_along_axis(Lset, _BPAIRS[kph], axis=1)
    sp = np.take_along_axis(Lset, _BPAIRS[kph ^ 1], axis=1)
    # 3. Dutch roll: pair in the lateral set with the largest v share
    sv = pair_shares(Tset, _V)
    kdr, amb = _best(np.where(okt, sv, -np.inf), gap_tol)
    bad |= amb
    dr = np.take_along_axis(Tset, _BPAIRS[kdr], axis=1)
    rest = np.take_along_axis(Tset, _BPAIRS[kdr ^ 1], axis=1)
    rs = cplx[rows, rest[:, 0]] & cplx[rows, rest[:, 1]]
    # 4. roll: the real root with the larger p share (single-root participation)
    sr = np.abs(np.take(q2, flat + rest, axis=0))      # (N, 2, 8)
    ss = np.einsum("nik->ni", sr)
    ps = np.where(ss > 0, sr[:, :, _P] / np.where(ss > 0, ss, 1.0), sr[:, :, _P])  # (N, 2)
    first = ps[:, 0] >= ps[:, 1]  # Python max keeps the first of equal keys
    bad |= ~rs & ~(np.abs(ps[:, 0] - ps[:, 1]) > gap_tol)
    roll = np.where(first, rest[:, 0], rest[:, 1])
    spiral = np.where(first, rest[:, 1], rest[:, 0])

    idx = {"phugoid": ph, "short_period": sp, "dutch_roll": dr,
           "roll": np.where(rs, -1, roll)[:, None], "spiral": np.where(rs, -1, spiral)[:, None],
           "roll_spiral": np.where(rs[:, None], rest, -1)}
    # the bound of _amplified, max_i sum_k |q_ik|, is at most the Frobenius product cond (Cauchy-Schwarz,
    # row i of Q against column i of Rr); only rows where cond does not already clear the limit get it
    amp = cond.copy()
    hi = np.flatnonzero(~(cond <= 0.999 * _core_modes.AMPLIFICATION_LIMIT / 10))
    if len(hi):
        amp[hi] = np.einsum("nik->ni", np.abs(q[hi])).max(axis=1)
    return _sorted_indices(w, idx), q, bad, ambiguous, amp


def _amplified(q, idx, bound):
    """Rows whose :func:`fbwhq.core.modes.max_group_amplification` exceeds ``AMPLIFICATION_LIMIT / 10``
    (a mode cut out of a defective or repeated cluster), computed only where it can: that function
    returns at most ``max_i sum_k |q_ik|`` (its own bound, the triangle inequality), so a row whose
    ``bound`` (that quantity, computed by the caller; inf or NaN where unknown) is below the limit by a
    margin far above round-off cannot exceed it. The others get the function itself.
    (Reference: :func:`_amplified_reference`, the function on every row; tests compare them.)"""
    limit = _core_modes.AMPLIFICATION_LIMIT / 10
    out = np.zeros(len(q), bool)
    sel = np.flatnonzero(~(bound <= limit * (1 - 1e-9)))
    if len(sel):
        out[sel] = _core_modes.max_group_amplification(q[sel], {k: v[sel] for k, v in idx.items()}) > limit
    return out


def _amplified_reference(q, idx):
    """:func:`_amplified` the obvious way: the amplification of every row."""
    return _core_modes.max_group_amplification(q, idx) > _core_modes.AMPLIFICATION_LIMIT / 10


def _eig2(a, b, c, d):
    """Eigenvalues (m, 2) of the 2x2 matrices ``[[a, b], [c, d]]`` in closed form: the trace half
    plus or minus the root of ``((a - d) / 2)^2 + b c`` (to round-off the LAPACK values; they are
    only compared by distance, with a tie tolerance far above round-off)."""
    h = 0.5 * (a + d)
    disc = (0.5 * (a - d)) ** 2 + b * c
    r = np.sqrt(np.abs(disc))
    re = np.where(disc >= 0, r, 0.0)
    im = np.where(disc < 0, r, 0.0)
    return np.stack([(h + re) + 1j * im, (h - re) - 1j * im], axis=1)


def _pf_from_q(w, q):
    """Participation factors of each root from ``q`` (see :func:`_identify`) (N, root, state)."""
    n = w.shape[1]
    ar = np.arange(n)
    partner = np.where(w.imag > 0, np.minimum(ar + 1, n - 1), np.where(w.imag < 0, np.maximum(ar - 1, 0), ar))
    return np.where((w.imag != 0)[:, :, None], 0.5 * (q + q[np.arange(len(w))[:, None], partner]), q)


def _two_of(mask):
    """Positions of the (first) two True entries of each row, ascending (N, 2)."""
    first = np.argmax(mask, axis=1)
    m2 = mask.copy()
    m2[np.arange(len(mask)), first] = False
    return np.stack([first, np.argmax(m2, axis=1)], axis=1)


def _sorted_indices(w, idx):
    """Order each mode's roots as the single-model path: real part ascending, then imaginary descending."""
    out = {}
    for name, ix in idx.items():
        if ix.shape[1] == 2:
            z = np.take_along_axis(w, np.maximum(ix, 0), axis=1)
            swap = (z[:, 1].real < z[:, 0].real) | ((z[:, 1].real == z[:, 0].real) & (z[:, 1].imag > z[:, 0].imag))
            ix = np.where(swap[:, None], ix[:, ::-1], ix)
        out[name] = ix
    return out


def _group_participation(pf, ix):
    """|Re diag P| of the group ``ix`` (N, k) normalised to sum to one (N, 8); NaN where absent."""
    rows = np.arange(pf.shape[0])[:, None]
    d = np.abs(pf[rows, np.maximum(ix, 0), :].sum(axis=1))
    s = d.sum(axis=1, keepdims=True)
    out = np.divide(d, s, out=d.copy(), where=s > 0)
    out[ix[:, 0] < 0] = np.nan
    return out


# --------------------------------------------------------------------------- structure: the two 4x4 blocks

#: Rows whose estimated eigenvalue shift from the longitudinal-lateral coupling,
#: ``kappa ||A12||_F ||A21||_F / gap``, is at most ``COUPLING_SHIFT * max|lambda|`` are graded from
#: the two 4x4 blocks (see :func:`_block_rows` and docs/batch.md).
COUPLING_SHIFT = 1e-9
_LONG, _LAT = slice(0, 4), slice(4, 8)
# the six pairs of four roots (three splits into two pairs): pair k's complement is pair k ^ 1
_BPAIRS = np.array([[0, 1], [2, 3], [0, 2], [1, 3], [0, 3], [1, 2]])
_BA, _BB = _BPAIRS[:, 0], _BPAIRS[:, 1]
_OTHERS = np.array([[j for j in range(4) if j != i] for i in range(4)])
_BU, _BW, _BQ = 0, 1, 2          # u, w, q in the longitudinal block
_BV, _BP, _BPHI = 0, 1, 3        # v, p, phi in the lateral block


def _coupling_candidates(A):
    """Rows that may be graded from the blocks: finite, and ``||A12|| ||A21|| <= 2 COUPLING_SHIFT ||A||^2``
    (a necessary condition for the shift estimate to pass, since kappa >= 1, gap <= 2 ||A|| and
    max|lambda| <= ||A||, all Frobenius)."""
    n12 = np.sqrt(np.einsum("nij,nij->n", A[:, _LONG, _LAT], A[:, _LONG, _LAT]))
    n21 = np.sqrt(np.einsum("nij,nij->n", A[:, _LAT, _LONG], A[:, _LAT, _LONG]))
    nA2 = np.einsum("nij,nij->n", A, A)
    return (n12 * n21 <= 2 * COUPLING_SHIFT * nA2), n12, n21


def _kappa(c, B, B2):
    """Eigenvalue condition numbers ``||l_i|| ||r_i|| = ||P_i||_F`` (m, 4) from the full projectors."""
    m = B.shape[0]
    pw = np.empty((m, 4, 4, 4))
    pw[:, 0] = np.eye(4)
    pw[:, 1] = B
    pw[:, 2] = B2
    pw[:, 3] = B2 @ B
    P = np.einsum("nik,nkab->niab", c, pw).reshape(m, 4, 16)
    return np.sqrt((P.real ** 2 + P.imag ** 2).sum(axis=2))


# --------------------------------------------------------------------------- structure: columnar 4x4 kernels
# The two 4x4 blocks of every candidate row are held "columnar": X[a, b] is the (M,) vector of entry
# (a, b) over the M = 2 m blocks (longitudinal blocks, then lateral), so that every step below is an
# elementwise pass over long vectors (no per-model small-matrix calls, no reductions over short axes).

#: Rounding bound factor of the principal-minor expansions of the characteristic polynomial: each
#: coefficient is a sum of products of at most four entries, formed in at most ~8 rounded operations,
#: so its error is at most ``_GAMMA`` times the same expansion on ``|X|`` with every sign ``+``.
_GAMMA = 16 * np.finfo(float).eps
#: A root from the closed form is used where its first-order error bound (coefficient rounding over
#: ``|p'(lambda)|``, plus the last Newton correction) is at most ``QUARTIC_TOL`` times the row's
#: largest root modulus; other rows take ``numpy.linalg.eigvals`` (LAPACK) for their blocks.
QUARTIC_TOL = 1e-13
_SUB3 = ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))
_CPAIRS = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))


def _charpoly4(X):
    """Coefficients ``(c3, c2, c1, c0)`` of ``det(s I - X) = s^4 + c3 s^3 + c2 s^2 + c1 s + c0`` of the
    columnar 4x4 blocks ``X`` (4, 4, M), by principal minors, and the same expansions on ``|X|``
    with all signs ``+`` (``E3, E2, E1, E0``: the coefficients' rounding-error scale)."""
    aX = np.abs(X)
    m2, M2 = {}, {}
    for a, b in _CPAIRS:
        p1, p2 = X[a, a] * X[b, b], X[a, b] * X[b, a]
        m2[a, b] = p1 - p2
        M2[a, b] = np.abs(p1) + np.abs(p2)
    e1 = X[0, 0] + X[1, 1] + X[2, 2] + X[3, 3]
    E1 = aX[0, 0] + aX[1, 1] + aX[2, 2] + aX[3, 3]
    e2 = functools.reduce(np.add, m2.values())
    E2 = functools.reduce(np.add, M2.values())
    e3 = E3 = 0.0
    for a, b, c in _SUB3:
        t1 = X[a, a] * m2[b, c]
        t2 = X[a, b] * (X[b, a] * X[c, c] - X[b, c] * X[c, a])
        t3 = X[a, c] * (X[b, a] * X[c, b] - X[b, b] * X[c, a])
        e3 = e3 + (t1 - t2 + t3)
        E3 = E3 + (aX[a, a] * M2[b, c] + aX[a, b] * (aX[b, a] * aX[c, c] + aX[b, c] * aX[c, a])
                   + aX[a, c] * (aX[b, a] * aX[c, b] + aX[b, b] * aX[c, a]))
    # det by the Laplace expansion along rows (0, 1): sum over column pairs (i, j) of
    # sign * minor_01(i, j) * minor_23(complement)
    e4 = E4 = 0.0
    for (i, j), sign in zip(_CPAIRS, (1, -1, 1, 1, -1, 1)):
        k, l = (c for c in range(4) if c not in (i, j))
        top = X[0, i] * X[1, j] - X[0, j] * X[1, i]
        bot = X[2, k] * X[3, l] - X[2, l] * X[3, k]
        e4 = e4 + sign * (top * bot)
        E4 = E4 + ((aX[0, i] * aX[1, j] + aX[0, j] * aX[1, i]) * (aX[2, k] * aX[3, l] + aX[2, l] * aX[3, k]))
    return (-e1, e2, -e3, e4), (E1, E2, E3, E4)


def _largest_cubic_root(A, B, C):
    """Largest real root of ``y^3 + A y^2 + B y + C`` (Cardano / trigonometric form, one Newton step)."""
    P = B - A * A / 3
    Q = (2 * A * A * A / 27) - A * B / 3 + C
    disc = (Q / 2) ** 2 + (P / 3) ** 3
    sq = np.sqrt(np.maximum(disc, 0.0))
    one = np.cbrt(-Q / 2 + sq) + np.cbrt(-Q / 2 - sq)
    Pn = np.minimum(P, -1e-300)
    arg = np.clip((3 * Q / (2 * Pn)) * np.sqrt(-3 / Pn), -1.0, 1.0)
    three = 2 * np.sqrt(-Pn / 3) * np.cos(np.arccos(arg) / 3)
    y = np.where(disc > 0, one, three) - A / 3
    for _ in range(2):
        f = ((y + A) * y + B) * y + C
        df = (3 * y + 2 * A) * y + B
        y = np.where(df != 0, y - f / np.where(df != 0, df, 1.0), y)
    return y


def _bairstow(c, u, v):
    """One Newton step for the quadratic factor ``s^2 + u s + v`` of the monic quartic ``c``: the
    remainder ``r1 s + r0`` of ``p mod (s^2 + u s + v)`` and its Jacobian in closed form (from
    ``s^(k+1) = s s^k`` reduced by ``s^2 = -u s - v``). Returns the new ``u, v`` and the step."""
    c3, c2, c1, c0 = c
    uu = u * u
    r1 = c1 - c2 * u + c3 * (uu - v) + u * (2 * v - uu)
    r0 = c0 - c2 * v + c3 * u * v + v * (v - uu)
    j11 = -c2 + 2 * u * c3 + 2 * v - 3 * uu
    j12 = 2 * u - c3
    j21 = v * (c3 - 2 * u)
    j22 = -c2 + c3 * u + 2 * v - uu
    det = j11 * j22 - j12 * j21
    ok = det != 0
    det = np.where(ok, det, 1.0)
    du = np.where(ok, (j22 * r1 - j12 * r0) / det, 0.0)
    dv = np.where(ok, (j11 * r0 - j21 * r1) / det, 0.0)
    return u - du, v - dv, du, dv


def _quadratic_roots(u, v):
    """Roots of ``s^2 + u s + v`` as (re0, im0, re1, im1): a complex pair with the positive
    imaginary part first, or two real roots (the larger in modulus by the stable formula)."""
    d = u * u / 4 - v
    cpx = d < 0
    sd = np.sqrt(np.abs(d))
    big = -u / 2 - np.where(u >= 0, sd, -sd)
    small = np.divide(v, big, out=np.zeros_like(big), where=big != 0)
    zero = np.zeros_like(u)
    return (np.where(cpx, -u / 2, big), np.where(cpx, sd, zero),
            np.where(cpx, -u / 2, small), np.where(cpx, -sd, zero))


def _quartic_roots(c, E):
    """Roots of the monic real quartics ``c`` (M,) each, in the order LAPACK gives (a conjugate pair
    adjacent, positive imaginary part first), in real arithmetic: two real quadratic factors from
    Ferrari's resolvent cubic, each polished by a Bairstow (Newton) step on the quartic, then
    their roots (a complex root's partner is its exact conjugate).

    Returns ``lam`` (4, M) complex and ``bound`` (M,): the largest first-order error bound of the four
    roots, ``_GAMMA sum_k E_k |lambda|^(4-k) / |p'(lambda)|`` (coefficient rounding) plus the effect of
    the last Bairstow step ``(|du| |lambda| + |dv|) / |lambda - lambda'|`` (inf where the closed form
    fails: no positive resolvent root, non-finite values)."""
    c3, c2, c1, c0 = c
    sh = c3 / 4
    p = c2 - 6 * sh * sh
    q = c1 - 2 * c2 * sh + 8 * sh ** 3
    r = c0 - c1 * sh + c2 * sh * sh - 3 * sh ** 4
    mr = _largest_cubic_root(p, p * p / 4 - r, -q * q / 8)
    good = mr > 0
    s = np.sqrt(np.where(good, 2 * mr, 1.0))
    h = q / (2 * s)
    roots, steps = [], []
    for beta, gam in ((-s, p / 2 + mr + h), (s, p / 2 + mr - h)):
        u, v = beta + 2 * sh, gam + sh * (beta + sh)   # t = s + sh back to s
        u, v, du, dv = _bairstow(c, u, v)   # one step: its size enters the bound (a second changes nothing)
        roots.append(_quadratic_roots(u, v))
        steps.append((np.abs(du), np.abs(dv)))
    re = np.stack([roots[0][0], roots[0][2], roots[1][0], roots[1][2]])
    im = np.stack([roots[0][1], roots[0][3], roots[1][1], roots[1][3]])
    lam = np.empty(re.shape, dtype=complex)
    lam.real, lam.imag = re, im
    a = np.hypot(re, im)
    E1, E2, E3, E4 = E  # of the s^3, s^2, s, 1 coefficients
    ecoef = E4 + a * (E3 + a * (E2 + a * (E1 + a)))
    dist = {}
    for i, j in _CPAIRS:
        dist[i, j] = dist[j, i] = np.hypot(re[i] - re[j], im[i] - im[j])
    with np.errstate(all="ignore"):
        bound = None
        for i in range(4):
            others = [dist[i, j] for j in range(4) if j != i]
            dp = others[0] * others[1] * others[2]           # |p'(lambda_i)|
            own = dist[i, i ^ 1]                              # the root's partner in its factor
            du, dv = steps[i // 2]
            b = _GAMMA * ecoef[i] / dp + (du * a[i] + dv) / own
            bound = b if bound is None else np.maximum(bound, b)
    fin = np.isfinite(re).all(axis=0) & np.isfinite(im).all(axis=0)
    bound = np.where(good & fin & np.isfinite(bound), bound, np.inf)
    return lam, bound


def _lagrange_cols(lam):
    """Coefficients ``c[i, k]`` (4, 4, M) of the Lagrange polynomials ``L_i(s) = sum_k c_ik s^k =
    prod_{j != i} (s - lam_j) / (lam_i - lam_j)`` of four distinct roots ``lam`` (4, M), columnar."""
    a, b, cc = lam[_OTHERS[:, 0]], lam[_OTHERS[:, 1]], lam[_OTHERS[:, 2]]   # (4, M) each
    inv = 1.0 / ((lam - a) * (lam - b) * (lam - cc))
    ab = a * b
    out = np.empty((4, 4) + lam.shape[1:], dtype=complex)
    out[:, 0] = -(ab * cc) * inv
    out[:, 1] = (ab + (a + b) * cc) * inv
    out[:, 2] = -(a + b + cc) * inv
    out[:, 3] = inv
    return out


def _sq4(X):
    """``X @ X`` of columnar 4x4 blocks (4, 4, M)."""
    return functools.reduce(np.add, [X[:, j, None, :] * X[None, j, :, :] for j in range(4)])


def _best0(score, gap_tol):
    """:func:`_best` over the first axis of a columnar score (K, M)."""
    best = np.argmax(score, axis=0)
    cols = np.arange(score.shape[1])
    top = score[best, cols]
    s2 = score.copy()
    s2[best, cols] = -np.inf
    second = s2.max(axis=0)
    return best, ~(top - second > gap_tol) | ~np.isfinite(top)


def _block_rows(A, cand, n12, n21):
    """Identify the modes of the rows ``cand`` of ``A`` from the two 4x4 blocks.

    Returns ``rows`` (the rows settled here), and for them ``w`` (k, 8) (the longitudinal block's
    roots, then the lateral block's; a conjugate pair adjacent, positive imaginary part first), mode
    indices into ``w``, ``q`` (k, 8, 8) (participation factors in the convention of
    :func:`_identify`), the ``|phi/v|`` of each root's right eigenvector (k, 8) (NaN for the
    longitudinal roots), and the phugoid/short-period ``ambiguous`` flag. Rows not settled (coupling
    above the threshold, roots closer than the atom tolerance, participation condition above
    :data:`COND_LIMIT`, or a choice within its rounding tolerance of a tie) are left to the 8x8 path.

    All of it runs on the columnar blocks (see above): the roots from the characteristic polynomial
    (:func:`_quartic_roots`, LAPACK ``eigvals`` for the blocks whose error bound exceeds
    :data:`QUARTIC_TOL`), the participation factors from the Lagrange projectors ``P_i = L_i(B)``
    (distinct roots; Cayley-Hamilton): ``pf[i, a] = P_i[a, a] = sum_k c_ik (B^k)[a, a]``.
    """
    ci = np.flatnonzero(cand)
    Ab = A if len(ci) == len(A) else A[ci]
    m = len(ci)
    M = 2 * m
    X = np.empty((4, 4, M))
    X[:, :, :m] = Ab[:, _LONG, _LONG].transpose(1, 2, 0)
    X[:, :, m:] = Ab[:, _LAT, _LAT].transpose(1, 2, 0)
    with np.errstate(all="ignore"):
        coef, E = _charpoly4(X)
        lam, qbound = _quartic_roots(coef, E)                       # (4, M)
        amod = np.abs(lam).max(axis=0)
        rscale = np.maximum(amod[:m], amod[m:])
        slow = ~(qbound <= QUARTIC_TOL * np.concatenate([rscale, rscale]))
    if slow.any():  # LAPACK for the blocks the closed form does not settle to QUARTIC_TOL
        sb = np.flatnonzero(slow)
        lam[:, sb] = np.asarray(np.linalg.eigvals(np.ascontiguousarray(X[:, :, sb].transpose(2, 0, 1))),
                                dtype=complex).T
    w8 = np.concatenate([lam[:, :m], lam[:, m:]])                    # (8, m)
    re, im = w8.real, w8.imag
    with np.errstate(all="ignore"):
        scale = np.maximum(np.abs(w8).max(axis=0), 1e-12)
    tol = 1e-7 * scale
    ok = np.isfinite(re).all(axis=0) & np.isfinite(im).all(axis=0)
    # atoms as in _identify: every complex root has its exact conjugate beside it, and all other roots
    # (also across the blocks) are more than 10 x tol apart
    cplx = im != 0
    for i in range(8):  # the partner of a root: the next one for Im > 0, the previous one for Im < 0
        up, down = im[i] > 0, im[i] < 0
        nxt, prv = (i + 1 if i % 4 < 3 else i), (i - 1 if i % 4 > 0 else i)
        bad_up = up & ~((re[nxt] == re[i]) & (im[nxt] == -im[i]) & (im[i] > 10 * tol)) if nxt != i else up
        bad_down = down & ~((re[prv] == re[i]) & (im[prv] == -im[i]) & (-im[i] > 10 * tol)) if prv != i else down
        ok &= ~(bad_up | bad_down)
    is_conj = ((_PJ == _PI + 1) & (_PI // 4 == _PJ // 4))[:, None] & (im[_PI] > 0)
    d2 = (re[_PI] - re[_PJ]) ** 2 + (im[_PI] - im[_PJ]) ** 2
    ok &= np.where(is_conj, np.inf, d2).min(axis=0) > (10 * tol) ** 2
    # participation factors: pf (root, state, M) = Re sum_k c_ik (B^k)[a, a]
    ar = np.arange(4)
    X2 = _sq4(X)
    Xt = X.transpose(1, 0, 2)
    dk = np.stack([X[ar, ar], X2[ar, ar], (X2 * Xt).sum(axis=1)])   # (3, state, M): diag B, B^2, B^3
    with np.errstate(all="ignore"):
        c = _lagrange_cols(lam)                                     # (root, power, M)
        cr = c.real
        pf = cr[:, 0, None] + cr[:, 1, None] * dk[0] + cr[:, 2, None] * dk[1] + cr[:, 3, None] * dk[2]
        # rounding: (B^k)_aa is computed to about k eps (|B|^k)_aa, so each diagonal entry of P_i to about
        # eps sum_k k |c_ik| (|B|^k)_aa: invariant under a change of units of the states, as pf is
        aX = np.abs(X)
        aX2 = _sq4(aX)
        ac = np.abs(cr) + np.abs(c.imag)   # >= |c| (so the bounds below stay bounds)
        # max_a sum_k <= sum_k max_a: a bound of the bound, still invariant under a change of units
        ak = (np.abs(dk[0]).max(axis=0), 2 * aX2[ar, ar].max(axis=0), 3 * (aX2 * aX.transpose(1, 0, 2)).sum(axis=1).max(axis=0))
        bound = ac[:, 0] + ac[:, 1] * ak[0] + ac[:, 2] * ak[1] + ac[:, 3] * ak[2]     # (root, M)
        apf = np.abs(pf).sum(axis=1)                                # (root, M)
        err = 1e3 * np.finfo(float).eps * (bound / np.maximum(apf, 1e-300)).max(axis=0)
    err = np.maximum(err[:m], err[m:])
    # scaling-invariant conditioning: sum |pf| over states and roots (8 for a normal matrix; large when
    # the eigenvectors are nearly parallel)
    cond = apf[:, :m].sum(axis=0) + apf[:, m:].sum(axis=0)
    ok &= np.isfinite(cond) & (cond <= COND_LIMIT)
    l1, l2 = lam[:, :m], lam[:, m:]
    # the coupling: estimated eigenvalue shift kappa ||A12|| ||A21|| / gap (second-order perturbation);
    # zero where either off-diagonal block is zero (block-triangular: the roots are the blocks')
    weak = (n12[ci] != 0) & (n21[ci] != 0)
    if np.any(weak):
        wk = np.flatnonzero(weak)
        allw = len(wk) == m
        sel2 = slice(None) if allw else np.concatenate([wk, wk + m])
        with np.errstate(all="ignore"):
            l1w, l2w = (l1, l2) if allw else (l1[:, wk], l2[:, wk])
            gap2 = functools.reduce(np.minimum, [(l1w[i].real - l2w[j].real) ** 2 + (l1w[i].imag - l2w[j].imag) ** 2
                                                 for i in range(4) for j in range(4)])
            coupling = n12[ci][wk] * n21[ci][wk] / np.sqrt(gap2)
            # first a cheap bound, ||P_i||_F <= sum_k |c_ik| ||B^k||_F, then the exact kappa where it is needed
            Xw, X2w = X[:, :, sel2], X2[:, :, sel2]
            nb = np.sqrt((Xw * Xw).sum(axis=(0, 1)))
            nb2 = np.sqrt((X2w * X2w).sum(axis=(0, 1)))
            acw = ac[:, :, sel2]
            kb = (2 * acw[:, 0] + acw[:, 1] * nb + acw[:, 2] * nb2 + acw[:, 3] * (nb2 * nb)).max(axis=0)
            kb = np.maximum(kb[:len(wk)], kb[len(wk):])
            passed = kb * coupling <= COUPLING_SHIFT * scale[wk]
            more = np.flatnonzero(~passed)
            if len(more):
                sel = wk[more]
                rowsof = lambda Y, s: np.ascontiguousarray(np.moveaxis(Y[..., s], -1, 0))  # noqa: E731
                kw = np.stack([_kappa(rowsof(c, sel), rowsof(X, sel), rowsof(X2, sel)),
                               _kappa(rowsof(c, sel + m), rowsof(X, sel + m), rowsof(X2, sel + m))])
                passed[more] = kw.max(axis=(0, 2)) * coupling[more] <= COUPLING_SHIFT * scale[sel]
        ok[wk] &= passed
    rtol = 1e-9 + 1e-13 * np.where(np.isfinite(cond), cond, 0.0) + np.where(np.isfinite(err), err, np.inf)
    cols = np.arange(m)

    def pair_shares(pfr, lamb, s):
        """Share of state ``s`` in the six candidate pairs (6, m) (-inf where the pair is not a union
        of atoms: a real pair or a conjugate pair)."""
        g = np.abs(pfr[_BA] + pfr[_BB])                          # (6, state, m)
        tot = g.sum(axis=1)
        share = np.divide(g[:, s], tot, out=np.zeros_like(tot), where=tot > 0)
        ia, ib = lamb[_BA].imag, lamb[_BB].imag
        valid = ((ia == 0) & (ib == 0)) | ((ia != 0) & (ib == -ia))
        return np.where(valid, share, -np.inf), valid

    pf1, pf2 = pf[:, :, :m], pf[:, :, m:]
    # longitudinal: phugoid = pair with the largest u share; short period the other pair
    su, v1 = pair_shares(pf1, l1, _BU)
    kph, amb = _best0(su, rtol)
    ok &= ~amb
    du = su[kph, cols] - su[kph ^ 1, cols]
    ambiguous = np.zeros(m, bool) if AMBIGUOUS_SHARE is None else du < AMBIGUOUS_SHARE
    if AMBIGUOUS_SHARE is not None:
        ok &= np.abs(du - AMBIGUOUS_SHARE) > rtol
    if np.any(ambiguous):  # the short period is the pair nearest the roots of the w, q sub-block
        a = np.flatnonzero(ambiguous)
        spa = _eig2(Ab[a, _BW, _BW], Ab[a, _BW, _BQ], Ab[a, _BQ, _BW], Ab[a, _BQ, _BQ])
        z0, z1 = l1[_BA][:, a].T, l1[_BB][:, a].T                 # (na, 6)
        s0, s1 = spa[:, :1], spa[:, 1:]
        dist = np.minimum(np.abs(z0 - s0) + np.abs(z1 - s1), np.abs(z0 - s1) + np.abs(z1 - s0))
        ksp, amb_s = _best(np.where(v1[:, a].T, -dist, -np.inf), rtol[a])
        ok[a] &= ~amb_s
        kph[a] = ksp ^ 1
    ph, sp = _BPAIRS[kph], _BPAIRS[kph ^ 1]
    # lateral: Dutch roll = pair with the largest v share; the rest a roll-spiral pair or roll + spiral
    sv, _ = pair_shares(pf2, l2, _BV)
    kdr, amb = _best0(sv, rtol)
    ok &= ~amb
    dr, rest = _BPAIRS[kdr], _BPAIRS[kdr ^ 1]
    rs = l2[rest[:, 0], cols].imag != 0
    s2 = np.abs(pf2)
    ss = s2.sum(axis=1)
    p_share = np.divide(s2[:, _BP], ss, out=np.zeros_like(ss), where=ss > 0)   # (root, m)
    ps = np.stack([p_share[rest[:, 0], cols], p_share[rest[:, 1], cols]], axis=1)
    first = ps[:, 0] >= ps[:, 1]
    ok &= rs | (np.abs(ps[:, 0] - ps[:, 1]) > rtol)
    roll = np.where(first, rest[:, 0], rest[:, 1]) + 4
    spiral = np.where(first, rest[:, 1], rest[:, 0]) + 4
    keep = np.flatnonzero(ok)
    lat = m + keep
    if len(keep) < m:
        ph, sp, dr, rest, rs, roll, spiral = ph[keep], sp[keep], dr[keep], rest[keep], rs[keep], roll[keep], spiral[keep]
        ambiguous = ambiguous[keep]
    k = len(keep)
    w = np.ascontiguousarray(w8[:, keep].T)
    idx = {"phugoid": ph, "short_period": sp, "dutch_roll": dr + 4,
           "roll": np.where(rs, -1, roll)[:, None], "spiral": np.where(rs, -1, spiral)[:, None],
           "roll_spiral": np.where(rs[:, None], rest + 4, -1)}
    # participation factors in the convention of _identify (a pair's two rows hold Re pf of the pair)
    q = np.zeros((k, 8, 8))
    q[:, :4, :4] = pf[:, :, keep].transpose(2, 0, 1)
    q[:, 4:, 4:] = pf[:, :, lat].transpose(2, 0, 1)
    # |phi / v| of each lateral root's right eigenvector: the columns of P_i are multiples of r_i, so
    # r_phi / r_v = P_i[phi, v] / P_i[v, v]
    Xl, X2l, cl = X[:, :, lat], X2[:, :, lat], c[:, :, lat]
    bpv = (Xl[_BPHI, _BV], X2l[_BPHI, _BV], (X2l[_BPHI, :] * Xl[:, _BV]).sum(axis=0))
    dv = dk[:, _BV, lat]
    with np.errstate(all="ignore"):
        num = np.abs(cl[:, 1] * bpv[0] + cl[:, 2] * bpv[1] + cl[:, 3] * bpv[2])
        den = np.abs(cl[:, 0] + cl[:, 1] * dv[0] + cl[:, 2] * dv[1] + cl[:, 3] * dv[2])
        r8 = np.where(den > 0, num / den, np.nan)                 # (root, k)
    ratio = np.concatenate([np.full((k, 4), np.nan), r8.T], axis=1)
    idx = _sorted_indices(w, idx)
    # max_i sum_k |q_ik| (the bound of _amplified): q's rows are pf's, so sum_k |q_ik| is apf
    amp = apf.max(axis=0)
    amp = np.maximum(amp[:m], amp[m:]) if k == m else np.maximum(amp[keep], amp[lat])
    return ci[keep], w, idx, q, ratio, ambiguous, amp


# --------------------------------------------------------------------------- mode parameters


_mode_parameters = mode_parameters_array  # the one implementation, fbwhq.core.modes


def _modes_from_indices(w, idx):
    modes = {}
    for name in MODE_NAMES:
        ix = idx[name]
        present = ix[:, 0] >= 0
        every = bool(present.all())
        if not every and not present.any():  # in no model: NaN parameters, nothing to compute
            nan = np.full(len(w), np.nan)
            p = {q: nan.copy() for q in _PARAMS}
            p["oscillatory"] = np.zeros(len(w), bool)
            p["eigenvalues"] = np.full(ix.shape, np.nan + 0j)
            p["present"] = present
            modes[name] = p
            continue
        lam = np.take_along_axis(w, ix if every else np.maximum(ix, 0), axis=1)
        if not every:
            lam[~present] = np.nan
        p = _mode_parameters(lam)
        if not every:
            for q in _PARAMS:
                p[q] = np.where(present, p[q], np.nan)
            p["oscillatory"] = p["oscillatory"] & present
        p["eigenvalues"] = lam
        p["present"] = present
        modes[name] = p
    return modes


# --------------------------------------------------------------------------- grading (the core rules)


def _grade(modes, n_alpha, pb_dr, spec, aircraft_class, category) -> dict:
    """Levels of every graded mode by the one grader (:func:`fbwhq.core.hq.grade_mode_arrays`);
    :data:`LEVEL_NOT_GRADED` where the mode is absent or the spec has no criterion for it."""
    values = mode_values_arrays(modes, n_alpha, pb_dr, spec.cap_convention)
    levels = {}
    for name in GRADED:
        vals, graded = values[name]
        if not graded.any():  # the mode is in no model (criteria validated up front in grade_many)
            levels[name] = np.full(len(graded), LEVEL_NOT_GRADED, dtype=np.int8)
            continue
        g = grade_mode_arrays(spec, name, vals, aircraft_class, category, margins=False)
        levels[name] = np.where(graded, g.level, LEVEL_NOT_GRADED).astype(np.int8)
    return levels


# --------------------------------------------------------------------------- engine


@functools.lru_cache(maxsize=8)
def _load_bundled(name: str):
    from .criteria import load_spec

    return load_spec(name)


def _load(spec):
    from .criteria import load_spec

    if isinstance(spec, str) and not (spec.endswith(".toml") or "/" in spec or os.sep in spec):
        return _load_bundled(spec)  # a bundled spec: parsed once per process
    return load_spec(spec) if isinstance(spec, str) or hasattr(spec, "__fspath__") else spec


def _phi_beta_all(R, speed):
    """|phi/beta| of every right eigenvector, exactly as :func:`fbwhq.grading.phi_beta` (NaN = None)."""
    with np.errstate(all="ignore"):
        beta = np.abs(R[:, _V, :]) / speed[:, None]
        pb = np.abs(R[:, _PHI, :]) / beta
    return np.where(beta > 0, pb, np.nan)


def _dr_phi_beta(phi_beta, idx):
    ix = idx["dutch_roll"][:, 0]
    pb = phi_beta[np.arange(len(ix)), np.maximum(ix, 0)]
    return np.where(ix >= 0, pb, np.nan)


def _single(A, speed, spec, aircraft_class, category, w):
    """One model by the single-model path; returns (indices, mode rows, levels)."""
    from scipy.optimize import linear_sum_assignment

    from .core.naming import modes_of
    from .grading import grade_modes

    modes = modes_of(A, CANONICAL_STATES)
    res = grade_modes(modes, spec, aircraft_class=aircraft_class, category=category, A=A,
                      states=CANONICAL_STATES, speed=None if math.isnan(speed) else float(speed))
    names = [k for k in modes]
    if not names:  # no mode identified (e.g. a defective cluster): nothing to place
        return {}, modes, res.levels
    flat = np.concatenate([modes[k].eigenvalues for k in names])
    r, c = linear_sum_assignment(np.abs(flat[:, None] - w[None, :]))
    pos = np.empty(len(flat), int)
    pos[r] = c
    idx, start = {}, 0
    for k in names:
        m = len(modes[k].eigenvalues)
        idx[k] = pos[start:start + m]
        start += m
    return idx, modes, res.levels


def _from_models(models, speed, aircraft_class, category, n_alpha):
    """Stack, speeds, class, category and n/alpha of a sequence of LinearModels, by the rule of
    :func:`fbwhq.grading.resolve_class_category` (one class and category for the whole stack)."""
    from .grading import resolve_class_category
    from .model import LinearModel

    models = [models] if isinstance(models, LinearModel) else list(models)
    if not models:
        raise ValueError("grade_many: an empty sequence of models; expected at least one")
    pairs = {resolve_class_category(m, aircraft_class, category) for m in models}
    if len(pairs) != 1:
        raise ValueError(f"grade_many: the models resolve to several (class, category) pairs {sorted(pairs)}; "
                         "expected one (give aircraft_class and category)")
    bad = [m.id for m in models if tuple(m.states) != CANONICAL_STATES]
    if bad:
        raise ValueError(f"grade_many: model(s) {bad} do not have the 8 canonical states "
                         f"{', '.join(CANONICAL_STATES)}; grade them one by one with fbwhq.grading.grade")
    cls, cat = pairs.pop()
    A = np.stack([m.A for m in models])
    if speed is None:
        speed = np.array([np.nan if m.condition.speed is None else m.condition.speed for m in models])
    if n_alpha is None and any(m.condition.n_alpha is not None for m in models):
        n_alpha = np.array([(-(np.nan if m.condition.speed is None else m.condition.speed) * m.A[_W, _W] / G0)
                            if m.condition.n_alpha is None else m.condition.n_alpha for m in models])
    return A, speed, cls, cat, n_alpha


#: The identification passes run on chunks of at most this many models: their temporaries (a few
#: hundred kB per array) then stay in the CPU caches instead of streaming through memory. Measured
#: on the 2-core machine of benchmarks/bench_grade_many.py, 20 000 models of case 1a, CPU time of
#: grade_many: one pass 223 ms (block path) / 796 ms (8x8 path), chunks of 2048 152 / 456 ms, of
#: 4096 152 / 486-569 ms (loaded machine, +-15 %).
CHUNK = 2048


def _empty_rows(N):
    """Roots NaN, participation 0, |phi/beta| NaN and mode indices -1 for N rows (to be filled in)."""
    return (np.full((N, _NSTATE), np.nan + 0j), np.zeros((N, _NSTATE, _NSTATE)), np.full((N, _NSTATE), np.nan),
            {name: np.full((N, _SIZES[name]), -1, dtype=np.intp) for name in MODE_NAMES})


def _in_chunks(func, n, *arrays):
    """``func(*chunks)`` over consecutive chunks of at most :data:`CHUNK` rows of ``arrays`` (each
    (n, ...)), the outputs joined: arrays and dicts of arrays are concatenated; the first output of
    :func:`_block_rows` (row positions) is offset by the chunk's start."""
    if n <= CHUNK:
        return func(*arrays)
    parts, starts = [], range(0, n, CHUNK)
    for s in starts:
        parts.append(func(*(a[s:s + CHUNK] for a in arrays)))
    out = []
    for j, first in enumerate(parts[0]):
        if isinstance(first, dict):
            out.append({k: np.concatenate([p[j][k] for p in parts]) for k in first})
        elif func is _block_rows and j == 0:
            out.append(np.concatenate([p[0] + s for p, s in zip(parts, starts)]))
        else:
            out.append(np.concatenate([p[j] for p in parts]))
    return tuple(out)


def grade_many(A, speed=None, *, spec="mil-f-8785c", aircraft_class=None, category=None,
               track=False, reference=0, n_alpha=None, structure=True) -> GradeManyResult:
    """Identify, parameterise and grade the modes of a stack of 8-state models at once.

    Parameters
    ----------
    A : array_like (N, 8, 8) or (8, 8), or a LinearModel or sequence of LinearModels
        State matrices in canonical order ``u, w, q, theta, v, p, r, phi`` [SI, 1/s]. Models give
        their matrices, speeds, stated n/alpha, and (by the rule of :func:`fbwhq.grading.grade`,
        :func:`fbwhq.grading.resolve_class_category`) the class and category.
    speed : float or array_like (N,) or None
        True airspeed [m/s], for ``n/alpha = -V A[:, 1, 1] / g`` and ``|phi/beta|`` (beta = v/V);
        None or NaN: unknown (those quantities are then unavailable). With models, None takes
        their speeds.
    spec : str or Spec
        Bundled spec name, path or loaded :class:`fbwhq.criteria.Spec`.
    aircraft_class, category : str, optional
        As for :func:`fbwhq.grading.grade`. With models, None takes the models' (class default
        III). Raw arrays carry no flight condition: None then means class ``III`` and category
        ``B`` (the defaults of earlier versions); give the category the models are flown in.
    track : bool
        Carry mode names along the stack (a sweep) by :func:`track_modes` instead of naming each
        model's modes on its own.
    reference : int
        With ``track``: the model whose own identification gives the names.
    n_alpha : float or array_like (N,), optional
        Airframe load factor per angle of attack [g/rad] for the CAP; default ``-V A[:, 1, 1] / g``
        of each matrix. Give the open-loop airframe's value when ``A`` holds closed loops (as
        :func:`fbwhq.design.design` does), so that feedback of ``w`` does not change the CAP's n/alpha.

    Returns
    -------
    GradeManyResult
        Same levels and (to round-off) mode parameters as ``fbwhq.grading.grade`` per model.
    """
    if not isinstance(A, np.ndarray) and (hasattr(A, "condition") or (
            isinstance(A, (list, tuple)) and A and hasattr(A[0], "condition"))):
        A, speed, aircraft_class, category, n_alpha = _from_models(A, speed, aircraft_class, category, n_alpha)
    aircraft_class = "III" if aircraft_class is None else aircraft_class
    category = "B" if category is None else category
    A = np.asarray(A, dtype=float)
    if A.ndim == 2:
        A = A[None]
    if A.ndim != 3 or A.shape[1:] != (_NSTATE, _NSTATE):
        raise ValueError(f"A has shape {A.shape}; expected (N, 8, 8) in canonical state order "
                         f"{', '.join(CANONICAL_STATES)}")
    N = A.shape[0]
    if speed is not None and np.ndim(speed) == 0 and not math.isnan(float(speed)) and not (
            math.isfinite(float(speed)) and float(speed) > 0):
        raise FbwhqError(f"speed = {float(speed)!r}: expected a positive finite true airspeed [m/s] (or None)")
    spd = np.full(N, np.nan) if speed is None else np.broadcast_to(np.asarray(speed, dtype=float), (N,)).copy()
    spec_obj = _load(spec)
    check_class_category(aircraft_class, category)
    for name in GRADED:  # validate class II up front, as grade_mode does
        select_criteria(spec_obj, name, aircraft_class, category)
    # batch isolation: a bad row is marked not graded (with its reason); the rest are graded
    A, spd, reasons = _screen_rows(A, spd)

    finite = np.ones(N, bool)  # after the screen: its stand-ins replaced every non-finite row
    w = q = phi_beta = idx = None  # the whole-stack arrays, made (by _empty_rows) where rows are filled in
    bad = np.zeros(N, bool)
    ambiguous = np.zeros(N, bool)
    fast = np.zeros(N, bool)
    amp_bound = np.full(N, np.inf)  # max_i sum_k |q_ik| per row (see _amplified); inf = not known
    todo = finite.copy()
    if structure and N:
        # symmetric flight: the longitudinal and lateral blocks decouple (exactly, or to a shift below
        # COUPLING_SHIFT): name and grade from the two 4x4 blocks, no 8x8 eigenvectors
        with np.errstate(all="ignore"):
            cand, n12, n21 = _coupling_candidates(A)
        cand &= finite
        if cand.any():
            rws, wf, idxf, qf, ratio, ambf, bndf = _in_chunks(_block_rows, N, A, cand, n12, n21)
            if len(rws) == N:  # the whole stack (no copies)
                w, q, ambiguous, idx = wf, qf, ambf, {k: v.astype(np.intp, copy=False) for k, v in idxf.items()}
                phi_beta = ratio * spd[:, None]
                amp_bound = bndf
            else:
                w, q, phi_beta, idx = _empty_rows(N)
                w[rws], q[rws], ambiguous[rws], amp_bound[rws] = wf, qf, ambf, bndf
                for name in MODE_NAMES:
                    idx[name][rws] = idxf[name]
                phi_beta[rws] = ratio * spd[rws, None]
            fast[rws] = True
            todo[rws] = False
    ex = np.flatnonzero(todo)
    if N and len(ex) == N:  # the 8x8 path on the whole stack (no copies)
        w, R = np.linalg.eig(A)
        w, R = np.asarray(w, dtype=complex), np.asarray(R, dtype=complex)
        idx, q, bad, ambiguous, amp_bound = _in_chunks(_identify, N, w, R, A)
        phi_beta = _phi_beta_all(R, spd)
    elif len(ex):  # the 8x8 path: eigenvectors of the whole matrix
        if w is None:
            w, q, phi_beta, idx = _empty_rows(N)
        we, R = np.linalg.eig(A[ex])
        we, R = np.asarray(we, dtype=complex), np.asarray(R, dtype=complex)
        idxe, qe, bade, ambe, bnde = _in_chunks(_identify, len(ex), we, R, A[ex])
        w[ex], q[ex], bad[ex], ambiguous[ex], amp_bound[ex] = we, qe, bade, ambe, bnde
        for name in MODE_NAMES:
            idx[name][ex] = idxe[name]
        phi_beta[ex] = _phi_beta_all(R, spd[ex])
    if w is None:  # no rows (N = 0)
        w, q, phi_beta, idx = _empty_rows(N)
    # a mode cut out of a defective / repeated cluster: the single-model path decides (and says why)
    bad |= _amplified(q, idx, amp_bound)
    row_reasons = {int(n): "A has non-finite entries (NaN or inf): not graded" for n in np.flatnonzero(~finite)}
    n_alpha = (-spd * A[:, _W, _W] / G0 if n_alpha is None
               else np.broadcast_to(np.asarray(n_alpha, dtype=float), (A.shape[0],)).copy())
    modes = _modes_from_indices(w, idx)
    modes["phugoid"]["ambiguous"] = ambiguous.copy()
    modes["short_period"]["ambiguous"] = ambiguous.copy()
    levels = _grade(modes, n_alpha, _dr_phi_beta(phi_beta, idx), spec_obj, aircraft_class, category)

    fb = np.flatnonzero(bad)
    fb_part, unidentified = {}, {}
    for n in fb:  # near-defective or ambiguous models: the single-model path, so results stay identical
        if int(n) in reasons:
            continue
        try:
            ix, single, lv = _single(A[n], spd[n], spec_obj, aircraft_class, category, w[n])
        except (ValueError, ArithmeticError, IndexError, np.linalg.LinAlgError) as err:
            reasons[int(n)] = f"mode identification failed ({type(err).__name__}: {str(err)[:120]}); not graded"
            continue
        for name in MODE_NAMES:
            d, k = modes[name], _SIZES[name]
            m = single.get(name)
            idx[name][n] = -1
            d["present"][n] = m is not None
            d["oscillatory"][n] = bool(m.oscillatory) if m is not None else False
            if "ambiguous" in d:
                d["ambiguous"][n] = bool(getattr(m, "ambiguous", False)) if m is not None else False
            d["eigenvalues"][n] = np.nan
            for p in _PARAMS:
                d[p][n] = np.nan
            if m is None:
                continue
            idx[name][n, :len(ix[name])] = ix[name][:k]
            d["eigenvalues"][n, :len(m.eigenvalues)] = m.eigenvalues[:k]
            fb_part.setdefault(int(n), {})[name] = np.array([m.participation[s] for s in CANONICAL_STATES])
            for p in _PARAMS:
                v = getattr(m, p)
                d[p][n] = np.nan if v is None else v
        for name in GRADED:
            levels[name][n] = lv.get(name, LEVEL_NOT_GRADED)
        if getattr(single, "unidentified", None):
            unidentified[int(n)] = dict(single.unidentified)

    res = GradeManyResult(modes=modes, levels=levels, eigenvalues=w, indices=idx, fallback=bad,
                          n_alpha=n_alpha, phi_beta=phi_beta, spec=spec_obj.id, aircraft_class=aircraft_class,
                          category=category, fast=fast, row_reasons=row_reasons, _spec_obj=spec_obj,
                          _speed=spd, _q=q, _fb_part=fb_part, invalid=np.zeros(N, bool), invalid_reasons=reasons,
                          unidentified=unidentified)
    if reasons:  # a screened row was graded through its stand-in: it took no path of its own
        res.fast[list(reasons)] = False
    res = _mask_invalid(res)
    return track_modes(res, reference=reference) if track else res


_MAX_ARRAY_ENTRY = 1e150


def _screen_rows(A: np.ndarray, spd: np.ndarray):
    """Rows that cannot be graded (non-finite or huge entries, a speed that is neither unknown
    (NaN) nor positive and finite): ``(A, speed, {row: reason})`` with those rows replaced by a
    harmless stand-in (a valid row, else a diagonal matrix) so the batched arithmetic runs; the
    stand-in's results are masked by :func:`_mask_invalid`. Entries up to +-1e150 are graded
    (a change of units D A D^-1 makes large ones; their squares still fit a float)."""
    reasons: dict[int, str] = {}
    flat = A.reshape(len(A), _NSTATE * _NSTATE)
    with np.errstate(invalid="ignore"):
        amax = np.maximum(flat.max(axis=1, initial=-np.inf), -flat.min(axis=1, initial=np.inf))  # NaN stays NaN
    finite = np.isfinite(amax)
    for i in np.flatnonzero(~finite):
        reasons[int(i)] = "A holds non-finite entries (NaN or inf); expected finite numbers; not graded"
    big = finite & (amax > _MAX_ARRAY_ENTRY)
    for i in np.flatnonzero(big):
        reasons[int(i)] = f"A has an entry beyond +-{_MAX_ARRAY_ENTRY:g}; not graded"
    bad_speed = ~np.isnan(spd) & ~(np.isfinite(spd) & (spd > 0))
    for i in np.flatnonzero(bad_speed):
        reasons.setdefault(int(i), f"speed = {float(spd[i])!r}: expected a positive finite true airspeed [m/s]; not graded")
    if not reasons:
        return A, spd, reasons
    bad = np.zeros(len(A), bool)
    bad[list(reasons)] = True
    A, spd = A.copy(), spd.copy()
    good = np.flatnonzero(~bad)
    A[bad] = A[good[0]] if len(good) else np.diag(-np.arange(1.0, _NSTATE + 1.0))
    spd[bad] = np.nan
    return A, spd, reasons


def _mask_invalid(res: "GradeManyResult") -> "GradeManyResult":
    """Rows of ``res.invalid_reasons``: not graded, no modes, NaN roots and parameters."""
    if not res.invalid_reasons:
        return res
    rows = np.array(sorted(res.invalid_reasons), dtype=int)
    inv = np.zeros(len(res), bool)
    inv[rows] = True
    for name, d in res.modes.items():
        for k, v in d.items():
            if k == "present" or k == "oscillatory" or k == "ambiguous":
                v[rows] = False
            elif np.issubdtype(np.asarray(v).dtype, np.inexact):
                v[rows] = np.nan
    for name, lv in res.levels.items():
        lv[rows] = LEVEL_NOT_GRADED
    for name, ix in res.indices.items():
        ix[rows] = -1
    w = res.eigenvalues.copy()
    w[rows] = np.nan
    fb = res.fallback.copy()
    fb[rows] = False
    na = np.array(res.n_alpha, dtype=float, copy=True)
    na[rows] = np.nan
    pb = np.array(res.phi_beta, dtype=float, copy=True)
    pb[rows] = np.nan
    coalesced = {k: np.where(inv, False, v) for k, v in res.coalesced.items()}
    return replace(res, eigenvalues=w, fallback=fb, n_alpha=na, phi_beta=pb, invalid=inv, coalesced=coalesced)


# --------------------------------------------------------------------------- tracking


def _match(x, y, lsa):
    """y reordered to match x one-to-one at least total distance."""
    r, c = lsa(np.abs(x[:, None] - y[None, :]))
    out = np.empty_like(x)
    out[r] = y[c]
    return out


def track_modes(result: GradeManyResult, *, reference: int = 0, predict: bool = True) -> GradeManyResult:
    """Carry mode names along a stack of models that vary with a parameter (a sweep).

    Rule: the names are those the reference model (``reference``, default the first) gets from
    its own identification. From there, towards each end of the stack in turn, the 8 roots of
    each model are matched to the roots of its neighbour by the assignment minimising the sum of
    ``|lambda_prev - lambda_next|`` (``scipy.optimize.linear_sum_assignment``); each root takes
    the name of the root it is matched to. So a mode keeps its roots through a split into two
    real roots (or a merge back), through a change of stability, and wherever a participation
    based identification would rename it. Mode parameters and levels are then computed from the
    tracked roots by the batched grader. Where a name ends up holding roots that are neither a
    conjugate pair nor real (two modes' roots merged into a new oscillation), ``coalesced[name]``
    is True and the parameters follow :func:`fbwhq.core.modes.mode_parameters` on those roots.
    """
    from scipy.optimize import linear_sum_assignment

    w = result.eigenvalues
    N, n = w.shape
    ref = int(reference) % N
    inv = result.invalid if result.invalid is not None else np.zeros(N, bool)
    if inv[ref]:
        raise FbwhqError(f"model {ref}: not graded ({result.invalid_reasons.get(ref, 'invalid')}); "
                         "cannot track from it: give another reference")
    if inv.any():  # a row not graded carries its nearest graded neighbour's roots through the matching
        w = w.copy()
        valid = np.flatnonzero(~inv)
        for i in np.flatnonzero(inv):
            w[i] = w[valid[np.argmin(np.abs(valid - i))]]
    label = np.full((N, n), -1, dtype=int)
    code = {name: j for j, name in enumerate(MODE_NAMES)}
    for name, ix in result.indices.items():
        for i in ix[ref]:
            if i >= 0:
                label[ref, i] = code[name]
    if np.any(label[ref] < 0):
        raise FbwhqError(f"model {ref}: its roots are not all named; cannot track from it (give another reference)")
    for step in (1, -1):
        k = ref
        while 0 <= k + step < N:
            prev, nxt = w[k], w[k + step]
            pred = prev
            if 0 <= k - step < N and predict:
                # each root's own previous position, via the labels: linear extrapolation
                before = np.empty_like(prev)
                for j in range(len(MODE_NAMES)):
                    here, there = label[k] == j, label[k - step] == j
                    if here.any():
                        before[here] = _match(prev[here], w[k - step][there], linear_sum_assignment)
                pred = 2 * prev - before
            r, c = linear_sum_assignment(np.abs(pred[:, None] - nxt[None, :]))
            label[k + step, c] = label[k, r]
            k += step
    present_names = [nm for nm in MODE_NAMES if np.any(label[ref] == code[nm])]
    idx = {}
    for name in MODE_NAMES:
        k = _SIZES[name]
        if name in present_names:
            order = np.argsort(label != code[name], axis=1, kind="stable")[:, :k]
            idx[name] = order
        else:
            idx[name] = np.full((N, k), -1, dtype=int)
    idx = _sorted_indices(w, idx)
    coalesced = {}
    for name, ix in idx.items():
        z = np.take_along_axis(w, np.maximum(ix, 0), axis=1)
        if ix.shape[1] == 2:
            pair = (z[:, 0] == np.conj(z[:, 1])) & (z[:, 0].imag != 0)
            reals = (z.imag == 0).all(axis=1)
            coalesced[name] = (ix[:, 0] >= 0) & ~(pair | reals)
        else:
            coalesced[name] = (ix[:, 0] >= 0) & (z[:, 0].imag != 0)
    modes = _modes_from_indices(w, idx)
    spec_obj = result._spec_obj or _load(result.spec)
    levels = _grade(modes, result.n_alpha, _dr_phi_beta(result.phi_beta, idx), spec_obj,
                    result.aircraft_class, result.category)
    out = replace(result, modes=modes, levels=levels, indices=idx, tracked=True, coalesced=coalesced)
    return _mask_invalid(out)


def __getattr__(name):
    """``fbwhq.batch.sweep`` / ``grade_sweep`` still work: they live in :mod:`fbwhq.executors`
    (imported by name here, so that the static import graph has no batch <-> executors cycle)."""
    if name in ("sweep", "grade_sweep"):
        import importlib

        return getattr(importlib.import_module(".executors", __package__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

