"""Eigen-analysis and mode identification of linear aircraft models (pure numpy/scipy).

Conventions (Campos & Marques 2021, Eqs. 18-24 and Table 8; the usual ones of Etkin & Reid):

* an oscillatory mode is a conjugate pair ``lambda = sigma +/- i Omega``: natural frequency
  ``omega_n = |lambda|``, damping ratio ``zeta = -sigma / omega_n`` (the seed's amplification ratio
  is ``xi = -zeta``), damped frequency ``Omega``, period ``2 pi / Omega``;
* a mode split into two real roots ``lambda_1 <= lambda_2`` keeps ``omega_n = sqrt(lambda_1
  lambda_2)`` and ``zeta = -(lambda_1 + lambda_2) / (2 omega_n)`` where ``lambda_1 lambda_2 > 0``
  (the seed's Eq. 20), otherwise both are undefined;
* the time constant is signed, ``tau = -1 / sigma`` of the governing root (the one with the
  largest real part): positive for a convergence, negative for a divergence. The time to half
  amplitude ``ln 2 / (-sigma)`` is given when every root of the mode decays, the time to double
  amplitude ``ln 2 / sigma`` when one grows.

Mode identification uses the spectral projector of each candidate group of eigenvalues. Its diagonal
holds the group participation factors of the states: invariant to the units (any diagonal scaling) of
the states, summing to the number of eigenvalues in the group. Modes are named from which states take
part, never from the order of the eigenvalues. The diagonal is taken from the left and right
eigenvectors of one ``scipy.linalg.eig`` where every root of the group is well conditioned (condition
number up to :data:`EIGENVECTOR_KAPPA_LIMIT`, no cluster of coincident roots), and from an ordered
Schur form and a Sylvester equation otherwise (stable even for repeated or defective roots); see
:class:`Participation`. Both give the same names (tests/test_naming_perf.py).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import scipy.linalg

__all__ = [
    "LONGITUDINAL_MODES",
    "LATERAL_MODES",
    "spectral_projector",
    "group_participation",
    "identify_modes",
    "name_modes",
    "mode_parameters",
    "mode_parameters_array",
    "eigenvalue_condition_numbers",
    "identify",
    "undetermined_modes",
    "group_amplification",
    "max_group_amplification",
    "AMPLIFICATION_LIMIT",
    "EIGENVECTOR_KAPPA_LIMIT",
    "Participation",
]

from .constants import LATERAL_MODES, LN2, LONGITUDINAL_MODES  # noqa: E402  (re-exported)
#: Below this difference of speed participation the phugoid/short-period split is ambiguous [-].
AMBIGUOUS_SHARE = 0.15
#: A mode whose group participation amplification ``sum_k |diag P_G|_k / |G|`` exceeds this is not
#: identified (:func:`undetermined_modes`) [-]. The amplification is 1 for a normal matrix and is
#: invariant under a change of units of the states; it is a lower bound of the eigenvalue condition
#: number of the group (Cauchy-Schwarz on ``l_ik r_ki / l_i^H r_i``), and the factor by which the
#: group's diagonal entries cancel: above 1e4, four digits are lost and the participation that
#: names the mode is decided by cancellation, not by which states take part. Measured: at most 1.27
#: over the 37 bundled models (the B747's roll root), at most 10.6 over 29 600 random aircraft (each
#: non-zero entry of a bundled A times exp(sigma N(0,1)), sigma 0.01-0.8); at least 3.7e5 over 180
#: 4x4 Jordan blocks (root -3 ... 0.5) in random orthogonal bases (round-off spreads the roots by
#: about eps^(1/4)), about 1/sqrt(eps) = 7e7 for a defective double root split between two modes.
AMPLIFICATION_LIMIT = 1e4


def _cluster_tol(eigs: np.ndarray) -> float:
    scale = max(float(np.max(np.abs(eigs))) if eigs.size else 1.0, 1e-12)
    return 1e-7 * scale


def _atoms(eigs: np.ndarray, tol: float | None = None) -> list[list[int]]:
    """Group eigenvalue indices into atoms: conjugate pairs, and clusters of coincident roots.

    An atom is never split between modes: a complex root goes with its conjugate, and roots equal
    to within round-off (a repeated or defective eigenvalue) have no separate invariant subspaces.
    ``tol``: :func:`_cluster_tol` of ``eigs`` when the caller has it (the same number).
    """
    if tol is None:
        tol = _cluster_tol(eigs)
    n = len(eigs)
    # the pairs (i < j) that join: coincident within max(tol, 1e-4 sqrt(|lambda_i| tol)), or conjugate within tol
    # (all pairs at once; the groups are the connected components, whatever the order of the unions; the same
    # comparisons on the same numbers as _atoms_reference, the upper triangle read in Python)
    z = np.asarray(eigs, dtype=complex)
    lim = np.maximum(tol, 1e-4 * np.abs(z) ** 0.5 * tol ** 0.5)[:, None]
    d = z[:, None] - z[None, :]
    join = np.abs(d) <= lim
    cplx = np.abs(z.imag) > tol
    if cplx.any():
        join |= cplx[:, None] & (np.abs(z[:, None] - z.conj()[None, :]) <= tol)
    ii, jj = np.nonzero(join)
    return _union_groups(n, [(i, j) for i, j in zip(ii.tolist(), jj.tolist()) if i < j])


def _union_groups(n: int, pairs) -> list[list[int]]:
    """The connected components of ``range(n)`` joined by ``pairs``, each in increasing order, sorted by their
    first index (what :func:`_atoms` returns)."""
    if not pairs:
        return [[i] for i in range(n)]
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in pairs:
        parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return sorted(groups.values(), key=lambda g: g[0])


def _atoms_many(W: np.ndarray):
    """``([_cluster_tol(w)], [_atoms(w, tol)])`` of the rows ``w`` of ``W`` (K, n), complex and finite: the same
    comparisons on the same numbers (elementwise over the stack; the tolerance's ``tol ** 0.5`` in Python as
    :func:`_atoms` forms it)."""
    W = np.asarray(W)
    K, n = W.shape
    aw = np.abs(W)
    tols = [1e-7 * max(float(m), 1e-12) for m in (aw.max(axis=1).tolist() if n else [1.0] * K)]
    if not n:
        return tols, [[] for _ in range(K)]
    tol = np.array(tols)
    t5 = np.array([t ** 0.5 for t in tols])
    lim = np.maximum(tol[:, None], 1e-4 * aw ** 0.5 * t5[:, None])[:, :, None]
    join = np.abs(W[:, :, None] - W[:, None, :]) <= lim
    cplx = np.abs(W.imag) > tol[:, None]
    join |= cplx[:, :, None] & (np.abs(W[:, :, None] - W.conj()[:, None, :]) <= tol[:, None, None])
    kk, ii, jj = np.nonzero(join & ~np.tri(n, dtype=bool)[None])
    pairs: list[list] = [[] for _ in range(K)]
    for k, i, j in zip(kk.tolist(), ii.tolist(), jj.tolist()):
        pairs[k].append((i, j))
    return tols, [_union_groups(n, p) for p in pairs]


def _atoms_reference(eigs: np.ndarray) -> list[list[int]]:
    """:func:`_atoms` as written in session 4 (kept for the tests: the same atoms).

    An atom is never split between modes: a complex root goes with its conjugate, and roots equal
    to within round-off (a repeated or defective eigenvalue) have no separate invariant subspaces.
    """
    tol = _cluster_tol(eigs)
    n = len(eigs)
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    # the pairs (i < j) that join: coincident within max(tol, 1e-4 sqrt(|lambda_i| tol)), or conjugate within tol
    # (all pairs at once; the groups are the connected components, whatever the order of the unions)
    z = np.asarray(eigs, dtype=complex)
    lim = np.maximum(tol, 1e-4 * np.abs(z) ** 0.5 * tol ** 0.5)[:, None]
    close = np.abs(z[:, None] - z[None, :]) <= lim
    conj = (np.abs(z.imag) > tol)[:, None] & (np.abs(z[:, None] - z.conj()[None, :]) <= tol)
    for i, j in zip(*np.nonzero(np.triu(close | conj, 1))):
        parent[find(int(i))] = find(int(j))
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return sorted(groups.values(), key=lambda g: min(g))


def _split_clusters(eigs: np.ndarray, atoms: list[list[int]]) -> list[list[int]]:
    """Atoms with every cluster of coincident roots split into its conjugate pairs and real roots."""
    tol = _cluster_tol(eigs)
    out = []
    for a in atoms:
        if len(a) <= 2:
            out.append(a)
            continue
        left = list(a)
        while left:
            i = left.pop(0)
            if abs(eigs[i].imag) > tol:
                j = min(left, key=lambda k: abs(eigs[k] - np.conj(eigs[i])), default=None)
                if j is not None and abs(eigs[j] - np.conj(eigs[i])) <= 1e3 * tol:
                    left.remove(j)
                    out.append(sorted([i, j]))
                    continue
            out.append([i])
    return sorted(out, key=lambda g: min(g))


def spectral_projector(A: np.ndarray, eigs: np.ndarray, group, *, _python_order: bool = True) -> np.ndarray:
    """Spectral projector of ``A`` onto the invariant subspace of the eigenvalues ``eigs[group]``.

    Computed from an ordered complex Schur form ``A = Q T Q^H`` and the Sylvester equation
    ``T11 X - X T22 = T12``: ``P = Q [[I, X], [0, 0]] Q^H``. Well defined for repeated or defective
    roots inside the group, provided the group is separated from the other eigenvalues.

    Parameters
    ----------
    A : ndarray (n, n)
        State matrix [1/s].
    eigs : ndarray (n,)
        Its eigenvalues [1/s].
    group : sequence of int
        Indices into ``eigs`` of the group.

    Returns
    -------
    P : ndarray (n, n), complex
    """
    A = np.asarray(A, dtype=float)
    group = list(group)
    sel = eigs[group]
    rest = np.delete(eigs, group)
    n, k = A.shape[0], len(group)
    if k == n:
        return np.eye(n, dtype=complex)

    if _python_order and np.all(np.isfinite(sel)) and np.all(np.isfinite(rest)):
        # the ordering test on Python complex: LAPACK calls it once per root, through Python (about 0.1 ms less
        # per projector than numpy on these sizes; the same selection, so the same Schur form bit for bit)
        sel_l, rest_l = sel.tolist(), rest.tolist()

        def chosen(z):
            z = complex(z)
            d_in = min(abs(x - z) for x in sel_l)
            d_out = min(abs(x - z) for x in rest_l) if rest_l else math.inf
            return d_in < d_out
    else:  # NaN ordering as numpy's min
        def chosen(z):
            d_in = np.min(np.abs(sel - z))
            d_out = np.min(np.abs(rest - z)) if rest.size else np.inf
            return d_in < d_out

    T, Q, sdim = scipy.linalg.schur(A.astype(complex), output="complex", sort=chosen)
    if sdim != k:  # ambiguous ordering (coincident roots across groups): fall back to eigenvectors
        w, R = np.linalg.eig(A)
        L = np.linalg.pinv(R)
        idx = [int(np.argmin(np.abs(w - z))) for z in sel]
        return R[:, idx] @ L[idx, :]
    T11, T12, T22 = T[:k, :k], T[:k, k:], T[k:, k:]
    X = scipy.linalg.solve_sylvester(T11, -T22, T12)
    M = np.zeros((n, n), dtype=complex)
    M[:k, :k] = np.eye(k)
    M[:k, k:] = X
    return Q @ M @ Q.conj().T


def _spectral_projector_reference(A: np.ndarray, eigs: np.ndarray, group) -> np.ndarray:
    """:func:`spectral_projector` with its Schur ordering test on numpy arrays (the earlier code; tests and
    benchmarks compare the two bit for bit)."""
    return spectral_projector(A, eigs, group, _python_order=False)


#: Largest eigenvalue condition number ``||l|| ||r|| / |l^H r|`` of every root of a group for which the
#: group's participation is taken from the eigenvectors (:class:`Participation`) [-]. Above it (coalescing
#: roots, Jordan blocks) and for clusters of coincident roots the Schur/Sylvester projector is used: the
#: eigenvector form's error grows like ``kappa * eps`` (1e4 * 2.2e-16 = 2.2e-12 here); the projector's does
#: not depend on the conditioning of the single roots. The same limit as the structured SQP's namer.
EIGENVECTOR_KAPPA_LIMIT = 1e4


class Participation:
    """Diagonals of the spectral projectors of groups of roots of one matrix, cached per group.

    ``raw(group)`` = ``|Re diag P_G|`` (unnormalised; its sum over the states divided by ``|G|`` is the
    group amplification of :data:`AMPLIFICATION_LIMIT`). By default from one LAPACK
    ``scipy.linalg.eig(A, left=True, right=True)``: ``diag P_G = sum_{i in G} r_i * conj(l_i) / (l_i^H r_i)``
    for a group whose roots all have a condition number up to :data:`EIGENVECTOR_KAPPA_LIMIT`, and the
    Schur/Sylvester projector (:func:`spectral_projector`) otherwise. ``eig``: a ``(w, vl, vr)`` the caller
    already has (indices are then into that ``w``). ``schur=True``: the reference path, eigenvalues from
    ``numpy.linalg.eigvals`` and every group by the Schur projector.

    ``w`` is real when every root is real (as ``numpy.linalg.eigvals`` returns it). :meth:`schur_for` marks
    roots (those of clusters of coincident roots) whose groups always take the Schur projector: there the
    split of a cluster's participation between tied states is decided by round-off, and the projector
    decides it as the reference does.

    ``projectors``: a dict ``{group tuple: spectral_projector(A, w, group)}`` of this matrix and eigenvalues that the
    caller keeps (the structured SQP's invariant-subspace restrictions of one evaluation), read and filled by the
    Schur projectors here: a projector either computes is not computed again (the same call, so the same numbers).
    """

    __slots__ = ("A", "w", "_diag", "_kap", "_ok", "_cache", "_proj")

    def __init__(self, A: np.ndarray, *, eig=None, schur: bool = False, projectors: dict | None = None):
        self.A = A = np.asarray(A, dtype=float)
        self._cache: dict[tuple, np.ndarray] = {}
        self._proj = projectors
        self._diag = None
        if schur and eig is None:
            self.w = np.linalg.eigvals(A)
            return
        if eig is None:
            w, vl, vr = scipy.linalg.eig(A, left=True, right=True)
            if np.all(w.imag == 0):
                w = w.real
        else:
            w, vl, vr = np.asarray(eig[0]), np.asarray(eig[1]), np.asarray(eig[2])
        self.w = w
        if schur:
            return
        vlc = vl.conj()
        den = np.add.reduce(vlc * vr, axis=0)
        with np.errstate(all="ignore"):
            # (np.linalg.norm(v, axis=0) written out: what it computes for a complex array and one axis)
            nl = np.sqrt(np.add.reduce((vlc * vl).real, axis=0))
            nr = np.sqrt(np.add.reduce((vr.conj() * vr).real, axis=0))
            self._kap = nl * nr / np.maximum(np.abs(den), 1e-300)
            self._diag = vr * vlc / den  # column i: diag of r_i l_i^H / (l_i^H r_i)
        self._ok = self._kap <= EIGENVECTOR_KAPPA_LIMIT  # False for NaN

    @classmethod
    def many(cls, As, eigs) -> list:
        """``[Participation(A, eig=e) for A, e in zip(As, eigs)]`` for matrices of one size and eigenvector triples
        ``(w, vl, vr)`` of one dtype each: the condition numbers and eigenvector diagonals of all of them from the
        same elementwise operations and reductions along the same axis on the stacks (the same numbers)."""
        W = np.array([e[0] for e in eigs])
        VL = np.array([e[1] for e in eigs])
        VR = np.array([e[2] for e in eigs])
        vlc = VL.conj()
        den = np.add.reduce(vlc * VR, axis=1)
        with np.errstate(all="ignore"):
            nl = np.sqrt(np.add.reduce((vlc * VL).real, axis=1))
            nr = np.sqrt(np.add.reduce((VR.conj() * VR).real, axis=1))
            kap = nl * nr / np.maximum(np.abs(den), 1e-300)
            diag = VR * vlc / den[:, None, :]
        ok = kap <= EIGENVECTOR_KAPPA_LIMIT
        out = []
        for k, A in enumerate(As):
            p = cls.__new__(cls)
            p.A = np.asarray(A, dtype=float)
            p._cache = {}
            p._proj = None
            p.w = W[k]
            p._kap, p._diag, p._ok = kap[k], diag[k], ok[k]
            out.append(p)
        return out

    def schur_for(self, indices) -> None:
        """Every group holding one of ``indices`` takes the Schur/Sylvester projector."""
        if self._diag is not None:
            idx = list(indices)
            if idx:
                self._kap = self._kap.copy()
                self._kap[idx] = np.inf
                self._ok = self._kap <= EIGENVECTOR_KAPPA_LIMIT

    def raw(self, group) -> np.ndarray:
        key = tuple(sorted(group))
        d = self._cache.get(key)
        if d is None:
            idx = list(key)
            if self._diag is not None and self._ok[idx].all():
                d = np.abs(self._diag[:, idx[0]].real) if len(idx) == 1 else np.abs(self._diag[:, idx].sum(axis=1).real)
            else:
                d = np.abs(np.diag(self._projector(key)).real)
            self._cache[key] = d
        return d

    def _projector(self, key: tuple) -> np.ndarray:
        """``spectral_projector(self.A, self.w, key)``, through the caller's ``projectors`` dict where there is one."""
        memo = self._proj
        if memo is None:
            return spectral_projector(self.A, self.w, key)
        P = memo.get(key)
        if P is None:
            P = memo[key] = spectral_projector(self.A, self.w, key)
        return P

    def shares(self, groups) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`raw` of several groups at once, normalised: ``(S, t)`` with ``S[g] = raw / t[g]`` (``raw`` where
        ``t[g]`` is 0) and ``t[g] = raw.sum()``, row by row the numbers of ``d = raw(group); d / d.sum()``.

        The groups of one or two roots that take the eigenvector form are computed together (the same additions
        of the same two columns' real parts, the same row sums: a C-ordered row of ``S`` is summed as the 1-D
        ``raw``); the others one by one by :meth:`raw`. Each group's ``raw`` is cached as :meth:`raw` caches it.
        """
        keys = [tuple(sorted(g)) for g in groups]
        n = self.A.shape[0]
        D = np.empty((len(keys), n))
        if self._diag is not None:
            ok = self._ok.tolist()
            one = [j for j, k in enumerate(keys) if len(k) == 1 and ok[k[0]]]
            two = [j for j, k in enumerate(keys) if len(k) == 2 and ok[k[0]] and ok[k[1]]]
        else:
            one, two = [], []
        rest = sorted(set(range(len(keys))) - set(one) - set(two))
        if one or two:
            R = self._diag.real.T   # row i: Re diag of r_i l_i^H / (l_i^H r_i)
            if one:
                D[one] = np.abs(R[[keys[j][0] for j in one]])
            if two:
                D[two] = np.abs(R[[keys[j][0] for j in two]] + R[[keys[j][1] for j in two]])
            for j in one + two:
                self._cache.setdefault(keys[j], D[j])
        for j in rest:
            D[j] = self.raw(keys[j])
        t = D.sum(axis=1)
        pos = t > 0
        if pos.all():
            return D / t[:, None], t
        S = D.copy()
        S[pos] = D[pos] / t[pos, None]
        return S, t


def group_participation(A: np.ndarray, eigs: np.ndarray, group) -> np.ndarray:
    """Share of each state in a group of modes: ``|diag P|`` normalised to sum to one [-].

    Invariant under any diagonal scaling of the states (a change of units).
    """
    d = np.abs(np.diag(spectral_projector(A, eigs, group)).real)
    s = d.sum()
    return d / s if s > 0 else d


def _subsets_of_size(atoms, members, size):
    """Unions of atoms (restricted to ``members``) holding exactly ``size`` eigenvalues."""
    ms = set(members)
    local = [a for a in atoms if ms.issuperset(a)]
    sizes = [len(a) for a in local]
    for r in range(1, len(local) + 1):
        if sum(sorted(sizes)[:r]) > size:  # every union of r atoms is already too large
            break
        for combo in itertools.combinations(range(len(local)), r):
            if sum(sizes[j] for j in combo) == size:
                yield sorted(i for j in combo for i in local[j])


def _pairs_of(atoms, members) -> list:
    """``list(_subsets_of_size(atoms, members, 2))`` written out: the atoms of two roots inside ``members``, then the
    unions of two one-root atoms inside it, in the order of the enumeration (tests/test_namer_speed.py)."""
    ms = set(members)
    local = [a for a in atoms if ms.issuperset(a)]
    singles = [a[0] for a in local if len(a) == 1]
    return [sorted(a) for a in local if len(a) == 2] + [sorted((i, j)) for i, j in itertools.combinations(singles, 2)]


def identify_modes(A: np.ndarray, states) -> dict[str, dict]:
    """Name the modes of a model from its eigenvectors (the determined modes of :func:`identify`).

    Parameters
    ----------
    A : ndarray (n, n)
        State matrix in canonical state order [1/s].
    states : sequence of str
        Canonical state names of the rows/columns of ``A`` (a longitudinal set ``u, w, q,
        theta``, a lateral set ``v, p, r, phi``, or both).

    Returns
    -------
    dict
        Mode name -> ``{"indices": [...], "eigenvalues": ndarray, "participation": {state:
        share}, "longitudinal_share": float}``. Names: ``phugoid``, ``short_period``,
        ``dutch_roll``, ``roll``, ``spiral``, or ``roll_spiral`` for a coupled roll-spiral
        oscillation (in place of ``roll`` and ``spiral``).

    Notes
    -----
    1. Eigenvalues are grouped into atoms (conjugate pairs; coincident roots).
    2. With both halves present, each atom's longitudinal share (sum of the participation of
       ``u, w, q, theta``) decides its half; the four most longitudinal eigenvalues form the
       longitudinal set.
    3. Longitudinal: of the ways to split the four roots into two pairs, the pair in which the
       speed ``u`` takes the largest part is the phugoid, the other the short period. So a short
       period or phugoid split into two real roots is still found, whatever the frequencies.
       Where the two pairs' speed participation differs by less than :data:`AMBIGUOUS_SHARE`
       (strong phugoid/short-period coupling, as in a statically unstable airframe), the short
       period is the pair nearest the roots of the short-period approximation (the ``w, q``
       sub-block) and both modes are flagged ``ambiguous``.
    4. Lateral: the pair in which the sideslip ``v`` takes the largest part is the Dutch roll.
       The other two are a coupled roll-spiral oscillation if complex; if real, the root in
       which the roll rate ``p`` takes the larger part is the roll mode, the other the spiral.
    5. A mode whose roots cannot be told apart from another mode's (a repeated or defective
       eigenvalue cluster split between modes, :func:`undetermined_modes`) is left out; the
       reasons are in the second result of :func:`identify`.
    """
    return identify(A, states)[0]


def identify(A: np.ndarray, states) -> tuple[dict[str, dict], dict[str, str]]:
    """:func:`identify_modes` and the modes it could not identify: ``(modes, {name: reason})``.

    A mode is *not identified* (left out of ``modes``, its reason given) when the assignment of
    roots to modes is not determined by the matrix (:func:`undetermined_modes`).
    """
    return _identify(A, states, schur=False)


def _identify_reference(A: np.ndarray, states, *, details: bool = True):
    """:func:`identify` with every participation from the Schur/Sylvester projector and the eigenvalues
    from ``numpy.linalg.eigvals`` (the reference path, kept for the tests and the benchmark)."""
    return _identify(A, states, schur=True, details=details)


def _root_order(w, idx) -> list:
    """The indices ``idx`` of a mode's roots into ``w`` in the order of ``Mode.eigenvalues`` (real part, then
    the positive imaginary part first)."""
    idx = list(idx)
    return [idx[k] for k in np.lexsort((-w[idx].imag, w[idx].real))]


def _identify(A, states, *, schur: bool, details: bool = True):
    A = np.asarray(A, dtype=float)
    states = list(states)
    pp = Participation(A, schur=schur)
    eigs = pp.w
    tol = _cluster_tol(eigs)   # (once: the same number wherever it is used below)
    atoms = _atoms(eigs, tol)
    long_idx = [i for i, s in enumerate(states) if s in ("u", "w", "q", "theta")]
    lat_idx = [i for i, s in enumerate(states) if s in ("v", "p", "r", "phi")]
    clusters = [a for a in atoms if len(a) > 2 or (len(a) == 2 and abs(eigs[a[0]].imag) <= tol)]
    pp.schur_for(i for c in clusters for i in c)
    share_cache: dict[tuple, np.ndarray] = {}
    raw = pp.raw

    def part(group):
        key = tuple(sorted(group))
        if key not in share_cache:
            d = raw(key)
            t = d.sum()
            share_cache[key] = d / t if t > 0 else d
        return share_cache[key]

    all_idx = list(range(len(eigs)))
    if long_idx and lat_idx:
        long_set = _most_longitudinal_of_sizes(atoms, [len(long_idx)], part, long_idx)  # (all_idx: every root)
        if long_set is None:
            # no union of atoms has the size of the longitudinal set (a cluster of coincident roots
            # straddles the two halves): split the clusters, keeping conjugate pairs together
            atoms = _split_clusters(eigs, atoms)
            share_cache.clear()
            long_set = _most_longitudinal_of_sizes(atoms, [len(long_idx)], part, long_idx)
        lat_set = [i for i in all_idx if i not in long_set]
    elif long_idx:
        long_set, lat_set = all_idx, []
    else:
        long_set, lat_set = [], all_idx

    s_of = {s: i for i, s in enumerate(states)}
    modes, ambiguous = name_modes(A, eigs, atoms, long_set, lat_set, part, s_of, tol=tol)
    halves = {"longitudinal": long_set, "lateral": lat_set}
    why = undetermined_modes(eigs, modes, clusters, lambda g: float(raw(g).sum()) / len(g), halves)

    out = {}
    for name, idx in modes.items():
        if name in why:
            continue
        idx = _root_order(eigs, idx)
        if not details:  # the roots only (the target check reads nothing else)
            out[name] = {"indices": idx, "eigenvalues": eigs[idx]}
            continue
        share = part(idx)
        out[name] = {
            "indices": idx,
            "eigenvalues": eigs[idx],
            "participation": {states[k]: float(share[k]) for k in range(len(states))},
            "longitudinal_share": float(share[long_idx].sum()) if long_idx else 0.0,
            "ambiguous": name in ("phugoid", "short_period") and bool(ambiguous),
        }
    return out, why


_HALF_MODES = {"longitudinal": ("phugoid", "short_period"),
               "lateral": ("dutch_roll", "roll", "spiral", "roll_spiral")}


def _roots_text(z) -> str:
    z = np.asarray(z, dtype=complex)
    return ", ".join(f"{x.real:.4g}{x.imag:+.3g}j" if abs(x.imag) > 0 else f"{x.real:.4g}" for x in z[:4]) + (
        f", ... ({len(z)} roots)" if len(z) > 4 else "")


def undetermined_modes(eigs, modes: dict, clusters, amplification, halves: dict) -> dict[str, str]:
    """Modes whose roots the matrix does not tell apart from another mode's: ``{name: reason}``.

    Rules (each with its stated tolerance):

    1. *Coincident roots split between modes*: a cluster of roots equal to within the atom
       tolerance (``1e-7 max(max |lambda|, 1e-12)``, :func:`_atoms`; a repeated or exactly defective
       eigenvalue, where no separate invariant subspaces exist) whose roots are named as two or
       more modes: every mode holding part of it.
    2. *A defective or nearly defective cluster*: a mode whose group participation amplification
       ``amplification(group) = sum_k |diag P_G|_k / |G|`` exceeds :data:`AMPLIFICATION_LIMIT`
       (its spectral projector is not determined by the matrix to working precision: round-off has
       split a defective eigenvalue, or the roots are so close that the participation is
       meaningless).
    3. *Roots left over*: a half (longitudinal or lateral) whose roots could not all be formed into
       its modes because they make one cluster of coincident roots: its missing modes.

    Parameters
    ----------
    eigs : ndarray
        The eigenvalues; ``modes`` name -> root indices; ``clusters`` the atoms of coincident roots
        (before any split); ``amplification`` group -> float; ``halves`` half name -> root indices.
    """
    eigs = np.asarray(eigs)
    why: dict[str, str] = {}
    owner = {i: k for k, idx in modes.items() for i in idx}
    for c in clusters:
        names = sorted({owner[i] for i in c if i in owner}, key=lambda k: list(modes).index(k))
        if len(names) > 1 or (names and any(i not in owner for i in c)):
            for k in names:
                others = [n for n in names if n != k] or ["no mode"]
                why.setdefault(k, (f"not identified: its roots coincide with those of {', '.join(others)} in a cluster "
                                   f"of {len(c)} equal roots ({_roots_text(eigs[c])}; within 1e-7 max(max|lambda|, 1e-12), "
                                   "a repeated or defective eigenvalue): the assignment of roots to modes is not "
                                   "determined"))
    for k, idx in modes.items():
        if k in why:
            continue
        a = amplification(idx)
        if not a <= AMPLIFICATION_LIMIT:
            why[k] = (f"not identified: its roots ({_roots_text(eigs[idx])}) are not separated from the other modes' "
                      f"(group participation amplification sum|diag P|/k = {a:.3g} > {AMPLIFICATION_LIMIT:g}: a defective "
                      "or nearly defective eigenvalue cluster): the assignment of roots to modes is not determined")
    for half, members in halves.items():
        left = [i for i in members if i not in owner]
        if not left or not any(set(left) & set(c) for c in clusters):
            continue
        for k in _HALF_MODES[half]:
            if k not in modes and not (k in ("roll", "spiral") and "roll_spiral" in modes) and not (
                    k == "roll_spiral" and "roll" in modes):
                why.setdefault(k, (f"not identified: the {half} roots {_roots_text(eigs[left])} form a cluster of "
                                   "coincident roots (within 1e-7 max(max|lambda|, 1e-12)) that cannot be split into "
                                   "modes"))
    if any(k in why for k in ("roll", "spiral")) and "roll_spiral" not in modes:
        why.setdefault("roll_spiral", why.get("roll") or why.get("spiral"))
    return {k: why[k] for k in list(_HALF_MODES["longitudinal"]) + list(_HALF_MODES["lateral"]) if k in why}


def group_amplification(A: np.ndarray, eigs: np.ndarray, group) -> float:
    """``sum_k |diag P_G|_k / |G|`` of the spectral projector of a group of roots [-]: 1 for a
    normal matrix, invariant to the units of the states, huge for a group cut out of a defective
    cluster (see :data:`AMPLIFICATION_LIMIT`)."""
    group = list(group)
    return float(np.abs(np.diag(spectral_projector(A, eigs, group)).real).sum()) / len(group)


def max_group_amplification(pf: np.ndarray, idx: dict) -> np.ndarray:
    """Largest :func:`group_amplification` over the modes of each of N models, from participation
    factors ``pf`` (N, roots, states) (``diag P_G = sum_{i in G} pf_i`` for distinct roots) and mode
    indices ``{name: (N, k)}`` (-1 where absent) (N,) [-]. Where every root's ``sum_k |pf_ik|`` is at
    most 10 that bound is returned instead (it is above the amplification of every group), so the
    result is exact wherever it could matter (above 10)."""
    with np.errstate(all="ignore"):
        # a bound first: sum_k |sum_{i in G} pf_ik| / |G| <= max_i sum_k |pf_ik| (triangle inequality); the
        # exact value only where the bound is not already below 1 + 1e-3 of it (rows near a defective cluster)
        bound = np.abs(pf).sum(axis=2).max(axis=1)
        out = np.where(np.isnan(bound), np.inf, bound)
        sel = np.flatnonzero(~(bound <= 10.0))
        if len(sel):
            rows = sel[:, None]
            exact = np.zeros(len(sel))
            for ix in idx.values():
                ixs = ix[sel]
                a = np.abs(pf[rows, np.maximum(ixs, 0), :].sum(axis=1).real).sum(axis=1) / ix.shape[1]
                exact = np.fmax(exact, np.where(ixs[:, 0] >= 0, a, 0.0))
            out[sel] = exact
    return out


def most_longitudinal(atoms, candidates, part, long_idx):
    """Of candidate root sets (unions of atoms), the one whose atoms take the largest summed
    participation of the longitudinal states; None when there is no candidate."""
    best, best_score = None, -np.inf
    atom_score: dict[int, float] = {}  # each atom's longitudinal participation, once (the same sums in the same order)
    atom_sets = [set(a) for a in atoms]
    for sub in candidates:
        s = set(sub)
        score = 0
        for j, a in enumerate(atoms):
            if atom_sets[j] <= s:
                if j not in atom_score:
                    atom_score[j] = part(a)[long_idx].sum()
                score = score + atom_score[j]
        if score > best_score:
            best, best_score = sub, score
    return best


def _most_longitudinal_of_sizes(atoms, sizes, part, long_idx):
    """``most_longitudinal(atoms, [sub for size in sizes for sub in _subsets_of_size(atoms, members, size)], part,
    long_idx)`` with ``members`` every root of ``atoms``, without building the subsets: the same unions of atoms in
    the same order, each scored as the sum of its atoms' longitudinal participation in atom order (the sums
    :func:`most_longitudinal` forms), the first best kept. Tested against that form (tests/test_namer_speed.py)."""
    na = len(atoms)
    sizes_a = [len(a) for a in atoms]
    srt = sorted(sizes_a)
    atom_score: dict[int, float] = {}
    best, best_score = None, -np.inf
    for size in sizes:
        for r in range(1, na + 1):
            if sum(srt[:r]) > size:  # every union of r atoms is already too large
                break
            for combo in itertools.combinations(range(na), r):
                if sum(map(sizes_a.__getitem__, combo)) != size:
                    continue
                score = 0
                for j in combo:
                    if j not in atom_score:
                        atom_score[j] = part(atoms[j])[long_idx].sum()
                    score = score + atom_score[j]
                if score > best_score:
                    best, best_score = combo, score
    return None if best is None else sorted(i for j in best for i in atoms[j])


def name_modes(A, eigs, atoms, long_set, lat_set, part, s_of, *, tol: float | None = None) -> tuple[dict, list]:
    """The naming rules of :func:`identify_modes` on given longitudinal and lateral root sets.

    Shared with the closed-loop namer (:mod:`fbwhq.core.naming`), where ``part`` gives the
    participation of the canonical states of a larger (augmented) matrix and the sets may be
    incomplete; then only the modes that can be formed are named.

    Parameters
    ----------
    A : ndarray
        The matrix (for the short-period approximation of the ambiguous case).
    eigs : ndarray
        Its eigenvalues; ``atoms`` their atoms; ``long_set``/``lat_set`` indices of each half.
    part : callable
        Group of indices -> participation vector over the states of ``A``.
    s_of : dict
        State name -> row of ``A``.

    Returns
    -------
    (modes, ambiguous)
        Mode name -> root indices; names of ambiguous splits. ``tol``: :func:`_cluster_tol` of ``eigs`` when the
        caller has it.
    """
    if tol is None:
        tol = _cluster_tol(eigs)
    modes: dict[str, list[int]] = {}
    ambiguous: list[str] = []
    if long_set:
        u = s_of["u"]
        pairs = _pairs_of(atoms, long_set)
        if pairs:
            mags = np.abs(eigs)
            if np.all(np.isfinite(mags)):  # the same largest magnitude of each pair, read from a list
                mags = mags.tolist()
                ranked = sorted(pairs, key=lambda g: (part(g)[u], -max([mags[i] for i in g])), reverse=True)
            else:
                ranked = sorted(pairs, key=lambda g: (part(g)[u], -np.max(np.abs(eigs[g]))), reverse=True)
            ph = ranked[0]
            rest = [i for i in long_set if i not in ph]
            if len(long_set) == 4 and part(ph)[u] - part(rest)[u] < AMBIGUOUS_SHARE:
                # phugoid and short period strongly coupled (e.g. a statically unstable airframe): the
                # participation does not tell them apart; the short period is the pair nearest the roots
                # of the short-period approximation (the w, q sub-block, speed held constant)
                wq = [s_of["w"], s_of["q"]]
                sp_approx = np.linalg.eigvals(np.asarray(A)[np.ix_(wq, wq)])

                def dist(sp):
                    z = eigs[sp]
                    return min(abs(z[0] - sp_approx[0]) + abs(z[1] - sp_approx[1]),
                               abs(z[0] - sp_approx[1]) + abs(z[1] - sp_approx[0]))

                sp = min(pairs, key=dist)
                ph = [i for i in long_set if i not in sp]
                ambiguous.append("phugoid/short_period")
            modes["phugoid"] = ph
            if len(long_set) == 4:
                modes["short_period"] = [i for i in long_set if i not in ph]
    if lat_set:
        v, p, phi = s_of["v"], s_of["p"], s_of["phi"]
        pairs = _pairs_of(atoms, lat_set)
        dr = max(pairs, key=lambda g: part(g)[v]) if pairs else []
        if dr:
            modes["dutch_roll"] = dr
        rest = [i for i in lat_set if i not in dr]
        if len(rest) == 2 and all(abs(eigs[i].imag) > tol for i in rest):
            modes["roll_spiral"] = rest
        elif len(rest) == 2 and any(set(a) == set(rest) for a in atoms):
            # a repeated (coincident) real root: no separate roll and spiral subspaces
            modes["roll_spiral"] = rest
        elif len(rest) == 2:
            roll = max(rest, key=lambda i: part([i])[p])
            modes["roll"] = [roll]
            modes["spiral"] = [i for i in rest if i != roll]
        elif len(rest) == 1:  # incomplete (augmented) structure: one lateral root left, named by its p share
            modes["roll" if part(rest)[p] > part(rest)[phi] else "spiral"] = rest
    return modes, ambiguous


def mode_parameters(eigenvalues) -> dict:
    """Natural frequency, damping and times of one mode from its one or two eigenvalues.

    Parameters
    ----------
    eigenvalues : array_like of complex
        One real root, a conjugate pair, or two real roots [1/s].

    Returns
    -------
    dict
        ``omega_n`` [rad/s], ``zeta`` [-], ``Omega`` (damped frequency) [rad/s], ``period`` [s],
        ``oscillatory`` [bool], ``time_constant`` (signed, ``-1/sigma``) [s], ``time_to_half`` [s],
        ``time_to_double`` [s]; None where undefined.

    The same conventions as :func:`mode_parameters_array` (the batched form, used by
    :func:`fbwhq.batch.grade_many`); this scalar form is kept in plain Python because it is
    called in synthesis loops (about 7 times faster than the array form on one row).
    ``tests/test_one_grader.py`` checks that the two agree.
    """
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    tol = _cluster_tol(lam) if lam.size else 0.0
    oscillatory = bool(lam.size == 2 and abs(lam[0].imag) > tol)
    out = {"omega_n": None, "zeta": None, "Omega": None, "period": None, "oscillatory": oscillatory,
           "time_constant": None, "time_to_half": None, "time_to_double": None}
    if oscillatory:
        sigma, Om = float(lam[0].real), float(abs(lam[0].imag))
        wn = math.hypot(sigma, Om)
        out.update(omega_n=wn, zeta=-sigma / wn, Omega=Om, period=2 * math.pi / Om)
        governing = sigma
        growing = sigma > 0
        decaying = sigma < 0
    else:
        re = np.sort(lam.real)
        if re.size == 2:
            prod = float(re[0] * re[1])
            if prod > 0:
                wn = math.sqrt(prod)
                out.update(omega_n=wn, zeta=-float(re[0] + re[1]) / (2 * wn))
        governing = float(re[-1])
        growing = governing > 0
        decaying = bool(np.all(re < 0))
    if governing != 0.0:
        out["time_constant"] = -1.0 / governing
    if decaying:
        out["time_to_half"] = LN2 / (-governing)
    if growing:
        out["time_to_double"] = LN2 / governing
    return out


_PARAMS = ("omega_n", "zeta", "Omega", "period", "time_constant", "time_to_half", "time_to_double")


def mode_parameters_array(lam: np.ndarray) -> dict:
    """Mode parameters of N modes at once, rows of ``lam`` (N, k), k = 1 or 2 roots [1/s].

    Conventions as in the module docstring: a pair is oscillatory when ``|Im lambda_0|`` exceeds
    ``1e-7 max |lambda|``; a split pair keeps ``omega_n = sqrt(l1 l2)`` and
    ``zeta = -(l1 + l2) / (2 omega_n)`` where ``l1 l2 > 0``; the time constant is ``-1/sigma`` of the
    governing root; time to half where every root decays, to double where one grows.

    Returns
    -------
    dict
        Arrays (N,): ``omega_n`` [rad/s], ``zeta`` [-], ``Omega`` [rad/s], ``period``,
        ``time_constant``, ``time_to_half``, ``time_to_double`` [s] (NaN where undefined) and
        ``oscillatory`` (bool).
    """
    lam = np.asarray(lam, dtype=complex)
    N, k = lam.shape
    nan = np.full(N, np.nan)
    with np.errstate(all="ignore"):
        tol = 1e-7 * np.maximum(np.abs(lam).max(axis=1), 1e-12)
        re = np.sort(lam.real, axis=1)
        out = {p: nan.copy() for p in _PARAMS}
        if k == 2:
            osc = np.abs(lam[:, 0].imag) > tol
            sigma, Om = lam[:, 0].real, np.abs(lam[:, 0].imag)
            wn_o = np.hypot(sigma, Om)
            prod = re[:, 0] * re[:, 1]
            wn_r = np.sqrt(prod)
            split = ~osc & (prod > 0)
            out["omega_n"] = np.where(osc, wn_o, np.where(split, wn_r, np.nan))
            out["zeta"] = np.where(osc, -sigma / wn_o,
                                   np.where(split, -(re[:, 0] + re[:, 1]) / (2 * wn_r), np.nan))
            out["Omega"] = np.where(osc, Om, np.nan)
            out["period"] = np.where(osc, 2 * math.pi / Om, np.nan)
            governing = np.where(osc, sigma, re[:, -1])
            decaying = np.where(osc, sigma < 0, np.all(re < 0, axis=1))
        else:
            osc = np.zeros(N, bool)
            governing = re[:, -1]
            decaying = np.all(re < 0, axis=1)
        growing = governing > 0
        out["time_constant"] = np.where(governing != 0.0, -1.0 / governing, np.nan)
        out["time_to_half"] = np.where(decaying, LN2 / (-governing), np.nan)
        out["time_to_double"] = np.where(growing, LN2 / governing, np.nan)
    out["oscillatory"] = osc
    return out


def eigenvalue_condition_numbers(A: np.ndarray):
    """Eigenvalues and their condition numbers ``||l|| ||r|| / |l^H r|`` (Wilkinson) [-].

    A defective eigenvalue has an infinite condition number; here it shows as a very large one.
    """
    A = np.asarray(A, dtype=float)
    w, vl, vr = scipy.linalg.eig(A, left=True, right=True)
    num = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
    den = np.abs(np.sum(vl.conj() * vr, axis=0))
    with np.errstate(divide="ignore"):
        kappa = np.where(den > 0, num / np.maximum(den, 1e-300), np.inf)
    return w, kappa


def eigenvalue_gradients(A: np.ndarray):
    """Derivatives ``d lambda_i / d A_jk = conj(l_ji) r_ki / (l_i^H r_i)``, shape (n, n, n) [-].

    Returns the eigenvalues and ``G[i, j, k]``; invalid (huge) at a defective eigenvalue.
    """
    A = np.asarray(A, dtype=float)
    w, vl, vr = scipy.linalg.eig(A, left=True, right=True)
    den = np.sum(vl.conj() * vr, axis=0)
    G = np.einsum("ji,ki->ijk", vl.conj(), vr) / den[:, None, None]
    return w, G
