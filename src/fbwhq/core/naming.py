"""The one mode namer, for open and closed loops (pure numpy/scipy).

:func:`modes_of` names the modes of any state matrix: with canonical states only
(``u, w, q, theta, v, p, r, phi`` or a half) by :func:`fbwhq.core.modes.identify_modes`; with
augmented states (``actuator:``, ``washout:``, ``filter:``, ``sensor:`` prefixes,
:data:`fbwhq.core.constants.AUGMENTED_PREFIXES`) by :func:`closed_loop_modes`, which names the
airframe modes from the canonical states' participation and each augmented mode after its
dominant augmented state (``actuator:elevon_sym``, ``sensor:q``, ...). Analysis, grading and
synthesis all use these functions; nothing here imports above :mod:`fbwhq.core`.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass, field

import numpy as np

from ..errors import FbwhqError
from .constants import CANONICAL_STATES, LATERAL_STATES, LONGITUDINAL_STATES, MODE_ORDER, is_augmented
from .modes import (
    _atoms,
    _atoms_many,
    _atoms_reference,
    _root_order,
    _cluster_tol,
    _split_clusters,
    _identify,
    _most_longitudinal_of_sizes,
    _subsets_of_size,
    Participation,
    mode_parameters,
    most_longitudinal,
    name_modes,
    undetermined_modes,
)

__all__ = ["Mode", "ModeSet", "make_mode", "modes_of", "closed_loop_groups", "closed_loop_modes", "NamingError",
           "unidentified_of"]


class ModeSet(dict):
    """Named modes (name -> :class:`Mode`) and, in ``unidentified``, the modes whose roots are in the
    matrix but cannot be assigned (name -> reason; :func:`fbwhq.core.modes.undetermined_modes`).

    A mode not identified is absent from the mapping, so nothing can grade it or meet a target
    with it; the reason travels with the mapping (:func:`unidentified_of`).
    """

    def __init__(self, *args, unidentified: dict | None = None, **kw):
        super().__init__(*args, **kw)
        self.unidentified = dict(unidentified or {})


def unidentified_of(modes) -> dict[str, str]:
    """``{name: reason}`` of the modes not identified (empty for a plain dict)."""
    return dict(getattr(modes, "unidentified", None) or {})


class NamingError(FbwhqError, ValueError):
    """A matrix and its state names do not fit together."""


@dataclass(frozen=True, eq=False)
class Mode:
    """One named mode and its parameters (conventions in :mod:`fbwhq.core.modes`).

    Attributes
    ----------
    eigenvalues : ndarray of complex
        One or two roots [1/s].
    omega_n, zeta, Omega, period, time_constant, time_to_half, time_to_double : float or None
        [rad/s], [-], [rad/s], [s], [s] (signed, -1/sigma), [s], [s].
    participation : dict
        Share of each state in the mode (spectral-projector diagonal) [-].
    condition_number : float or None
        Largest eigenvalue condition number of the mode's roots [-].
    stability : dict or None
        Whether the sign of the governing real part is settled by the printed precision.
    """

    name: str
    eigenvalues: np.ndarray
    omega_n: float | None
    zeta: float | None
    Omega: float | None
    period: float | None
    oscillatory: bool
    time_constant: float | None
    time_to_half: float | None
    time_to_double: float | None
    participation: dict = field(default_factory=dict)
    longitudinal_share: float = 0.0
    condition_number: float | None = None
    stability: dict | None = None
    ambiguous: bool = False

    @property
    def governing_real_part(self) -> float:
        """Largest real part among the mode's roots [1/s]."""
        return float(np.max(self.eigenvalues.real))

    def to_dict(self) -> dict:
        d = {
            "eigenvalues": [[float(z.real), float(z.imag)] for z in self.eigenvalues],
            "omega_n": self.omega_n, "zeta": self.zeta, "Omega": self.Omega, "period": self.period,
            "oscillatory": self.oscillatory, "time_constant": self.time_constant,
            "time_to_double": self.time_to_double, "time_to_half": self.time_to_half,
            "participation": {k: round(v, 6) for k, v in self.participation.items()},
            "longitudinal_share": round(self.longitudinal_share, 6),
        }
        if self.condition_number is not None:
            d["condition_number"] = self.condition_number
        if self.stability is not None:
            d["stability"] = self.stability
        if self.ambiguous:
            d["ambiguous"] = True
        return d


def make_mode(name, eigs, info=None, **extra) -> Mode:
    """A :class:`Mode` from its roots and (optionally) the identification info of its group."""
    p = mode_parameters(eigs)
    info = info or {}
    return Mode(name=name, eigenvalues=np.asarray(eigs, dtype=complex), participation=info.get("participation", {}),
                longitudinal_share=info.get("longitudinal_share", 0.0), ambiguous=info.get("ambiguous", False),
                **p, **extra)


def modes_of(A: np.ndarray, states) -> dict[str, Mode]:
    """Named modes of a state matrix (no sensitivity), in :data:`MODE_ORDER`.

    With augmented states (``actuator:...``, ``washout:...``, ``sensor:...``, ``filter:...``) the
    airframe modes are named from the canonical states' participation and the augmented modes
    after their state (:func:`closed_loop_modes`).
    """
    return _modes_of(A, states, schur=False)


def _modes_of(A, states, *, schur: bool):
    if any(is_augmented(s) for s in states):
        return _closed_loop_modes(np.asarray(A, float), list(states), schur=schur)
    ident, why = _identify(A, states, schur=schur)
    return ModeSet({k: make_mode(k, ident[k]["eigenvalues"], ident[k]) for k in MODE_ORDER if k in ident},
                   unidentified=why)


def _is_canonical(s: str) -> bool:
    return s in CANONICAL_STATES


def closed_loop_groups(A_cl: np.ndarray, state_names, *, eig=None, clusters: bool = True) -> dict:
    """Eigenvalue groups of a closed-loop matrix: named airframe modes and augmented modes.

    The participation of a group whose roots all have a condition number up to ``1e4``
    (:data:`fbwhq.core.modes.EIGENVECTOR_KAPPA_LIMIT`) and are in no cluster of coincident roots is
    ``|Re diag sum_i r_i l_i^H / (l_i^H r_i)|`` (the spectral projector from the eigenvectors of one
    ``scipy.linalg.eig(A_cl, left=True, right=True)``), the Schur/Sylvester projector otherwise
    (:class:`fbwhq.core.modes.Participation`). ``eig``: optional ``(w, vl, vr)`` of that call when the caller
    has them (the structured SQP; there only the condition number decides, as before); the indices are into
    that ``w``. ``clusters`` (default True): the roots of a cluster of coincident roots take the Schur projector
    whoever computed the eigenvectors (the rule of the open-loop namer); False: the condition number alone decides
    (the structured SQP's own eigenvectors, as before; with ``eig`` None the rule always applies).

    Returns ``{"eigenvalues": w, "airframe": {name: indices}, "augmented": {name: indices},
    "participation": {group key: shares}, "notes": [...]}`` (indices into ``w``).

    Method: the eigenvalues are grouped into atoms (conjugate pairs, coincident roots) and each
    atom's participation (diagonal of its spectral projector, normalised to sum 1) is computed
    on the full matrix. An atom whose share in the non-canonical (augmented) states exceeds 0.5
    is an augmented mode, named after its largest augmented state (``actuator:elevon_sym``,
    ``washout:r``; a repeated name gets ``#2``...). The others are the airframe atoms; they are
    named as :func:`fbwhq.core.modes.identify_modes` does, but from the participation of the
    canonical states only. If the 0.5 rule does not leave exactly as many airframe roots as
    there are canonical states (an actuator or filter strongly coupled with an airframe mode),
    atoms in the ambiguous band (augmented share 0.2 to 0.8) are re-assigned - the most canonical
    first - to reach the exact count, and a note says which. An atom outside the band is never
    re-assigned (an actuator root is never called an airframe mode). If no re-assignment in the
    band gives the count (e.g. the roll root coalesced with the washout root into one pair), the
    structure is *ambiguous*: the coupled atoms are reported with the augmented modes as
    ``<augmented state> (coupled)``, the airframe modes that can be formed from the clean atoms
    are named and the others are missing, the note (starting "ambiguous") names the coupled
    roots, and :func:`satisfied` reports it as a violation. No eigenvalue is ever dropped (a root
    the namer cannot place is reported as ``... (unassigned)``).
    """
    return _closed_loop_groups(A_cl, state_names, eig=eig, schur=False, cluster_rule=clusters)


def _closed_loop_groups_reference(A_cl: np.ndarray, state_names) -> dict:
    """:func:`closed_loop_groups` with the eigenvalues from ``numpy.linalg.eigvals`` and every participation
    from the Schur/Sylvester projector (the reference path, kept for the tests and the benchmark)."""
    return _closed_loop_groups(A_cl, state_names, schur=True)


def _closed_loop_groups_many(items, *, cluster_rule: bool = True) -> list:
    """:func:`_closed_loop_groups` (``schur=False``) of many closed loops given with their eigenvectors: ``items`` =
    ``[(A_cl, state_names, (w, vl, vr))]``; returns, item by item, its groups or the exception that
    ``_closed_loop_groups(A_cl, names, eig=eig, schur=False, cluster_rule=cluster_rule)`` raises. The loops of one
    shape with finite roots share one computation of the eigenvector participations and condition numbers
    (:meth:`fbwhq.core.modes.Participation.many`) and of the atom tolerance and join matrices
    (:func:`fbwhq.core.modes._atoms_many`): the same elementwise operations and reductions along the same axes, so
    the same numbers as one by one (tests/test_namer_speed.py); the rest one by one."""
    out: list = [None] * len(items)
    by_shape: dict = {}
    for j, (A_cl, names, eig) in enumerate(items):
        try:
            A = np.asarray(A_cl, dtype=float)
            e = tuple(np.asarray(x) for x in eig)
            n = len(names)
            if (A.shape == (n, n) and all(x.shape == (n,) * x.ndim for x in e) and e[0].ndim == 1
                    and e[1].ndim == e[2].ndim == 2 and np.iscomplexobj(e[0]) and np.all(np.isfinite(e[0]))):
                by_shape.setdefault((n, e[0].dtype, e[1].dtype, e[2].dtype), []).append((j, A, e))
                continue
        except Exception:  # noqa: BLE001 -- one by one: it raises there as it would
            pass
        out[j] = None
    batched_done = set()
    for group in by_shape.values():
        js = [j for j, _, _ in group]
        pps = Participation.many([A for _, A, _ in group], [e for _, _, e in group])
        tols, atoms = _atoms_many(np.array([pp.w for pp in pps]))
        for j, pp, tol, at in zip(js, pps, tols, atoms):
            try:
                out[j] = _closed_loop_groups(items[j][0], items[j][1], eig=items[j][2], schur=False,
                                             cluster_rule=cluster_rule, _pre=(pp, tol, at))
            except Exception as err:  # noqa: BLE001 -- returned, raised by the caller
                out[j] = err
            batched_done.add(j)
    for j, (A_cl, names, eig) in enumerate(items):
        if j in batched_done:
            continue
        try:
            out[j] = _closed_loop_groups(A_cl, names, eig=eig, schur=False, cluster_rule=cluster_rule)
        except Exception as err:  # noqa: BLE001
            out[j] = err
    return out


def _closed_loop_groups(A_cl, state_names, *, eig=None, schur: bool, cluster_rule: bool = True,
                        batched: bool = True, _pre=None, _projectors: dict | None = None, _notes: bool = True) -> dict:
    """``_projectors``: a dict ``{group tuple: spectral projector of A_cl}`` shared with the caller (the same
    matrix and ``eig``), read and filled by the Schur participations (``Participation(projectors=...)``); None: none.
    ``_notes`` False: the notes are not written (``"notes"`` is an empty list; a caller that reads only the groups,
    the structured SQP: formatting the roots into the notes is most of the cost of a naming that re-assigns); every
    other entry the same."""
    A = np.asarray(A_cl, dtype=float)
    names = list(state_names)
    if A.shape != (len(names), len(names)):
        raise NamingError(f"A_cl is {A.shape}, expected {len(names)}x{len(names)} for states {names}")
    if _pre is not None:  # (_closed_loop_groups_many: Participation(A, eig=eig), _cluster_tol(w), _atoms(w, tol))
        pp, tol, atoms = _pre
        w = pp.w
    else:
        pp = Participation(A, eig=eig, schur=schur, projectors=_projectors)
        w = pp.w
        # the same rule as the open loop: airframe modes cut out of a defective / repeated cluster are not identified
        tol = _cluster_tol(w)
        atoms = _atoms(w, tol) if batched else _atoms_reference(w)
    clusters = [a for a in atoms if len(a) > 2 or (len(a) == 2 and abs(w[a[0]].imag) <= tol)]
    if eig is None or cluster_rule:  # (the SQP's eigenvector path, eig given, cluster_rule False: kappa only)
        pp.schur_for(i for c in clusters for i in c)
    can, aug = _state_split(tuple(names))
    cache: dict[tuple, np.ndarray] = {}
    amp: dict[tuple, float] = {}
    if batched:
        # every atom's participation at once (Participation.shares: the numbers part() gives one by one below, the
        # batched=False reference path) and the atoms' augmented shares as one row sum
        S, t = pp.shares(atoms)
        share_aug = S[:, aug].sum(axis=1).tolist() if aug else [0.0] * len(atoms)
        tl = t.tolist()
        aug_share = {}
        for j, a in enumerate(atoms):
            key = tuple(a)   # (atoms are sorted)
            cache[key] = S[j]
            amp[key] = tl[j] / len(key)
            aug_share[key] = share_aug[j]

    def part(group):
        key = tuple(sorted(group))
        if key not in cache:
            d = pp.raw(key)   # = group_participation, unnormalised
            t = float(d.sum())
            cache[key] = d / t if t > 0 else d
            amp[key] = t / len(key)
        return cache[key]

    def amplification(group):
        part(group)
        return amp[tuple(sorted(group))]

    notes: list[str] = []
    ambiguous: list[list[int]] = []
    if not batched:
        aug_share = {tuple(a): float(part(a)[aug].sum()) if aug else 0.0 for a in atoms}
    air_atoms = [a for a in atoms if aug_share[tuple(a)] <= 0.5]
    n_air = len(can)
    count = sum(len(a) for a in air_atoms)
    if count != n_air:
        # re-assign only atoms in the ambiguous band (augmented share 0.2 ... 0.8): add the most
        # canonical of those above 0.5, or drop the least canonical of those below, to the exact count
        core = [a for a in air_atoms if aug_share[tuple(a)] < 0.2] if count > n_air else air_atoms
        pool = ([a for a in air_atoms if aug_share[tuple(a)] >= 0.2] if count > n_air else
                [a for a in atoms if 0.5 < aug_share[tuple(a)] <= 0.8])
        need = n_air - sum(len(a) for a in core)
        best, best_score = None, -np.inf
        for r in range(len(pool) + 1):
            for combo in itertools.combinations(pool, r):
                if sum(len(a) for a in combo) == need:
                    score = sum(1.0 - aug_share[tuple(a)] for a in combo)
                    if score > best_score:
                        best, best_score = list(combo), score
        if best is not None:
            new_air = core + best
            moved = [a for a in atoms if (a in new_air) != (a in air_atoms)]
            _notes and notes.append(f"the 0.5 augmented-participation rule left {count} airframe roots for {n_air} canonical "
                         "states; re-assigned " + ", ".join(
                             f"{np.round(w[a[0]], 4)} (augmented share {aug_share[tuple(a)]:.2f})" for a in moved))
            air_atoms = sorted(new_air, key=lambda a: min(a))
        else:
            ambiguous = [sorted(a) for a in atoms if 0.2 <= aug_share[tuple(a)] <= 0.8]
            # the coupled atoms are reported with the augmented modes, "(coupled)"; the airframe
            # modes are named from the clean atoms only
            air_atoms = [a for a in air_atoms if sorted(a) not in ambiguous]
            _notes and notes.append(f"ambiguous mode structure: {count} roots are mostly airframe for {n_air} canonical states, "
                         "and no re-assignment within the ambiguous band fixes the count; airframe modes coupled with "
                         "augmented states: " + ", ".join(
                             f"{np.round(w[a[0]], 4)} (augmented share {aug_share[tuple(a)]:.2f})" for a in ambiguous))
    aug_atoms = [a for a in atoms if a not in air_atoms]

    augmented: dict[str, list[int]] = {}

    def add_aug(a, suffix=""):
        pa = part(a)
        k = aug[int(np.argmax(pa[aug]))] if aug else int(np.argmax(pa))
        base = names[k] + suffix
        key, n = base, 1
        while key in augmented:
            n += 1
            key = f"{base}#{n}"
        augmented[key] = sorted(a)

    for a in sorted(aug_atoms, key=lambda a: -float(w[a[0]].real)):
        add_aug(a, " (coupled)" if sorted(a) in ambiguous else "")

    airframe = _name_airframe(A_cl, w, air_atoms, names, part, n_air, fast=batched, tol=tol)
    unidentified = undetermined_modes(w, airframe, clusters, amplification, {})
    for k, why in unidentified.items():
        if k in airframe:
            _notes and notes.append(f"{k}: {why}")
            del airframe[k]
    named = {i for idx in list(airframe.values()) + list(augmented.values()) for i in idx}
    for a in atoms:  # never drop a root: whatever the namer could not place is reported
        if not set(a) <= named:
            add_aug([i for i in a if i not in named], " (unassigned)")
            _notes and notes.append(f"root(s) {np.round(w[a], 4)} could not be named; reported as unassigned")
    return {"eigenvalues": w, "airframe": airframe, "augmented": augmented, "notes": notes, "part": part,
            "ambiguous": ambiguous, "unidentified": unidentified}


@functools.lru_cache(maxsize=64)
def _state_split(names: tuple) -> tuple[list[int], list[int]]:
    """Indices of the canonical and of the augmented states of ``names`` (read only)."""
    return ([i for i, s in enumerate(names) if _is_canonical(s)], [i for i, s in enumerate(names) if not _is_canonical(s)])


@functools.lru_cache(maxsize=64)
def _state_rows(names: tuple):
    """``({state: row}, longitudinal rows, lateral rows)`` of ``names`` (read only)."""
    s_of = {s: i for i, s in enumerate(names)}
    return (s_of, [s_of[s] for s in LONGITUDINAL_STATES if s in s_of], [s_of[s] for s in LATERAL_STATES if s in s_of])


def _name_airframe(A_cl, w, air_atoms, names, part, n_air=None, fast: bool = False, tol=None) -> dict[str, list[int]]:
    """identify_modes' rules (:func:`fbwhq.core.modes.name_modes`), with the participation of the
    canonical states of the full matrix.

    With fewer airframe roots than canonical states (ambiguous structure) the modes that can be
    formed are named and the others are missing.
    """
    s_of, long_idx, lat_idx = _state_rows(tuple(names))
    members = sorted(i for a in air_atoms for i in a)

    if long_idx and lat_idx:
        n_long = len(long_idx) if len(members) >= len(long_idx) + len(lat_idx) else None
        if n_long is None:  # ambiguous: the longitudinal set = atoms mostly longitudinal
            subs = [sorted(i for a in air_atoms for i in a if part(a)[long_idx].sum() > part(a)[lat_idx].sum())]
            long_set = most_longitudinal(air_atoms, subs, part, long_idx)
        elif fast:  # (members = every root of air_atoms: the same subsets, not built)
            long_set = _most_longitudinal_of_sizes(air_atoms, [n_long], part, long_idx)
        else:
            long_set = most_longitudinal(air_atoms, _subsets_of_size(air_atoms, members, n_long), part, long_idx)
        if long_set is None and n_long:
            # a cluster of coincident roots straddles the two halves (as in identify_modes): split the
            # clusters into conjugate pairs and real roots; the modes cut out of it are then not identified
            air_atoms = _split_clusters(w, air_atoms)
            long_set = (_most_longitudinal_of_sizes(air_atoms, [n_long], part, long_idx) if fast else
                        most_longitudinal(air_atoms, _subsets_of_size(air_atoms, members, n_long), part, long_idx))
        long_set = long_set or []
        lat_set = [i for i in members if i not in long_set]
    elif long_idx:
        long_set, lat_set = members, []
    else:
        long_set, lat_set = [], members
    modes, _ = name_modes(A_cl, w, air_atoms, long_set, lat_set, part, s_of, tol=tol)
    return {k: modes[k] for k in MODE_ORDER if k in modes}


@functools.lru_cache(maxsize=64)
def _long_rows_in_order(names: tuple) -> list[int]:
    """Rows of the longitudinal states in the order of ``names`` (read only)."""
    return [i for i, s in enumerate(names) if s in LONGITUDINAL_STATES]


def _make_mode(name, w, idx, part, names) -> Mode:
    idx = _root_order(w, idx)
    eigs = w[idx]
    share = part(idx)
    long_idx = _long_rows_in_order(tuple(names))
    return Mode(name=name, eigenvalues=np.asarray(eigs, dtype=complex),
                participation=dict(zip(names, share.tolist())),
                longitudinal_share=float(share[long_idx].sum()) if long_idx else 0.0, **mode_parameters(eigs))


def closed_loop_modes(A_cl: np.ndarray, state_names, *, return_notes: bool = False, eig=None, clusters: bool = True):
    """Named modes of a closed-loop matrix that may carry augmented states.

    Parameters
    ----------
    A_cl : ndarray (n, n)
        Closed-loop state matrix [1/s].
    state_names : sequence of str
        Names of its states: canonical names (``u, w, q, theta, v, p, r, phi``, or a half) and
        any others for augmented states (``actuator:elevon_sym``, ``washout:r``, ...).

    Returns
    -------
    dict str -> Mode
        The airframe modes (in :data:`fbwhq.core.constants.MODE_ORDER`), then one entry per augmented
        mode named after its dominant augmented state (see :func:`closed_loop_groups`). With
        ``return_notes`` also the list of notes. ``eig``, ``clusters``: as for :func:`closed_loop_groups`
        (augmented states only).
    """
    return _closed_loop_modes(A_cl, state_names, return_notes=return_notes, eig=eig, schur=False, clusters=clusters)


def _closed_loop_modes_reference(A_cl: np.ndarray, state_names, *, return_notes: bool = False):
    """:func:`closed_loop_modes` by the reference path (eigenvalues from ``numpy.linalg.eigvals``, every
    participation from the Schur/Sylvester projector), kept for the tests and the benchmark."""
    return _closed_loop_modes(A_cl, state_names, return_notes=return_notes, schur=True)


def _closed_loop_modes(A_cl, state_names, *, return_notes=False, eig=None, schur: bool, clusters: bool = True):
    names = list(state_names)
    if all(_is_canonical(s) for s in names) and tuple(names) == tuple(s for s in CANONICAL_STATES if s in names):
        out = _modes_of(A_cl, names, schur=schur)
        return (out, []) if return_notes else out
    # (notes only written when returned: the modes do not depend on them)
    g = _closed_loop_groups(A_cl, names, eig=eig, schur=schur, cluster_rule=clusters, _notes=bool(return_notes))
    w, part = g["eigenvalues"], g["part"]
    out = ModeSet({k: _make_mode(k, w, idx, part, names) for k, idx in g["airframe"].items()},
                  unidentified=g["unidentified"])
    out.update({k: _make_mode(k, w, idx, part, names) for k, idx in g["augmented"].items()})
    return (out, g["notes"]) if return_notes else out


def _named_roots(A_cl: np.ndarray, state_names):
    """The roots of each named mode and the notes of :func:`closed_loop_modes`, without building
    :class:`Mode` objects or participation dicts (what :func:`fbwhq.synthesis.targets.satisfied` reads):
    ``({name: eigenvalues}, notes)`` in the same order as ``closed_loop_modes(..., return_notes=True)``,
    each mode's roots in the same order as its ``Mode.eigenvalues``."""
    names = list(state_names)
    if all(_is_canonical(s) for s in names) and tuple(names) == tuple(s for s in CANONICAL_STATES if s in names):
        ident, _ = _identify(A_cl, names, schur=False, details=False)
        return {k: np.asarray(ident[k]["eigenvalues"], dtype=complex) for k in MODE_ORDER if k in ident}, []
    g = _closed_loop_groups(A_cl, names, schur=False)
    w = g["eigenvalues"]
    out = {}
    for k, idx in list(g["airframe"].items()) + list(g["augmented"].items()):
        out[k] = np.asarray(w[_root_order(w, idx)], dtype=complex)
    return out, g["notes"]
