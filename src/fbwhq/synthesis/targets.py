"""Mode targets for synthesis, and closed-loop mode identification with augmented states.

A :class:`DesignTargets` is plain data: per mode name (``phugoid``, ``short_period``,
``dutch_roll``, ``roll``, ``spiral``, ``roll_spiral``) a :class:`ModeTarget` with optional bounds.
It does not know where the bounds come from (the MIL-F-8785C grader turns levels into targets;
this module never imports it).

Bounds of one mode (roots ``lambda``; a pair is a conjugate pair or two real roots):

* ``zeta_min``, ``zeta_max`` [-] and ``omega_n_min``, ``omega_n_max`` [rad/s]: damping ratio and
  natural frequency of a two-root mode (``docs/conventions.md``; a split pair uses the seed's
  Eq. 20, ``omega_n = sqrt(l1 l2)``, ``zeta = -(l1 + l2) / (2 omega_n)``). Not applicable to a
  one-root mode (roll, spiral): there they are ignored (only the real-part bounds apply).
* ``zeta_omega_min`` [1/s]: minimum decay rate ``-Re(lambda)`` of every root of the mode
  (``zeta omega_n`` for a conjugate pair).
* ``real_max`` [1/s]: largest allowed real part of any root of the mode (roll: ``-1/tau_R,max``;
  spiral: ``ln 2 / T2,min``, which is positive when a slow divergence is allowed).

``margin`` (a fraction) tightens every bound towards the inside of the region:
``zeta_min (1 + m)``, ``zeta_max (1 - m)``, ``omega_n_min (1 + m)``, ``omega_n_max (1 - m)``,
``zeta_omega_min (1 + m)``, ``real_max - m |real_max|``; a bound of exactly zero moves by
``m`` times :data:`ZERO_BOUND_SCALE` of its unit (so ``real_max = 0`` with ``m = 0.05`` becomes
``-0.005`` 1/s). Synthesis designs to the tightened region; :func:`satisfied` checks the stated
region by default (``use_margin=True`` checks the tightened one).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from ..core.constants import MODE_ORDER, PAIR_MODES, SINGLE_MODES
from ..core.modes import mode_parameters
from ..core.naming import (  # noqa: F401  (the one mode namer lives in fbwhq.core.naming)
    Mode,
    _is_canonical,
    _make_mode,
    _name_airframe,
    _closed_loop_modes_reference,
    _named_roots,
    closed_loop_groups,
    closed_loop_modes,
    modes_of,
)

__all__ = [
    "ModeTarget", "DesignTargets", "EffectiveBounds", "satisfied", "closed_loop_modes",
    "closed_loop_groups", "mode_violations", "ZERO_BOUND_SCALE", "PAIR_MODES", "SINGLE_MODES",
]

#: absolute scale by which a margin moves a bound that is exactly zero
ZERO_BOUND_SCALE = {"zeta": 0.1, "omega_n": 0.1, "rate": 0.1}  # [-], [rad/s], [1/s]
_BOUNDS = ("zeta_min", "zeta_max", "omega_n_min", "omega_n_max", "zeta_omega_min", "real_max")


@dataclass(frozen=True)
class ModeTarget:
    """Bounds on one mode (None = no bound). Units: [-], [rad/s], [1/s].

    ``margin`` None takes the :class:`DesignTargets` margin.
    """

    zeta_min: float | None = None
    zeta_max: float | None = None
    omega_n_min: float | None = None
    omega_n_max: float | None = None
    zeta_omega_min: float | None = None
    real_max: float | None = None
    margin: float | None = None

    def __post_init__(self):
        for k in _BOUNDS + ("margin",):
            v = getattr(self, k)
            if v is not None:
                if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                    raise ValueError(f"ModeTarget.{k} = {v!r}, expected a finite number or None")
                object.__setattr__(self, k, float(v))
        if self.margin is not None and not 0.0 <= self.margin < 1.0:
            raise ValueError(f"ModeTarget.margin = {self.margin}, expected a fraction in [0, 1)")
        for k in ("zeta_min", "omega_n_min", "omega_n_max", "zeta_omega_min"):
            v = getattr(self, k)
            if v is not None and v < 0:
                raise ValueError(f"ModeTarget.{k} = {v}, expected >= 0")

    def bounds(self) -> dict:
        return {k: getattr(self, k) for k in _BOUNDS if getattr(self, k) is not None}


@dataclass(frozen=True)
class EffectiveBounds:
    """The bounds of one mode with a margin applied (None = no bound)."""

    zeta_min: float | None = None
    zeta_max: float | None = None
    omega_n_min: float | None = None
    omega_n_max: float | None = None
    zeta_omega_min: float | None = None
    real_max: float | None = None

    @property
    def decay_min(self) -> float | None:
        """Minimum decay rate ``-Re(lambda)`` from ``zeta_omega_min`` and ``real_max`` together [1/s]."""
        c = [x for x in (self.zeta_omega_min, None if self.real_max is None else -self.real_max) if x is not None]
        return max(c) if c else None

    def to_dict(self) -> dict:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


def _tighten(value, kind, sense, m):
    """Move a bound by the fraction ``m`` into the region: sense +1 for a lower bound, -1 upper."""
    if value is None or m == 0.0:
        return value
    step = m * abs(value) if value != 0.0 else m * ZERO_BOUND_SCALE[kind]
    return value + sense * step


@dataclass(frozen=True)
class DesignTargets:
    """Mode targets by mode name, with a default margin (fraction) for all of them.

    Parameters
    ----------
    modes : mapping str -> ModeTarget
        Keys from ``phugoid, short_period, dutch_roll, roll, spiral, roll_spiral``.
    margin : float
        Default margin of every mode whose own ``margin`` is None [-].
    augmented_decay_min : float
        Minimum decay rate required of every augmented mode (actuators, filters) [1/s]; the
        stated region always requires them to be stable (this is with the margin).
    """

    modes: Mapping[str, ModeTarget] = field(default_factory=dict)
    margin: float = 0.05
    augmented_decay_min: float = 0.05

    def __post_init__(self):
        bad = [k for k in self.modes if k not in MODE_ORDER]
        if bad:
            raise ValueError(f"DesignTargets: unknown mode name(s) {bad}; expected names from {list(MODE_ORDER)}")
        for k, v in self.modes.items():
            if not isinstance(v, ModeTarget):
                raise TypeError(f"DesignTargets.modes[{k!r}] is {type(v).__name__}, expected ModeTarget")
        ordered = {k: self.modes[k] for k in MODE_ORDER if k in self.modes}
        object.__setattr__(self, "modes", MappingProxyType(ordered))
        if not 0.0 <= self.margin < 1.0:
            raise ValueError(f"DesignTargets.margin = {self.margin}, expected a fraction in [0, 1)")

    @classmethod
    def from_dict(cls, d: dict, margin: float = 0.05) -> "DesignTargets":
        """From plain data: ``{"short_period": {"zeta_min": 0.4, ...}, ...}``."""
        return cls({k: ModeTarget(**v) for k, v in d.items()}, margin=margin)

    def to_dict(self) -> dict:
        return {"margin": self.margin, "augmented_decay_min": self.augmented_decay_min,
                "modes": {k: {**v.bounds(), **({"margin": v.margin} if v.margin is not None else {})}
                          for k, v in self.modes.items()}}

    def margin_of(self, name: str) -> float:
        t = self.modes.get(name)
        return self.margin if t is None or t.margin is None else t.margin

    def effective(self, name: str, use_margin: bool = True) -> EffectiveBounds | None:
        """The bounds of one mode, tightened by its margin when ``use_margin``."""
        t = self.modes.get(name)
        if t is None:
            return None
        m = self.margin_of(name) if use_margin else 0.0
        return EffectiveBounds(
            zeta_min=_tighten(t.zeta_min, "zeta", +1, m),
            zeta_max=_tighten(t.zeta_max, "zeta", -1, m),
            omega_n_min=_tighten(t.omega_n_min, "omega_n", +1, m),
            omega_n_max=_tighten(t.omega_n_max, "omega_n", -1, m),
            zeta_omega_min=_tighten(t.zeta_omega_min, "rate", +1, m),
            real_max=_tighten(t.real_max, "rate", -1, m),
        )


# --------------------------------------------------------------------------- checking one mode

def mode_violations(name: str, eigenvalues, b: EffectiveBounds, tol: float = 1e-9) -> list[str]:
    """Violations of one mode's bounds by its roots (empty list: inside the region)."""
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    p = mode_parameters(lam)
    out = []
    gov = float(np.max(lam.real))
    if len(lam) == 2:
        z, wn = p["zeta"], p["omega_n"]
        if b.zeta_min is not None and (z is None or z < b.zeta_min - tol):
            out.append(f"{name}: zeta = {_f(z)} < zeta_min {b.zeta_min:.4g}")
        if b.zeta_max is not None and (z is None or z > b.zeta_max + tol):
            out.append(f"{name}: zeta = {_f(z)} > zeta_max {b.zeta_max:.4g}")
        if b.omega_n_min is not None and (wn is None or wn < b.omega_n_min - tol):
            out.append(f"{name}: omega_n = {_f(wn)} rad/s < omega_n_min {b.omega_n_min:.4g}")
        if b.omega_n_max is not None and (wn is None or wn > b.omega_n_max + tol):
            out.append(f"{name}: omega_n = {_f(wn)} rad/s > omega_n_max {b.omega_n_max:.4g}")
    if b.zeta_omega_min is not None and -gov < b.zeta_omega_min - tol:
        out.append(f"{name}: decay rate -Re(lambda) = {-gov:.4g} 1/s < zeta_omega_min {b.zeta_omega_min:.4g}")
    if b.real_max is not None and gov > b.real_max + tol:
        out.append(f"{name}: Re(lambda) = {gov:.4g} 1/s > real_max {b.real_max:.4g}")
    return out


def _f(x):
    return "undefined" if x is None else f"{x:.4g}"


# --------------------------------------------------------------------------- closed-loop modes

# --------------------------------------------------------------------------- the target check

def satisfied(A_cl: np.ndarray, states, targets: DesignTargets, *, use_margin: bool = False,
              tol: float = 1e-9, allow_roll_spiral: bool = False) -> tuple[bool, list[str]]:
    """Does a closed loop meet the targets?

    Parameters
    ----------
    A_cl : ndarray (n, n)
        Closed-loop matrix; its canonical states are the airframe, any other named state is
        augmented (see :func:`closed_loop_modes`).
    states : sequence of str
        Names of the states of ``A_cl``.
    targets : DesignTargets
    use_margin : bool
        Check the region tightened by the margins (what synthesis designs to) instead of the
        stated one.
    allow_roll_spiral : bool
        Accept a coupled roll-spiral oscillation in place of separate roll and spiral roots when
        both its roots meet the real-part bounds (``real_max``, ``zeta_omega_min``) of the
        ``roll`` and of the ``spiral`` targets. Default False: the oscillation is a violation of
        the ``roll`` and ``spiral`` targets (whether a roll-spiral oscillation is acceptable is a
        handling-qualities decision, MIL-F-8785C 3.3.1.3, left to the grader).

    Returns
    -------
    (ok, violations)
        ``violations`` names each failed bound with the value found. A target for ``roll`` or
        ``spiral`` when the closed loop has a coupled ``roll_spiral`` oscillation (or the other
        way round) is a violation. Augmented modes must decay (at least at
        ``targets.augmented_decay_min`` with ``use_margin``).
    """
    # the roots of each named mode only (the same names, order and notes as closed_loop_modes; no Mode
    # objects or participation dicts, which nothing here reads): _satisfied_reference is the old path
    return _check(*_named_roots(A_cl, states), targets, use_margin, tol, allow_roll_spiral)


def _satisfied_reference(A_cl, states, targets: DesignTargets, *, use_margin: bool = False, tol: float = 1e-9,
                         allow_roll_spiral: bool = False) -> tuple[bool, list[str]]:
    """:func:`satisfied` through full :class:`Mode` objects of the reference namer (the Schur/Sylvester
    projector for every group; :func:`fbwhq.core.naming._closed_loop_modes_reference`), for the tests."""
    modes, notes = _closed_loop_modes_reference(A_cl, states, return_notes=True)
    return _check({k: m.eigenvalues for k, m in modes.items()}, notes, targets, use_margin, tol, allow_roll_spiral)


def _check(roots: dict, notes, targets, use_margin, tol, allow_roll_spiral):
    modes = roots
    out: list[str] = [f"mode structure: {n}" for n in notes if n.startswith("ambiguous")]
    for name in targets.modes:
        b = targets.effective(name, use_margin)
        if name in ("roll", "spiral") and name not in modes and "roll_spiral" in modes and allow_roll_spiral:
            rb = EffectiveBounds(zeta_omega_min=b.zeta_omega_min, real_max=b.real_max)
            out += [v.replace("roll_spiral", f"roll_spiral (as {name})", 1)
                    for v in mode_violations("roll_spiral", modes["roll_spiral"], rb, tol)]
            continue
        if name not in modes:
            have = [k for k in modes if k in MODE_ORDER]
            out.append(f"{name}: no such mode in the closed loop (modes found: {', '.join(have)})")
            continue
        out += mode_violations(name, modes[name], b, tol)
    for name, lam in modes.items():
        if name in MODE_ORDER:
            continue
        d = targets.augmented_decay_min if use_margin else 0.0
        g = float(np.max(lam.real))  # = Mode.governing_real_part
        if (-g < d - tol) if d > 0 else (g >= -tol):
            out.append(f"{name}: augmented mode Re(lambda) = {g:.4g} 1/s does not decay"
                       + (f" at {d:.4g} 1/s" if d > 0 else ""))
    return (not out, out)


def content_key(targets) -> tuple:
    """Every field of a :class:`DesignTargets` (and of each of its ModeTargets) as a hashable tuple, with the
    type's name: the content key of the syntheses' memos (``place_modes``, the structured start gain)."""
    modes = tuple((k, tuple(getattr(v, f.name) for f in dataclasses.fields(v))) for k, v in targets.modes.items())
    return (type(targets).__name__, modes) + tuple(getattr(targets, f.name) for f in dataclasses.fields(targets)
                                                   if f.name != "modes")


def memo_lookup(cache: dict, lock, key, size: int, compute):
    """``cache[key]``, or ``compute()`` stored there: the syntheses' memos by exact content (``place_modes``, the
    structured start gain). Least recently used dropped beyond ``size`` entries (a hit is re-inserted last); the
    bookkeeping under ``lock``, the computation outside it; an exception of ``compute`` propagates, nothing stored."""
    with lock:
        value = cache.pop(key, None)
    if value is None:
        value = compute()
    with lock:
        cache[key] = value
        while len(cache) > size:
            del cache[next(iter(cache))]
    return value
