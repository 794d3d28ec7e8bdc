"""Equivalent low-order systems (LOES), pitch-attitude bandwidth / phase delay, and dropback.

Everything here works on a *frequency response* (or, for dropback, a state-space system) and
is independent of how the high-order system was built. A high-order system (HOS) is given as

* a python-control ``StateSpace`` / ``TransferFunction`` (``input`` / ``output`` = index or name),
* a tuple ``(A, B, C, D)`` (``input`` / ``output`` = column / row index),
* a tuple ``(omega, response)`` of frequencies [rad/s] and complex responses (used as given),

optionally with a pure time delay ``delay`` [s] applied on top (``e^{-delay s}``).

Low-order forms (MIL-F-8785C / MIL-STD-1797A "equivalent systems"; the standard's own text was
not available: the short-term pitch form is the one E. Morelli's SIDPAC ``milstd.m`` grades
against MIL-STD-1797A (first-order numerator, second-order denominator, delay), see
``docs/loes.md``; quadratics are fitted by their coefficients ``a1``, ``a0``):

==============  ================================================================================
``pitch``       q/F  = K (s + 1/T_theta2) e^{-tau s} / (s^2 + 2 zeta_sp omega_sp s + omega_sp^2)
``pitch`` with  q/F  = K s (s + 1/T_theta1)(s + 1/T_theta2) e^{-tau s} / ((s^2 + 2 zeta_p omega_p s
``phugoid``            + omega_p^2)(s^2 + 2 zeta_sp omega_sp s + omega_sp^2)): the classical airframe
                structure of theta/F times s, for responses whose phugoid lies inside 0.1..10 rad/s
``nz``          nz/F = K_n e^{-tau_n s} / (s^2 + 2 zeta_sp omega_sp s + omega_sp^2)
``pitch_nz``    both at once: shared zeta_sp, omega_sp; separate K, K_n; tau shared or separate
``roll``        p/F  = K e^{-tau s} / (s + 1/tau_R)                (``spiral=True``:
                p/F  = K s e^{-tau s} / ((s + 1/T_S)(s + 1/tau_R)))
``dutch_roll``  beta/F = K e^{-tau s} / (s^2 + 2 zeta_d omega_d s + omega_d^2)  (``zero=False``)
                r/F    = K (s + 1/T_r) e^{-tau s} / (s^2 + 2 zeta_d omega_d s + omega_d^2)
==============  ================================================================================

(The brief wrote ``q/F = K s (s + 1/T_theta2) ...`` for the short-term form; with the phugoid
left out that ``s`` does not belong in q/F (theta/F = q/F / s); it belongs to the form with the
phugoid, where q/F = s theta/F and theta/F has the zeros 1/T_theta1, 1/T_theta2.)

Cost (mismatch) as computed by C. Regan's NASA LOES tool ``LoesCost.m`` (2006); the brief gives
it as MIL-STD-1797A's definition: ``M = (20/n) sum_i [ (G_hos - G_loes)^2 + W_p (Phi_hos -
Phi_loes)^2 ]`` with gains in dB, phases in degrees, ``W_p = 0.01745`` (Regan's default is
the rounded 0.0175) over ``n`` log-spaced frequencies between 0.1 and 10 rad/s. The gain and
phase differences are taken from the complex ratio ``H_hos / H_loes``: ``20 log10|ratio|`` and
the phase of the ratio unwrapped along frequency and put on the 360-deg branch nearest to zero
on average. That is the difference of the two unwrapped phase curves, independent of where each
curve's unwrapping started (a lightly damped mode that turns the phase by nearly 180 deg between
two grid points cannot be resolved by any grid that coarse: use more points).

The fit minimises that cost with scipy's bounded least squares from several starts (the ones of lowest
initial cost), with the gain eliminated in closed form (mean dB difference) and the analytic Jacobian
of the residual (d ln H / d p is one term per pole, zero or delay factor, ``_FACTORS``); ``_ANALYTIC =
False`` is the reference path (2-point finite differences), kept for tests and benchmarks. A start that
comes to a point an earlier start passed through, at no lower cost, is stopped there (``_JOIN``: it would
go where that start went; ``_JOIN = False`` runs every start to its end).

The standard's number of points was not found in any source available to this work: ``n`` is a
parameter (default 60). A published *bound* on the mismatch was not found either: the value 10
(``MISMATCH_GUIDANCE``) comes from the task brief and is reported as unverified guidance.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from scipy import linalg

from fbwhq.errors import FbwhqError

__all__ = [
    "LoesError",
    "LoesFit",
    "BandwidthResult",
    "DropbackResult",
    "PHASE_WEIGHT",
    "MISMATCH_GUIDANCE",
    "FORMS",
    "default_frequencies",
    "frequency_response",
    "mismatch",
    "MUAD",
    "muad_bounds",
    "muad_check",
    "fit_loes",
    "fit_pitch_nz",
    "loes_response",
    "pitch_bandwidth",
    "model_channel",
    "DERIVED_OUTPUTS",
    "dropback",
    "dropback_from_loes",
    "LOES_QUANTITIES",
]

from fbwhq.core.constants import G0  # noqa: E402  standard gravity [m/s^2], one spelling
RAD2DEG = 180.0 / math.pi

#: Phase weight of the mismatch [dB^2/deg^2]: MIL-STD-1797A's 0.01745 (= pi/180); C. Regan,
#: LoesCost.m (NASA, 2006) uses the rounded default 0.0175.
PHASE_WEIGHT = 0.01745
#: Frequency range of the fit [rad/s] (MIL-STD-1797A: 0.1 to 10 rad/s, as in the brief; not
#: re-read in the standard in this work).
W_MIN, W_MAX = 0.1, 10.0
#: Default number of log-spaced points (no source found for the standard's number: a choice).
N_POINTS = 60
#: Guidance on the mismatch: NOT a verified published bound (see module docstring).
MISMATCH_GUIDANCE = {
    "value": 10.0,
    "source": "task brief for issue 12 ('e.g. 10 Level 1 guidance'); no published bound found in "
              "the sources searched (MIL-STD-1797A text and the Wood/Hodgkinson envelopes were not "
              "available) - treat as unverified",
}


class LoesError(FbwhqError, ValueError):
    """Bad input to an equivalent-system fit, a bandwidth or a dropback computation."""


# ============================================================================ responses

def default_frequencies(n: int = N_POINTS, w_min: float = W_MIN, w_max: float = W_MAX) -> np.ndarray:
    """``n`` log-spaced frequencies from ``w_min`` to ``w_max`` [rad/s]."""
    if not (isinstance(n, (int, np.integer)) and n >= 5):
        raise LoesError(f"number of frequencies n = {n!r}; expected an integer >= 5")
    if not (0 < w_min < w_max and math.isfinite(w_max)):
        raise LoesError(f"frequency range ({w_min!r}, {w_max!r}) rad/s; expected 0 < w_min < w_max")
    return np.logspace(math.log10(w_min), math.log10(w_max), int(n))


def _index(names, key, what):
    if isinstance(key, (int, np.integer)):
        if not 0 <= int(key) < len(names):
            raise LoesError(f"{what} index {key!r}; expected 0..{len(names) - 1}")
        return int(key)
    if key in names:
        return list(names).index(key)
    raise LoesError(f"{what} {key!r}; expected one of {list(names)}")


def _abcd(system, input=0, output=0):
    """(A, b, c, d) of one input/output channel, as float arrays, or None for data tuples."""
    if isinstance(system, tuple) and len(system) == 4:
        A, B, C, D = (np.atleast_2d(np.asarray(x, dtype=float)) for x in system)
        n = A.shape[0]
        if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0], B.shape[1]):
            raise LoesError(f"(A, B, C, D) shapes {A.shape}, {B.shape}, {C.shape}, {D.shape} are inconsistent")
        i = _index(range(B.shape[1]), input, "input") if isinstance(input, (int, np.integer)) else None
        o = _index(range(C.shape[0]), output, "output") if isinstance(output, (int, np.integer)) else None
        if i is None or o is None:
            raise LoesError(f"input/output of an (A, B, C, D) tuple must be indices, got {input!r}/{output!r}")
        return A, B[:, i], C[o, :], float(D[o, i])
    try:
        import control  # noqa: PLC0415
    except ImportError as exc:  # pragma: no cover
        raise LoesError("python-control is needed for a control system input") from exc
    if isinstance(system, (control.StateSpace, control.TransferFunction)):
        ss = control.ss(system)
        i = _index(ss.input_labels, input, "input")
        o = _index(ss.output_labels, output, "output")
        return (np.asarray(ss.A, float), np.asarray(ss.B, float)[:, i],
                np.asarray(ss.C, float)[o, :], float(np.asarray(ss.D, float)[o, i]))
    raise LoesError(f"system of type {type(system).__name__}; expected a python-control system, "
                    "(A, B, C, D) or (omega, response)")


def _is_data(system) -> bool:
    return (isinstance(system, tuple) and len(system) == 2
            and np.ndim(system[0]) == 1 and np.ndim(system[1]) == 1)


def _ss_response(A, b, c, d, omega):
    """``c (j w I - A)^-1 b + d`` at each ``w``: batched LAPACK solves over chunks of the grid (the same
    factorisation per frequency as a loop of solves, :func:`_ss_response_loop`, which tests compare)."""
    n = A.shape[0]
    omega = np.asarray(omega, dtype=float)
    if not n:
        return np.full(len(omega), complex(np.asarray(d).reshape(-1)[0]) if np.size(d) else 0j)
    A = np.asarray(A, dtype=float)
    bb = np.asarray(b, dtype=complex).reshape(n, 1)
    cc = np.asarray(c, dtype=float).reshape(1, -1)
    eye = np.eye(n)
    out = np.empty(len(omega), dtype=complex)
    step = max(1, 2 ** 16 // (n * n))      # chunks of about 1 MB of matrices: a long grid stays in cache
    for k in range(0, len(omega), step):
        wk = omega[k:k + step]
        M = 1j * wk[:, None, None] * eye[None] - A[None]
        x = np.linalg.solve(M, np.broadcast_to(bb, (len(wk), n, 1)))
        out[k:k + step] = (cc @ x)[:, 0, 0]
    return out + np.asarray(d).reshape(-1)[0]


def _ss_response_loop(A, b, c, d, omega):
    """Reference of :func:`_ss_response`: one solve per frequency."""
    n = A.shape[0]
    out = np.empty(len(omega), dtype=complex)
    eye = np.eye(n)
    for k, w in enumerate(omega):
        out[k] = (c @ np.linalg.solve(1j * w * eye - A, b) + d).item() if n else np.asarray(d).item()
    return out


def frequency_response(system, omega=None, *, input=0, output=0, delay: float = 0.0):
    """Complex frequency response of one channel of a high-order system.

    Parameters
    ----------
    system : control system, (A, B, C, D) or (omega, response)
        See the module docstring.
    omega : array_like, optional
        Frequencies [rad/s]; default :func:`default_frequencies`. Ignored for data tuples
        (their own frequencies are returned).
    input, output : int or str
        Channel (names only for python-control systems).
    delay : float
        Extra pure time delay [s] multiplied on (``e^{-j omega delay}``).

    Returns
    -------
    omega : ndarray [rad/s]
    response : ndarray of complex [output unit / input unit]
    """
    if not (isinstance(delay, (int, float)) and math.isfinite(delay) and delay >= 0):
        raise LoesError(f"delay = {delay!r} s; expected a finite number >= 0")
    if _is_data(system):
        w = np.asarray(system[0], dtype=float)
        h = np.asarray(system[1], dtype=complex)
        if w.shape != h.shape or w.size < 5:
            raise LoesError(f"(omega, response) of lengths {w.size}, {h.size}; expected equal lengths >= 5")
        if not (np.all(np.isfinite(w)) and np.all(w > 0) and np.all(np.diff(w) > 0)):
            raise LoesError("omega must be finite, positive and strictly increasing [rad/s]")
        if not np.all(np.isfinite(h)) or np.any(h == 0):
            raise LoesError("response must be finite and non-zero at every frequency")
    else:
        w = default_frequencies() if omega is None else np.asarray(omega, dtype=float)
        if w.ndim != 1 or w.size < 1 or not (np.all(np.isfinite(w)) and np.all(w > 0)):
            raise LoesError("omega must be a 1-D array of positive finite frequencies [rad/s]")
        A, b, c, d = _abcd(system, input, output)
        h = _ss_response(A, b, c, d, w)
    return w, h * np.exp(-1j * w * delay)


# ============================================================================ forms

@dataclass(frozen=True)
class _Form:
    name: str
    params: tuple[str, ...]         # internal parameter names, in vector order
    units: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]
    response: Callable               # (params dict, s) -> complex (without the gain K)
    starts: Callable                 # () -> iterable of partial dicts (no gain)
    doc: str
    quads: tuple[str, ...] = ()      # quadratic factors s^2 + a1_<tag> s + a0_<tag>, slowest first
    lins: tuple[str, ...] = ()       # first-order pole parameters (s + <name>), slowest first


def _quad(p, s, tag):
    return s * s + p["a1_" + tag] * s + p["a0_" + tag]


def _zw(pairs):
    """Start dicts from (tag, zeta, omega) triples: a1 = 2 zeta omega, a0 = omega^2."""
    out = {}
    for tag, zeta, w in pairs:
        out["a1_" + tag] = 2.0 * zeta * w
        out["a0_" + tag] = w * w
    return out


_TAU_B = (0.0, 1.0)
_A1_B = (-20.0, 200.0)
_A0_B = (-100.0, 1.0e4)
_INV_B = (1e-4, 100.0)
# spiral root of the full lateral forms: -1 <= 1/T_S <= 2 1/s (the regulators make some spirals fast,
# 2a: 0.76 1/s; with 0.5 the fit could not place it), with 1/tau_R <= 10 below, so that the pole labelled
# spiral cannot take the roll mode's place (seen on the seed cases' pilot loops with (-1, 10): the
# "roll" pole went to the actuator, ~16 1/s, and the roll mode into 1/T_S)
_INV_T_S_FULL_B = (-1.0, 2.0)
# roll root of the full lateral forms: tau_R >= 0.1 s (1/tau_R <= 10 1/s), below the actuators (15 rad/s
# on the seed cases), so that the actuator lag goes into tau and not into the roll pole
_INV_TAU_R_FULL_B = (1e-4, 10.0)

# The quadratic factors are parametrised by their coefficients (a1, a0), not by (zeta, omega), so
# that a pair of real roots of opposite sign (an unstable, aperiodic short period, a0 < 0) is a
# valid low-order system; zeta and omega are derived where a0 > 0 (zeta > 1: two real roots).
FORMS: dict[str, _Form] = {
    "pitch": _Form(
        "pitch", ("inv_T_theta2", "a1_sp", "a0_sp", "tau"), ("1/s", "rad/s", "(rad/s)^2", "s"),
        (_INV_B, _A1_B, _A0_B, _TAU_B),
        lambda p, s: (s + p["inv_T_theta2"]) / _quad(p, s, "sp") * np.exp(-p["tau"] * s),
        lambda: (dict(inv_T_theta2=z, tau=0.03, **_zw([("sp", c, w)]))
                 for w, c, z in itertools.product((0.7, 1.5, 3.0, 6.0), (0.3, 0.8), (0.3, 1.0, 3.0))),
        "q/F = K (s + 1/T_theta2) e^{-tau s} / (s^2 + 2 zeta_sp omega_sp s + omega_sp^2)",
        quads=("sp",)),
    "pitch_phugoid": _Form(
        "pitch_phugoid", ("inv_T_theta1", "inv_T_theta2", "a1_p", "a0_p", "a1_sp", "a0_sp", "tau"),
        ("1/s", "1/s", "rad/s", "(rad/s)^2", "rad/s", "(rad/s)^2", "s"),
        ((-1.0, 10.0), _INV_B, (-2.0, 4.0), (-1.0, 4.0), _A1_B, _A0_B, _TAU_B),
        lambda p, s: (s * (s + p["inv_T_theta1"]) * (s + p["inv_T_theta2"])
                      / (_quad(p, s, "p") * _quad(p, s, "sp")) * np.exp(-p["tau"] * s)),
        lambda: (dict(inv_T_theta1=a, inv_T_theta2=z, tau=0.03, **_zw([("p", cp, wp), ("sp", c, w)]))
                 for wp, cp, a in itertools.product((0.06, 0.15), (0.05, 0.3), (0.02, 0.1))
                 for w, c, z in itertools.product((0.7, 1.5, 3.0), (0.5,), (0.5, 1.5))),
        "q/F = K s (s + 1/T_theta1)(s + 1/T_theta2) e^{-tau s} / ((s^2 + 2 zeta_p omega_p s + omega_p^2)"
        "(s^2 + 2 zeta_sp omega_sp s + omega_sp^2))",
        quads=("p", "sp")),
    "nz": _Form(
        "nz", ("a1_sp", "a0_sp", "tau"), ("rad/s", "(rad/s)^2", "s"), (_A1_B, _A0_B, _TAU_B),
        lambda p, s: np.exp(-p["tau"] * s) / _quad(p, s, "sp"),
        lambda: (dict(tau=0.03, **_zw([("sp", c, w)]))
                 for w, c in itertools.product((0.7, 1.5, 3.0, 6.0), (0.3, 0.8))),
        "nz/F = K e^{-tau s} / (s^2 + 2 zeta_sp omega_sp s + omega_sp^2)",
        quads=("sp",)),
    "roll": _Form(
        "roll", ("inv_tau_R", "tau"), ("1/s", "s"), (_INV_B, _TAU_B),
        lambda p, s: np.exp(-p["tau"] * s) / (s + p["inv_tau_R"]),
        lambda: (dict(inv_tau_R=a, tau=0.03) for a in (0.3, 1.0, 3.0, 10.0)),
        "p/F = K e^{-tau s} / (s + 1/tau_R)",
        lins=("inv_tau_R",)),
    "roll_spiral": _Form(
        "roll_spiral", ("inv_tau_R", "inv_T_S", "tau"), ("1/s", "1/s", "s"),
        (_INV_B, (-1.0, 10.0), _TAU_B),
        lambda p, s: s * np.exp(-p["tau"] * s) / ((s + p["inv_T_S"]) * (s + p["inv_tau_R"])),
        lambda: (dict(inv_tau_R=a, inv_T_S=b, tau=0.03)
                 for a, b in itertools.product((0.5, 1.5, 5.0), (0.01, 0.1))),
        "p/F = K s e^{-tau s} / ((s + 1/T_S)(s + 1/tau_R))",
        lins=("inv_T_S", "inv_tau_R")),
    # Lateral-directional forms with every classical root (issue 12, helper "cmdpath"): where the
    # Dutch roll shows in p/F_as (or the roll mode in beta/F_rp) the one-root forms cannot fit; these
    # keep the classical airframe's numerator and denominator orders (phi/F_as: quadratic numerator
    # over spiral, roll and Dutch roll; p = s phi), as an equivalent system of the full lateral
    # structure. Their orders are the classical airframe's; that MIL-STD-1797A prescribes exactly
    # these forms is not verified (the standard was not available).
    "roll_dutch": _Form(
        "roll_dutch", ("inv_tau_R", "inv_T_S", "a1_d", "a0_d", "n1_phi", "n0_phi", "tau"),
        ("1/s", "1/s", "rad/s", "(rad/s)^2", "rad/s", "(rad/s)^2", "s"),
        (_INV_TAU_R_FULL_B, _INV_T_S_FULL_B, _A1_B, _A0_B, (-20.0, 200.0), (-100.0, 1.0e4), _TAU_B),
        lambda p, s: (s * (s * s + p["n1_phi"] * s + p["n0_phi"]) * np.exp(-p["tau"] * s)
                      / ((s + p["inv_T_S"]) * (s + p["inv_tau_R"]) * _quad(p, s, "d"))),
        lambda: (dict(inv_tau_R=a, inv_T_S=b, tau=0.03, n1_phi=2 * c * w, n0_phi=w * w * k, **_zw([("d", c, w)]))
                 for a, b in itertools.product((0.5, 1.5), (0.01, 0.1))
                 for w, c, k in itertools.product((0.5, 1.0, 2.0), (0.1, 0.4), (0.8, 1.2))),
        "p/F = K s (s^2 + n1_phi s + n0_phi) e^{-tau s} / ((s + 1/T_S)(s + 1/tau_R)(s^2 + 2 zeta_d omega_d s + omega_d^2))",
        quads=("d",), lins=("inv_T_S", "inv_tau_R")),
    "dutch_roll_full": _Form(
        "dutch_roll_full", ("inv_T_b1", "inv_T_b2", "inv_tau_R", "inv_T_S", "a1_d", "a0_d", "tau"),
        ("1/s", "1/s", "1/s", "1/s", "rad/s", "(rad/s)^2", "s"),
        ((-10.0, 100.0), (-10.0, 100.0), _INV_TAU_R_FULL_B, _INV_T_S_FULL_B, _A1_B, _A0_B, _TAU_B),
        lambda p, s: ((s + p["inv_T_b1"]) * (s + p["inv_T_b2"]) * np.exp(-p["tau"] * s)
                      / ((s + p["inv_T_S"]) * (s + p["inv_tau_R"]) * _quad(p, s, "d"))),
        lambda: (dict(inv_T_b1=z1, inv_T_b2=z2, inv_tau_R=a, inv_T_S=b, tau=0.03, **_zw([("d", c, w)]))
                 for a, b in itertools.product((0.5, 1.5), (0.01, 0.1))
                 for w, c in itertools.product((0.5, 1.0, 2.0), (0.1, 0.4))
                 for z1, z2 in ((0.1, 1.0), (1.0, 5.0))),
        "beta/F = K (s + 1/T_b1)(s + 1/T_b2) e^{-tau s} / ((s + 1/T_S)(s + 1/tau_R)(s^2 + 2 zeta_d omega_d s + omega_d^2))",
        quads=("d",), lins=("inv_T_S", "inv_tau_R")),
    "dutch_roll": _Form(
        "dutch_roll", ("a1_d", "a0_d", "tau"), ("rad/s", "(rad/s)^2", "s"), (_A1_B, _A0_B, _TAU_B),
        lambda p, s: np.exp(-p["tau"] * s) / _quad(p, s, "d"),
        lambda: (dict(tau=0.03, **_zw([("d", c, w)]))
                 for w, c in itertools.product((0.5, 1.0, 2.0, 4.0), (0.1, 0.4))),
        "beta/F = K e^{-tau s} / (s^2 + 2 zeta_d omega_d s + omega_d^2)",
        quads=("d",)),
    "dutch_roll_zero": _Form(
        "dutch_roll_zero", ("inv_T_r", "a1_d", "a0_d", "tau"), ("1/s", "rad/s", "(rad/s)^2", "s"),
        ((-10.0, 100.0), _A1_B, _A0_B, _TAU_B),
        lambda p, s: (s + p["inv_T_r"]) * np.exp(-p["tau"] * s) / _quad(p, s, "d"),
        lambda: (dict(inv_T_r=z, tau=0.03, **_zw([("d", c, w)]))
                 for w, c, z in itertools.product((0.5, 1.0, 2.0, 4.0), (0.1, 0.4), (0.1, 1.0))),
        "r/F = K (s + 1/T_r) e^{-tau s} / (s^2 + 2 zeta_d omega_d s + omega_d^2)",
        quads=("d",)),
}


#: Each form's rational part and delay as factors, for the analytic Jacobian of the residual
#: (d ln H / d p is one term per factor): ``("lin", p, e)`` = (s + p)^e, ``("quad", (p1, p0), e)`` =
#: (s^2 + p1 s + p0)^e, ``("delay", p)`` = e^{-p s}; factors of s alone carry no parameter and are
#: left out. tests/test_loes_perf.py checks that the product of the factors is each form's response.
_FACTORS: dict[str, tuple] = {
    "pitch": (("lin", "inv_T_theta2", 1), ("quad", ("a1_sp", "a0_sp"), -1), ("delay", "tau")),
    "pitch_phugoid": (("lin", "inv_T_theta1", 1), ("lin", "inv_T_theta2", 1), ("quad", ("a1_p", "a0_p"), -1),
                      ("quad", ("a1_sp", "a0_sp"), -1), ("delay", "tau")),
    "nz": (("quad", ("a1_sp", "a0_sp"), -1), ("delay", "tau")),
    "roll": (("lin", "inv_tau_R", -1), ("delay", "tau")),
    "roll_spiral": (("lin", "inv_T_S", -1), ("lin", "inv_tau_R", -1), ("delay", "tau")),
    "roll_dutch": (("quad", ("n1_phi", "n0_phi"), 1), ("lin", "inv_T_S", -1), ("lin", "inv_tau_R", -1),
                   ("quad", ("a1_d", "a0_d"), -1), ("delay", "tau")),
    "dutch_roll_full": (("lin", "inv_T_b1", 1), ("lin", "inv_T_b2", 1), ("lin", "inv_T_S", -1),
                        ("lin", "inv_tau_R", -1), ("quad", ("a1_d", "a0_d"), -1), ("delay", "tau")),
    "dutch_roll": (("quad", ("a1_d", "a0_d"), -1), ("delay", "tau")),
    "dutch_roll_zero": (("lin", "inv_T_r", 1), ("quad", ("a1_d", "a0_d"), -1), ("delay", "tau")),
}
#: Forms whose response carries a bare factor s (no parameter): tests rebuild the response from _FACTORS.
_S_FACTOR = {"pitch_phugoid": 1, "roll_spiral": 1, "roll_dutch": 1}


def _dlog_response(form: str, p: Mapping[str, float], s) -> dict:
    """d ln H(s) / d p for each parameter of ``form`` (without the gain): one term per factor."""
    out = {}
    for fac in _FACTORS[form]:
        if fac[0] == "lin":
            out[fac[1]] = fac[2] / (s + p[fac[1]])
        elif fac[0] == "quad":
            (k1, k0), e = fac[1], fac[2]
            inv = e / (s * s + p[k1] * s + p[k0])
            out[k1] = s * inv
            out[k0] = inv
        else:
            out[fac[1]] = -s
    return out


def _pole_seeds(poles, form):
    """Starting denominators from the high-order system's poles: every complex pair and every
    pair of real poles as a quadratic candidate, every real pole as a first-order candidate."""
    poles = np.asarray(poles, dtype=complex)
    quads, lins = [], []
    cplx = [p for p in poles if p.imag > 1e-9 * max(1.0, abs(p))]
    real = sorted((p.real for p in poles if abs(p.imag) <= 1e-9 * max(1.0, abs(p))), key=abs)[:8]
    for p in cplx:
        quads.append((-2.0 * p.real, abs(p) ** 2))
    for i in range(len(real)):
        for j in range(i + 1, len(real)):
            quads.append((-(real[i] + real[j]), real[i] * real[j]))
    lins = [-r for r in real]
    seeds = []
    if form.quads:
        for combo in itertools.permutations(quads, len(form.quads)):
            if any(abs(combo[k][1]) > abs(combo[k + 1][1]) for k in range(len(combo) - 1)):
                continue      # slowest factor first (phugoid before short period)
            seeds.append({f"a{n}_{tag}": q[1 - n] for tag, q in zip(form.quads, combo) for n in (1, 0)})
    if form.lins:
        for combo in itertools.permutations(lins, len(form.lins)):
            if any(abs(combo[k]) > abs(combo[k + 1]) for k in range(len(combo) - 1)):
                continue
            seeds.append(dict(zip(form.lins, combo)))
    bounds = dict(zip(form.params, form.bounds))
    return [d for d in seeds if all(bounds[k][0] < v < bounds[k][1] for k, v in d.items())]


def loes_response(form: str, params: Mapping[str, float], omega) -> np.ndarray:
    """Complex response of a low-order form at ``omega`` [rad/s]; ``params`` include ``K``."""
    f = _form(form)
    s = 1j * np.asarray(omega, dtype=float)
    return float(params["K"]) * f.response(params, s)


def _form(form):
    if form not in FORMS:
        raise LoesError(f"form {form!r}; expected one of {', '.join(FORMS)}")
    return FORMS[form]


# ============================================================================ cost

def _phase_difference(h_hos, h_loes):
    """Unwrapped Phi_hos - Phi_loes [deg], on the 360-deg branch nearest to zero on average."""
    d = np.unwrap(np.angle(h_hos / h_loes))
    return (d - 2.0 * math.pi * np.round(np.mean(d) / (2.0 * math.pi))) * RAD2DEG


def _residual(h_hos, h_loes, n, phase_weight):
    ratio = h_hos / h_loes
    rg = 20.0 * np.log10(np.abs(ratio))
    rp = _phase_difference(h_hos, h_loes)
    scale = math.sqrt(20.0 / n)
    return np.concatenate([scale * rg, scale * math.sqrt(phase_weight) * rp])


def mismatch(h_hos, h_loes, *, phase_weight: float = PHASE_WEIGHT) -> float:
    """MIL-STD-1797A mismatch ``(20/n) sum[(dG_dB)^2 + W_p (dPhi_deg)^2]`` of two responses."""
    h_hos = np.asarray(h_hos, dtype=complex)
    h_loes = np.asarray(h_loes, dtype=complex)
    if h_hos.shape != h_loes.shape or h_hos.ndim != 1 or h_hos.size == 0:
        raise LoesError(f"responses of shapes {h_hos.shape} and {h_loes.shape}; expected equal 1-D")
    r = _residual(h_hos, h_loes, h_hos.size, phase_weight)
    return float(r @ r)


# ============================================================================ MUAD envelopes

#: The "maximum unnoticeable added dynamics" (MUAD) envelopes of Wood & Hodgkinson (1980), as
#: rational transfer functions of s whose gain [dB] / phase [deg] bound the *added dynamics*
#: H_hos / H_loes at each frequency. NOT read in MIL-STD-1797A / MIL-HDBK-1797 (not available):
#: the coefficients are those of two independent secondary sources that agree to 3 figures,
#: [R-MUAD] C. Regan (NASA, 2006) ``LoesBound.m`` (UASLab/OpenFlightAnalysis,
#: Utilities/HandlingQualities/LOES/LoesBound.m: 0.095, 4.95, 29460, 0.039, no delay terms; its
#: own note "TODO: Check boundary values") and [K-MUAD] a public MATLAB flight-control class
#: (``ClosedLoopResponse.m``, ``modelOrderReduction.m``: 0.0955, 4.96, 29456.1, 0.0389, with the
#: pure-delay factors e^{+0.0059 s} (upper phase) and e^{-0.0072 s} (lower phase)). The values
#: below are [K-MUAD]'s (more digits); the delay factors multiply the whole transfer function
#: here (in [K-MUAD] they multiply only the constant term, an operator-precedence slip; Regan's
#: plot adds them as 0.006 w / 0.0072 w degrees, marked "???"). Confidence: medium for the
#: rational parts, low for the delay terms. Used as a report check beside the scalar mismatch,
#: not as a graded criterion.
MUAD = {
    "gain_upper": {"num": (3.16, 31.61, 22.79), "den": (1.0, 27.14, 1.84), "delay": 0.0},
    "gain_lower": {"num": (0.0955, 9.92, 2.15), "den": (1.0, 11.6, 4.96), "delay": 0.0},
    "phase_upper": {"num": (68.89, 1100.12, -275.22), "den": (1.0, 39.94, 9.99), "delay": -0.0059},
    "phase_lower": {"num": (475.32, 184100.0, 29456.1), "den": (1.0, 11.66, 0.0389), "delay": 0.0072},
    "source": "Wood & Hodgkinson (1980) MUAD envelopes via C. Regan LoesBound.m (NASA 2006, flagged "
              "'TODO: Check boundary values') and a public MATLAB class (ClosedLoopResponse.m); "
              "MIL-STD-1797A / MIL-HDBK-1797 not read",
}


def muad_bounds(omega) -> dict:
    """The MUAD envelopes at ``omega`` [rad/s]: ``gain_lower_dB``, ``gain_upper_dB``,
    ``phase_lower_deg``, ``phase_upper_deg`` (arrays) that the added dynamics H_hos/H_loes must
    lie between (see :data:`MUAD` for the sources and their confidence)."""
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise LoesError(f"omega = {omega!r}; expected positive finite frequencies [rad/s]")
    s = 1j * w
    out = {}
    for key in ("gain_upper", "gain_lower", "phase_upper", "phase_lower"):
        e = MUAD[key]
        h = np.polyval(e["num"], s) / np.polyval(e["den"], s)
        if key.startswith("gain"):
            out[key + "_dB"] = 20.0 * np.log10(np.abs(h))
        else:   # angle in (-180, 180] of the rational part, plus the pure delay (or lead) -tau w
            out[key + "_deg"] = np.angle(h) * RAD2DEG - e["delay"] * w * RAD2DEG
    return out


def muad_check(omega, gain_hos_db, phase_hos_deg, gain_loes_db, phase_loes_deg) -> dict:
    """Whether the added dynamics (HOS minus LOES, in dB and deg) stay inside the MUAD envelopes.

    Returns ``inside`` (bool), ``n_outside`` (frequencies outside either envelope), the worst
    excursions ``gain_excess_dB`` / ``phase_excess_deg`` (how far outside, 0 when inside) and the
    frequency of each, ``omega_range``, and ``source``. Inputs are equal-length 1-D arrays.
    """
    arrs = [np.atleast_1d(np.asarray(x, dtype=float)) for x in
            (omega, gain_hos_db, phase_hos_deg, gain_loes_db, phase_loes_deg)]
    if len({a.shape for a in arrs}) != 1 or arrs[0].ndim != 1 or arrs[0].size == 0:
        raise LoesError(f"MUAD check: arrays of shapes {[a.shape for a in arrs]}; expected equal 1-D")
    w, gh, ph, gl, pl = arrs
    b = muad_bounds(w)
    dg, dp = gh - gl, ph - pl
    eg = np.maximum(dg - b["gain_upper_dB"], b["gain_lower_dB"] - dg).clip(min=0.0)
    ep = np.maximum(dp - b["phase_upper_deg"], b["phase_lower_deg"] - dp).clip(min=0.0)
    ig, ip = int(np.argmax(eg)), int(np.argmax(ep))
    return {"inside": bool(not np.any(eg > 0) and not np.any(ep > 0)),
            "n_outside": int(np.count_nonzero((eg > 0) | (ep > 0))), "n_points": int(w.size),
            "gain_excess_dB": float(eg[ig]), "gain_excess_at": float(w[ig]),
            "phase_excess_deg": float(ep[ip]), "phase_excess_at": float(w[ip]),
            "omega_range": [float(w[0]), float(w[-1])], "source": MUAD["source"]}


def _unwrap_deg(h, anchor=None):
    ph = np.unwrap(np.angle(h)) * RAD2DEG
    if anchor is not None:
        ph = ph + 360.0 * np.round((anchor - ph[0]) / 360.0)
    return ph


# ============================================================================ fitting

@dataclass
class LoesFit:
    """One equivalent-system fit.

    Attributes
    ----------
    form : str
        Form name (:data:`FORMS`; ``"pitch_nz"`` for the joint fit).
    params : dict
        Fitted parameters (SI: rad/s, 1/s, s; ``K`` [output/input]; joint fit: ``K_n``,
        ``tau_n``) plus derived ones (``T_theta2``, ``tau_R``, ...).
    mismatch : float
        Cost at the optimum [-] (joint fit: mean of the two channels, as Regan's LoesCost.m).
    mismatch_channels : dict
        Mismatch per channel.
    omega : ndarray
        Fit frequencies [rad/s].
    hos, loes : dict of channel -> complex ndarray
        High- and low-order responses at ``omega``.
    fixed : dict
        Parameters held fixed during the fit.
    """

    form: str
    params: dict
    mismatch: float
    mismatch_channels: dict
    omega: np.ndarray
    hos: dict
    loes: dict
    fixed: dict = field(default_factory=dict)
    starts: int = 0
    phase_weight: float = PHASE_WEIGHT
    formula: str = ""

    @property
    def poles(self) -> dict:
        """Roots [1/s] of each quadratic factor (``sp``, ``p``, ``d``) and first-order pole."""
        out = {}
        for tag in _QUAD_NAMES:
            if "a0_" + tag in self.params:
                out[tag] = [complex(r) for r in np.roots([1.0, self.params["a1_" + tag], self.params["a0_" + tag]])]
        for k in ("inv_tau_R", "inv_T_S", "inv_T_r"):
            if k in self.params and k != "inv_T_r":
                out[k[4:]] = [complex(-self.params[k])]
        return out

    @property
    def within_guidance(self) -> bool:
        return self.mismatch <= MISMATCH_GUIDANCE["value"]

    @property
    def verdict(self) -> str:
        g = MISMATCH_GUIDANCE["value"]
        if self.within_guidance:
            return f"mismatch {self.mismatch:.3g} <= {g:g} (unverified guidance): the equivalent system may be used"
        return (f"POOR FIT: mismatch {self.mismatch:.3g} > {g:g} (unverified guidance): the equivalent "
                "parameters do not represent this response and must not be graded as if they did")

    def bode(self, channel=None):
        """(omega, gain_hos_dB, phase_hos_deg, gain_loes_dB, phase_loes_deg) of a channel."""
        ch = channel or next(iter(self.hos))
        lo = self.loes[ch]
        ph_lo = _unwrap_deg(lo, anchor=np.angle(lo[0]) * RAD2DEG)
        ph_hi = ph_lo + _phase_difference(self.hos[ch], lo)   # the branch the cost used
        return (self.omega, 20 * np.log10(np.abs(self.hos[ch])), ph_hi,
                20 * np.log10(np.abs(lo)), ph_lo)

    def to_dict(self) -> dict:
        return {
            "form": self.form, "formula": self.formula, "params": dict(self.params),
            "mismatch": self.mismatch, "mismatch_channels": dict(self.mismatch_channels),
            "mismatch_guidance": MISMATCH_GUIDANCE["value"],
            "mismatch_guidance_source": MISMATCH_GUIDANCE["source"],
            "within_guidance": self.within_guidance, "verdict": self.verdict,
            "phase_weight": self.phase_weight, "fixed": dict(self.fixed),
            "omega_range": [float(self.omega[0]), float(self.omega[-1])], "n_points": int(self.omega.size),
            "starts": self.starts,
            "poles": {k: [[z.real, z.imag] for z in v] for k, v in self.poles.items()},
        }


_QUAD_NAMES = {"sp": ("zeta_sp", "omega_sp"), "p": ("zeta_p", "omega_p"), "d": ("zeta_d", "omega_d")}


def _derived(params):
    p = {k: float(v) for k, v in params.items()}
    for tag, (zn, wn) in _QUAD_NAMES.items():
        if "a0_" + tag in p:
            a1, a0 = p["a1_" + tag], p["a0_" + tag]
            if a0 > 0:
                p[wn] = math.sqrt(a0)
                p[zn] = a1 / (2.0 * p[wn])
            else:               # two real roots of opposite sign (or one at 0): no zeta, omega
                p[wn] = math.nan
                p[zn] = math.nan
    for inv, name in (("inv_T_theta2", "T_theta2"), ("inv_tau_R", "tau_R"), ("inv_T_S", "T_S"),
                      ("inv_T_r", "T_r")):
        if inv in p:
            p[name] = 1.0 / p[inv] if p[inv] != 0 else math.inf
    if "tau" in p:
        p["tau_e"] = p["tau"]
    return p


def _channels(system, omega, channels, delay):
    """[(name, omega, h)] for each (input, output) channel spec."""
    out = []
    for name, spec in channels:
        sysx, inp, outp = spec
        w, h = frequency_response(sysx, omega, input=inp, output=outp, delay=delay)
        out.append((name, w, h))
    return out


def _restrict(w, h, w_min, w_max):
    keep = (w >= w_min * (1 - 1e-12)) & (w <= w_max * (1 + 1e-12))
    if keep.sum() < 5:
        raise LoesError(f"only {int(keep.sum())} response points inside {w_min}..{w_max} rad/s; need >= 5")
    return w[keep], h[keep]


def _problem(models, data, fixed, phase_weight):
    """The least-squares problem of :func:`_solve`: free parameter names and bounds, the residual
    ``resid(x, signs)`` (gains eliminated in closed form) and its analytic Jacobian ``jac(x, signs)``."""
    # free parameter list (ordered, unique), their bounds
    names, bounds = [], []
    for _, form, _, pmap in models:
        f = FORMS[form]
        for pn, b in zip(f.params, f.bounds):
            key = pmap.get(pn, pn)
            if key not in names and key not in fixed:
                names.append(key)
                bounds.append(b)
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])

    def unpack(x):
        vals = dict(fixed)
        vals.update(dict(zip(names, x)))
        return vals

    def channel_params(vals, pmap, form):
        return {pn: vals[pmap.get(pn, pn)] for pn in FORMS[form].params}

    def shapes(vals):
        return {ch: FORMS[form].response(channel_params(vals, pmap, form), 1j * data[ch][0])
                for ch, form, _, pmap in models}

    log_h = {ch: np.log10(np.abs(data[ch][1])) for ch, _, _, _ in models}  # fixed data: once, not per call

    def gains(vals, shp, signs):
        # optimal log-gain for given shapes: mean dB difference (exact LS minimiser of the gain term)
        g = {}
        for (ch, _, gk, _), sg in zip(models, signs):
            g[gk] = sg * 10 ** (np.mean(log_h[ch] - np.log10(np.abs(shp[ch]))))
        return g

    def resid(x, signs):
        vals = unpack(x)
        shp = shapes(vals)
        g = gains(vals, shp, signs)
        r = []
        for ch, _, gk, _ in models:
            w, h = data[ch]
            r.append(_residual(h, g[gk] * shp[ch], w.size, phase_weight) / math.sqrt(len(models)))
        return np.concatenate(r)

    # analytic Jacobian: columns of the free parameters, rows as the residual (channel by channel)
    col = {k: i for i, k in enumerate(names)}
    jscale = [(math.sqrt(20.0 / data[ch][0].size) / math.sqrt(len(models)), data[ch][0].size)
              for ch, _, _, _ in models]

    kg = 20.0 / math.log(10.0)
    kp = math.sqrt(phase_weight) * RAD2DEG

    def jac(x, signs):
        vals = unpack(x)
        blocks = []
        for (ch, form, _, pmap), (scale, n) in zip(models, jscale):
            D = np.zeros((n, len(names)), dtype=complex)      # d ln S / d p, one column per free parameter
            for pn, d in _dlog_response(form, channel_params(vals, pmap, form), 1j * data[ch][0]).items():
                key = pmap.get(pn, pn)
                if key in col:
                    D[:, col[key]] += d
            # gain eliminated: r_g = 20 log10|h/S| - mean(...), so d r_g = -(20/ln 10)(Re d ln S - mean);
            # the phase unwrapping and branch are locally constant: d r_p = -sqrt(W_p) (180/pi) Im d ln S
            Dr = D.real
            blocks.append(np.concatenate([(-scale * kg) * (Dr - np.add.reduce(Dr, axis=0) / n), (-scale * kp) * D.imag]))
        return np.concatenate(blocks)
    sdat = [(FORMS[form].response, [(pn, pmap.get(pn, pn)) for pn in FORMS[form].params], 1j * data[ch][0],
             data[ch][1], log_h[ch], 20.0 * sc, sc * math.sqrt(phase_weight) * RAD2DEG)
            for (ch, form, _, pmap), (sc, _) in zip(models, jscale)]

    def resid_fast(x, signs):
        """``resid`` with each channel's ratio H_hos / H_loes formed once (equal to round-off; tests compare)."""
        vals = unpack(x)
        parts = []
        for (response, keys, s, h, lh, kgain, kphase), sg in zip(sdat, signs):
            S = response({pn: vals[key] for pn, key in keys}, s)
            # np.add.reduce(.) / n is what np.mean computes (the same pairwise sum, one division), without its
            # argument handling
            n = lh.size
            g = sg * 10 ** (np.add.reduce(lh - np.log10(np.abs(S))) / n)
            ratio = h / (g * S)
            d = _unwrap(np.angle(ratio))
            parts.append(kgain * np.log10(np.abs(ratio)))
            parts.append(kphase * (d - 2.0 * math.pi * np.round((np.add.reduce(d) / n) / (2.0 * math.pi))))
        return np.concatenate(parts)

    if not _PLANNED:
        return dict(names=names, lo=lo, hi=hi, unpack=unpack, shapes=shapes, gains=gains, resid=resid, jac=jac,
                    log_h=log_h, channel_params=channel_params, resid_fast=resid_fast)

    # session 6 (helper "loes"): the same residual and Jacobian, bit for bit (tests compare them with resid_fast /
    # jac above, the reference), from a plan made once per problem: each channel's factors with their parameter
    # keys and Jacobian columns, s^2 and -s formed once (the same products), the response called with the values
    # themselves where the channel's keys are the form's own names, and the phase unwrapped without its
    # correction pass where no step reaches pi (the correction is then +0.0 everywhere)
    own = [all(pn == key for pn, key in keys) for _, keys, *_ in sdat]
    plan = []
    for (ch, form, _, pmap), (sc, n) in zip(models, jscale):
        s = 1j * data[ch][0]
        facs = []
        for fac in _FACTORS[form]:
            if fac[0] == "lin":
                key = pmap.get(fac[1], fac[1])
                if key in col:
                    facs.append((0, key, fac[2], col[key]))
            elif fac[0] == "quad":
                (k1, k0), e = fac[1], fac[2]
                key1, key0 = pmap.get(k1, k1), pmap.get(k0, k0)
                if key1 in col or key0 in col:
                    facs.append((1, (key1, key0), e, (col.get(key1), col.get(key0))))
            else:
                key = pmap.get(fac[1], fac[1])
                if key in col:
                    facs.append((2, key, None, col[key]))
        plan.append((s, s * s, -s, facs, -sc * kg, -sc * kp, n))
    m_free = len(names)

    def resid_planned(x, signs):
        vals = dict(fixed)
        vals.update(zip(names, x))
        parts = []
        for (response, keys, s, h, lh, kgain, kphase), sg, mine in zip(sdat, signs, own):
            S = response(vals if mine else {pn: vals[key] for pn, key in keys}, s)
            n = lh.size
            g = sg * 10 ** (np.add.reduce(lh - np.log10(np.abs(S))) / n)
            ratio = h / (g * S)
            d = _unwrap_planned(np.angle(ratio))
            parts.append(kgain * np.log10(np.abs(ratio)))
            parts.append(kphase * (d - 2.0 * math.pi * np.round((np.add.reduce(d) / n) / (2.0 * math.pi))))
        return np.concatenate(parts)

    def jac_planned(x, signs):
        vals = dict(fixed)
        vals.update(zip(names, x))
        blocks = []
        for s, s2, ms, facs, cg, cp, n in plan:
            D = np.zeros((n, m_free), dtype=complex)
            for kind, key, e, c in facs:
                if kind == 0:
                    D[:, c] += e / (s + vals[key])
                elif kind == 1:
                    inv = e / (s2 + vals[key[0]] * s + vals[key[1]])
                    if c[0] is not None:
                        D[:, c[0]] += s * inv
                    if c[1] is not None:
                        D[:, c[1]] += inv
                else:
                    D[:, c] += ms
            Dr = D.real
            blocks.append(np.concatenate([cg * (Dr - np.add.reduce(Dr, axis=0) / n), cp * D.imag]))
        return np.concatenate(blocks)

    return dict(names=names, lo=lo, hi=hi, unpack=unpack, shapes=shapes, gains=gains, resid=resid, jac=jac_planned,
                log_h=log_h, channel_params=channel_params, resid_fast=resid_planned, resid_fast_ref=resid_fast,
                jac_ref=jac)


#: The residual and Jacobian of the fits from a plan made once per problem (``_problem``: the same arrays bit
#: for bit as its ``resid_fast`` / ``jac``, kept as ``resid_fast_ref`` / ``jac_ref``); False = those.
_PLANNED = True


def _unwrap_planned(p):
    """:func:`_unwrap` bit for bit: where no step between neighbours reaches pi its correction is +0.0 everywhere
    (``up[1:] = p[1:] + 0.0``), without forming it."""
    dd = p[1:] - p[:-1]
    if (np.abs(dd) < math.pi).all():
        up = p + 0.0
        up[0] = p[0]
        return up
    return _unwrap(p)


def _unwrap(p):
    """``numpy.unwrap`` of a 1-D phase [rad] (period 2 pi, discont pi): the same operations, without its
    generic argument handling (called once per residual)."""
    dd = p[1:] - p[:-1]
    ddmod = np.mod(dd + math.pi, 2.0 * math.pi) - math.pi
    ddmod[(ddmod == -math.pi) & (dd > 0)] = math.pi
    corr = ddmod - dd
    corr[np.abs(dd) < math.pi] = 0.0
    up = p.copy()
    up[1:] = p[1:] + np.cumsum(corr)
    return up


#: The fits use the analytic Jacobian of the residual and rank their starts in one batched evaluation;
#: False = the reference path (2-point finite differences, one residual per start), kept for tests.
_ANALYTIC = True


#: A start whose iterate comes to a point an earlier start passed through or ended at (every parameter within
#: :data:`JOIN_RTOL` of it, relative, with the floor :data:`JOIN_FLOOR`), at no lower cost, is stopped there: from
#: there it goes where that start went (to the optimiser's tolerance), which is already counted. False = every
#: start run to its end (the reference). Measured on the 18 bundled cases' pilot loops (100 fits, 820 starts, all
#: run to their ends): every start this rule stops ended, run on, within 8e-14 relative of the cost of the start
#: it joined, and the best cost of every fit moved by at most 1.2e-14 relative (the same optimum, reached from
#: another start: its parameters agree to the optimiser's tolerance on a flat optimum, up to 1.5e-7).
_JOIN = True
#: Relative distance of every parameter from an earlier start's point at which a start is taken to have joined it [-]
#: (session 5, the same 820 starts: with 0.05 no start would be stopped wrongly either; with 0.1, one that would have
#: ended 75 % lower than the start it came near). Session 6 measured a looser rule (0.02, and also near the segment
#: between two consecutive iterates of an earlier start: the same winning start in all 97 fits of the 18 bundled
#: designs, 11 % fewer residual evaluations, ~0.4 CPU-s per campaign; benchmarks/results/command-path.md) and did not
#: take it: that saving does not pay for a looser stop on aircraft nobody has run every start of.
JOIN_RTOL = 1.0e-2
#: Floor of the parameter scale in :data:`JOIN_RTOL` (a parameter near 0, a delay at its bound) [its unit].
JOIN_FLOOR = 1.0e-2
#: The join test screens the earlier points by the first parameter before testing all (the same decisions;
#: False = every point tested in every parameter, the reference).
_JOIN_SCREEN = True


class _Path:
    """The iterates ``(x, f.f)`` of the starts of one gain-sign set run to their end, and the callback of
    ``least_squares`` that records a start's iterates and stops it (StopIteration: status -2) once it joins one
    of them (see :data:`_JOIN`). The callback only reads the iterate: the steps up to there are those without it."""

    def __init__(self, n):
        self.P = np.zeros((0, n))
        self.C = np.zeros(0)
        self._screen = _JOIN_SCREEN

    def callback(self, join: bool):
        xs, cs = [], []
        P, C = self.P, self.C * (1.0 - 1e-12)
        thr = JOIN_RTOL * np.maximum(np.abs(P), JOIN_FLOOR)
        # the first parameter screens the points: a point whose interval of the first parameter (widened by 1e-12
        # relative against round-off) does not hold the iterate's first parameter, or whose cost is lower, cannot
        # pass the full test; the points left are tested in every parameter as without the screen (the same
        # decisions; False = every point tested in full, the reference; tests compare)
        screen = self._screen
        if screen:
            P0, t0 = P[:, 0], thr[:, 0]
            m0 = 1e-12 * (np.abs(P0) + t0) + 1e-300
            L, H = P0 - t0 - m0, P0 + t0 + m0
            c_min = C.min() if C.size else math.inf

        def cb(intermediate_result):
            x, c = intermediate_result.x, 2.0 * intermediate_result.cost
            xs.append(x.copy())
            cs.append(c)
            if not join:
                return
            if screen:
                if c >= c_min:
                    x0 = x[0]
                    rows = np.flatnonzero((L <= x0) & (x0 <= H) & (c >= C))
                    if rows.size and (np.abs(x[None, :] - P[rows]) <= thr[rows]).all(axis=1).any():
                        raise StopIteration
                return
            if C.size and ((np.abs(x[None, :] - P) <= thr).all(axis=1) & (c >= C)).any():
                raise StopIteration
        cb.points = (xs, cs)
        return cb

    def add(self, cb, x_end, cost_end):
        xs, cs = cb.points
        self.P = np.vstack([self.P] + [np.asarray(xs).reshape(-1, self.P.shape[1])] + [x_end[None, :]])
        self.C = np.concatenate([self.C, np.asarray(cs, dtype=float), [cost_end]])


def _solve(models, data, fixed, phase_weight, max_starts=None, seeds=(), analytic=None, join=None):
    """Generic multi-start least squares.

    models: list of (channel name, form, gain key, shared/own parameter mapping)
    data: dict channel -> (omega, h)
    analytic: analytic Jacobian and batched start ranking (default :data:`_ANALYTIC`); False = the
    reference path (finite-difference Jacobian, starts ranked one residual at a time).
    join: stop a start at an earlier start's end point (default :data:`_JOIN`, with the analytic path).
    Returns best (params dict, cost, n_starts).
    """
    analytic = _ANALYTIC if analytic is None else analytic
    join = (_JOIN if join is None else join) and analytic
    paths = {}    # gain signs -> _Path of the starts run to their end (each sign set is its own problem)
    prob = _problem(models, data, fixed, phase_weight)
    names, lo, hi, unpack, shapes, gains, resid, jac, log_h = (
        prob[k] for k in ("names", "lo", "hi", "unpack", "shapes", "gains", "resid", "jac", "log_h"))
    starts = _start_points(models, names, lo, hi, seeds, batched=analytic)
    sign_sets = list(itertools.product((1.0, -1.0), repeat=len(models)))
    # rank starts by their initial cost, optimise the most promising ones
    n_opt = max_starts or min(len(starts) * len(sign_sets), 24)   # starts optimised, the best-ranked first
    if analytic and starts and names:
        costs = _start_costs(models, data, log_h, fixed, names, np.array(starts), sign_sets, phase_weight)
        flat, n_sg = costs.ravel(), len(sign_sets)
        if _PLANNED and not np.isnan(flat).any():
            # the first n_opt of the list below after its stable sort (np.argsort's stable sort orders non-NaN
            # floats as Python's sort does, ties in list order), without forming the rest
            order = np.argsort(flat, kind="stable")[:n_opt]
            ranked = [(flat[k], tuple(starts[k // n_sg]), sign_sets[k % n_sg]) for k in order.tolist()]
        else:
            ranked = [(costs[i, j], tuple(x0), signs) for i, x0 in enumerate(starts)
                      for j, signs in enumerate(sign_sets)]
    else:
        ranked = []
        for x0 in starts:
            for signs in sign_sets:
                r = resid(x0, signs)
                ranked.append((float(r @ r), tuple(x0), signs))
    ranked.sort(key=lambda t: t[0])

    best = None
    n_run = 0
    for _, x0, signs in ranked[:n_opt]:
        n_run += 1
        if not names:
            sol_x, cost = np.array([]), float(resid(np.array([]), signs) @ resid(np.array([]), signs))
        else:
            from scipy import optimize  # lazily: `fbwhq analyse` does not fit LOES (issue 16 startup)

            if join:
                path = paths.setdefault(signs, _Path(len(names)))
                cb = path.callback(join=bool(path.C.size))
            else:
                cb = None
            sol = optimize.least_squares(prob["resid_fast"] if analytic else resid, np.array(x0),
                                         jac=jac if analytic else "2-point", args=(signs,),
                                         bounds=(lo, hi), x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14,
                                         max_nfev=2000, callback=cb)
            if sol.status == -2:     # joined an earlier start's path: it ends where that one did (see _JOIN)
                continue
            sol_x, cost = sol.x, float(sol.fun @ sol.fun)
            if join:
                path.add(cb, sol_x, cost)
        if best is None or cost < best[1]:
            best = (sol_x, cost, signs)
        if best[1] < 1e-20:          # an exact fit: no other start can improve on it
            break
    sol_x, cost, signs = best
    vals = unpack(sol_x)
    shp = shapes(vals)
    vals.update(gains(vals, shp, signs))
    return vals, cost, n_run


def _start_points(models, names, lo, hi, seeds, batched=True):
    """Starting points of :func:`_solve`: the product of each form's starts, merged (shared keys take the
    first), each with every pole seed, clipped into the bounds, de-duplicated (rounded to 1e-9) in order.
    ``batched=False``: one candidate at a time (the reference; tests compare the lists)."""
    # starting points: product of each form's starts, merged (shared keys take the first)
    start_sets = []
    for _, form, _, pmap in models:
        start_sets.append([{pmap.get(k, k): v for k, v in st.items()} for st in FORMS[form].starts()])
    starts, seen = [], set()

    def merged():  # every form's starts combined (shared keys take the first), each with every pole seed
        for combo in itertools.product(*start_sets):
            st = {}
            for d in combo:
                for k, v in d.items():
                    st.setdefault(k, v)
            for seed in [{}] + list(seeds):
                yield {**st, **seed}

    if batched and names:
        # the same candidates as the reference loop below, as arrays: rows = the form starts' product (a row
        # per combination), each followed by its copies with every pole seed written over (a seed's keys
        # win, as {**st, **seed}); clipped and rounded elementwise (the same values), the first occurrence
        # of each rounded row kept, in the order of the loop
        col = {k: i for i, k in enumerate(names)}
        base = []
        for combo in itertools.product(*start_sets):
            st = {}
            for d in combo:
                for k, v in d.items():
                    st.setdefault(k, v)
            base.append([st.get(k, math.nan) for k in names])
        S = np.array(base, dtype=float)
        sd = [{}] + list(seeds)
        M = np.zeros((len(sd), len(names)), dtype=bool)
        V = np.zeros((len(sd), len(names)))
        for i, seed in enumerate(sd):
            for k, v in seed.items():
                if k in col:
                    M[i, col[k]] = True
                    V[i, col[k]] = v
        C = np.where(M[None, :, :], V[None, :, :], S[:, None, :]).reshape(-1, len(names))
        if np.isnan(C).any():      # a parameter with no start value: the loop below says which (KeyError)
            return _start_points(models, names, lo, hi, seeds, batched=False)
        C = np.clip(C, lo + 1e-9, hi - 1e-9)
        R = np.round(C, 9) + 0.0                       # + 0.0: -0.0 -> 0.0, equal rows have equal bytes
        _, first = np.unique(np.ascontiguousarray(R).view(np.dtype((np.void, R.dtype.itemsize * R.shape[1]))),
                             return_index=True)
        starts = [C[i] for i in np.sort(first)]
    else:
        for full in merged():
            x0 = np.clip([full[k] for k in names], lo + 1e-9, hi - 1e-9)
            key = tuple(np.round(x0, 9))
            if key not in seen:
                seen.add(key)
                starts.append(x0)
    return starts


def _start_costs(models, data, log_h, fixed, names, X0, sign_sets, phase_weight):
    """Initial cost of every start (rows of ``X0``) and gain-sign set (columns), all starts at once:
    the same operations as ``resid`` of :func:`_solve` on a stack (its reference loop; tests compare)."""
    vals = dict(fixed)
    vals.update({k: X0[:, i:i + 1] for i, k in enumerate(names)})
    out = np.empty((X0.shape[0], len(sign_sets)))
    shp, mag = {}, {}
    for ch, form, gk, pmap in models:
        prm = {pn: vals[pmap.get(pn, pn)] for pn in FORMS[form].params}
        S = np.broadcast_to(FORMS[form].response(prm, 1j * data[ch][0][None, :]), (X0.shape[0], data[ch][0].size))
        shp[ch] = S
        mag[ch] = 10 ** (np.mean(log_h[ch][None, :] - np.log10(np.abs(S)), axis=1))
    for j, signs in enumerate(sign_sets):
        parts = []
        for (ch, _, _, _), sg in zip(models, signs):
            w, h = data[ch]
            parts.append(_residual_rows(h, (sg * mag[ch])[:, None] * shp[ch], w.size, phase_weight)
                         / math.sqrt(len(models)))
        R = np.concatenate(parts, axis=1)
        if _PLANNED:     # every row's r @ r as one stacked matmul (numpy's dot kernel per row, as r @ r; tests compare)
            out[:, j] = (R[:, None, :] @ R[:, :, None])[:, 0, 0]
        else:
            out[:, j] = [float(r @ r) for r in R]
    return out


def _residual_rows(h_hos, h_loes, n, phase_weight):
    """:func:`_residual` of each row of a stack of low-order responses ``h_loes`` (rows, frequencies)."""
    ratio = h_hos[None, :] / h_loes
    rg = 20.0 * np.log10(np.abs(ratio))
    d = np.unwrap(np.angle(ratio), axis=1)          # the same quotient as the gain's, formed once
    rp = (d - 2.0 * math.pi * np.round(np.mean(d, axis=1, keepdims=True) / (2.0 * math.pi))) * RAD2DEG
    scale = math.sqrt(20.0 / n)
    return np.concatenate([scale * rg, scale * math.sqrt(phase_weight) * rp], axis=1)


def _check_fixed(fixed, allowed):
    fixed = dict(fixed or {})
    for tag, (zn, wn) in _QUAD_NAMES.items():     # zeta/omega given together -> a1/a0
        if zn in fixed or wn in fixed:
            if zn not in fixed or wn not in fixed:
                raise LoesError(f"fix {zn} and {wn} together (got only one of them)")
            z, w = fixed.pop(zn), fixed.pop(wn)
            fixed.update(_zw([(tag, float(z), float(w))]))
    for k, v in fixed.items():
        if k not in allowed:
            raise LoesError(f"fixed parameter {k!r}; expected one of {', '.join(allowed)}")
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise LoesError(f"fixed {k} = {v!r}; expected a finite number")
    return {k: float(v) for k, v in fixed.items()}


#: Pairs of a form's first-order factors that enter its response symmetrically (two numerator zeros, or two
#: poles): the cost cannot tell their labels apart, so which start wins would set them. They are put in one order,
#: the slower (smaller magnitude) first: 1/T_theta1 the phugoid zero before 1/T_theta2, 1/T_b1 before 1/T_b2, the
#: spiral 1/T_S before the roll mode 1/tau_R (as the quadratics: the faster one is the short period), where both
#: values lie inside the other's bounds and neither is held fixed. (Every fit of the 18 bundled designs already had
#: this order; the order had been left to the winning start.)
_SYMMETRIC = {"pitch_phugoid": (("inv_T_theta1", "inv_T_theta2"),),
              "roll_spiral": (("inv_T_S", "inv_tau_R"),), "roll_dutch": (("inv_T_S", "inv_tau_R"),),
              "dutch_roll_full": (("inv_T_b1", "inv_T_b2"), ("inv_T_S", "inv_tau_R"))}


def _order_symmetric(form, vals, fixed):
    bounds = dict(zip(FORMS[form].params, FORMS[form].bounds))
    for a, b in _SYMMETRIC.get(form, ()):
        va, vb = vals[a], vals[b]
        if (a in fixed or b in fixed or abs(va) <= abs(vb) or not bounds[a][0] <= vb <= bounds[a][1]
                or not bounds[b][0] <= va <= bounds[b][1]):
            continue
        vals[a], vals[b] = vb, va


def fit_loes(system, form: str = "pitch", *, input=0, output=0, omega=None,
             n_points: int = N_POINTS, w_min: float = W_MIN, w_max: float = W_MAX,
             delay: float = 0.0, fixed: Mapping[str, float] | None = None,
             phase_weight: float = PHASE_WEIGHT, spiral: bool = False, zero: bool | None = None,
             phugoid: bool = False, max_starts: int | None = None) -> LoesFit:
    """Fit one low-order form to one channel of a high-order system.

    Parameters
    ----------
    system, input, output, delay
        The high-order channel (see :func:`frequency_response`).
    form : {"pitch", "nz", "roll", "dutch_roll"}
        Low-order form. ``roll`` with ``spiral=True`` adds the spiral pole; ``dutch_roll``
        with ``zero=True`` (for r/F_rp) adds a numerator zero ``1/T_r``; ``pitch`` with
        ``phugoid=True`` adds the phugoid pair and the zero ``1/T_theta1``.
    omega : array_like, optional
        Fit frequencies [rad/s]; default ``n_points`` log-spaced over ``w_min..w_max``.
    fixed : dict, optional
        Parameters held at given values (e.g. ``{"inv_T_theta2": 1.2}`` from the airframe, or
        ``{"tau": 0.0}``).
    phase_weight : float
        Weight of the phase term [dB^2/deg^2] (default 0.01745).

    Returns
    -------
    LoesFit
    """
    if form == "roll" and spiral:
        form = "roll_spiral"
    if form == "pitch" and phugoid:
        form = "pitch_phugoid"
    if form == "dutch_roll" and zero:
        form = "dutch_roll_zero"
    f = _form(form)
    fixed = _check_fixed(fixed, f.params)
    if not (isinstance(phase_weight, (int, float)) and phase_weight >= 0):
        raise LoesError(f"phase_weight = {phase_weight!r}; expected a number >= 0")
    grid = default_frequencies(n_points, w_min, w_max) if omega is None else omega
    w, h = frequency_response(system, grid, input=input, output=output, delay=delay)
    w, h = _restrict(w, h, w_min, w_max)
    ch = "y"
    seeds = () if _is_data(system) else _pole_seeds(np.linalg.eigvals(_abcd(system, input, output)[0]), f)
    vals, cost, n = _solve([(ch, form, "K", {})], {ch: (w, h)}, fixed, phase_weight, max_starts, seeds)
    if form == "pitch_phugoid" and abs(vals["a0_p"]) > abs(vals["a0_sp"]) and not fixed:
        # the form is symmetric in its two quadratics: the faster one is the short period
        for k in ("a1", "a0"):
            vals[k + "_p"], vals[k + "_sp"] = vals[k + "_sp"], vals[k + "_p"]
    _order_symmetric(form, vals, fixed)
    lo = loes_response(form, vals, w)
    m = mismatch(h, lo, phase_weight=phase_weight)
    return LoesFit(form=form, params=_derived(vals), mismatch=m, mismatch_channels={ch: m}, omega=w,
                   hos={ch: h}, loes={ch: lo}, fixed=fixed, starts=n, phase_weight=phase_weight,
                   formula=f.doc)


def fit_pitch_nz(q_system, nz_system, *, q_input=0, q_output=0, nz_input=0, nz_output=0,
                 omega=None, n_points: int = N_POINTS, w_min: float = W_MIN, w_max: float = W_MAX,
                 delay: float = 0.0, same_delay: bool = False, fixed: Mapping[str, float] | None = None,
                 phase_weight: float = PHASE_WEIGHT, max_starts: int | None = None) -> LoesFit:
    """Joint fit of q/F and nz/F with a shared short period (MIL-STD-1797A practice).

    The pitch channel has ``K``, ``inv_T_theta2``, ``tau``; the normal-acceleration channel
    ``K_n`` and its own delay ``tau_n`` (``same_delay=True``: one delay for both). The cost is
    the mean of the two channels' mismatches (C. Regan, LoesCost.m: ``(cost1 + cost2)/2``).
    ``same_delay`` defaults to False because the source text that says which MIL-STD-1797A
    prescribes could not be read in this work.
    """
    allowed = ("inv_T_theta2", "a1_sp", "a0_sp", "tau", "tau_n")
    fixed = _check_fixed(fixed, allowed)
    grid = default_frequencies(n_points, w_min, w_max) if omega is None else omega
    wq, hq = _restrict(*frequency_response(q_system, grid, input=q_input, output=q_output, delay=delay), w_min, w_max)
    wn, hn = _restrict(*frequency_response(nz_system, grid, input=nz_input, output=nz_output, delay=delay), w_min, w_max)
    nz_map = {} if same_delay else {"tau": "tau_n"}
    models = [("q", "pitch", "K", {}), ("nz", "nz", "K_n", nz_map)]
    seeds = () if _is_data(q_system) else _pole_seeds(np.linalg.eigvals(_abcd(q_system, q_input, q_output)[0]),
                                                        FORMS["pitch"])
    vals, cost, n = _solve(models, {"q": (wq, hq), "nz": (wn, hn)}, fixed, phase_weight, max_starts, seeds)
    if same_delay:
        vals["tau_n"] = vals["tau"]
    lq = loes_response("pitch", vals, wq)
    ln_params = {"K": vals["K_n"], "a1_sp": vals["a1_sp"], "a0_sp": vals["a0_sp"], "tau": vals["tau_n"]}
    ln = loes_response("nz", ln_params, wn)
    mq = mismatch(hq, lq, phase_weight=phase_weight)
    mn = mismatch(hn, ln, phase_weight=phase_weight)
    if wq.shape != wn.shape or not np.allclose(wq, wn):
        raise LoesError("q and nz responses must share their frequencies for a joint fit")
    return LoesFit(form="pitch_nz", params=_derived(vals), mismatch=0.5 * (mq + mn),
                   mismatch_channels={"q": mq, "nz": mn}, omega=wq, hos={"q": hq, "nz": hn},
                   loes={"q": lq, "nz": ln}, fixed=fixed, starts=n, phase_weight=phase_weight,
                   formula=FORMS["pitch"].doc + "; " + FORMS["nz"].doc.replace("tau", "tau_n"))


# ============================================================================ model channels

#: Outputs derived from the states of an airframe model, beside the states themselves.
DERIVED_OUTPUTS = {
    "alpha": "w / U0 [rad] (small-perturbation angle of attack)",
    "beta": "v / U0 [rad] (small-perturbation sideslip)",
    "nz": "(U0 q - w_dot) / g [g] = (U0/g)(q - alpha_dot): normal load factor at the c.g., positive "
          "nose-up/upwards, flight-path-rate approximation (gravity-perturbation terms of w_dot, "
          "-g sin(theta0) theta, are left inside w_dot)",
}


def model_channel(A, B, states: Sequence[str], inputs: Sequence[str], speed: float, input, output):
    """(A, B, C, D) (one input column, one output row) of ``input -> output`` of an airframe model.

    ``output`` is a state name or one of :data:`DERIVED_OUTPUTS`; ``speed`` = U0 [m/s].
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], len(inputs))
    states = list(states)
    i = _index(list(inputs), input, "input")
    b = B[:, i]
    n = len(states)
    c = np.zeros(n)
    d = 0.0
    def pack(c, d):
        return A, b.reshape(-1, 1), np.asarray(c, float).reshape(1, -1), np.array([[float(d)]])

    if output in states:
        c[states.index(output)] = 1.0
        return pack(c, d)
    if output not in DERIVED_OUTPUTS:
        raise LoesError(f"output {output!r}; expected a state ({', '.join(states)}) or one of "
                        f"{', '.join(DERIVED_OUTPUTS)}")
    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
        raise LoesError(f"speed U0 = {speed!r} m/s; expected a positive number to form {output!r}")
    need = {"alpha": ("w",), "beta": ("v",), "nz": ("w", "q")}[output]
    missing = [x for x in need if x not in states]
    if missing:
        raise LoesError(f"output {output!r} needs state(s) {missing}; the model has {states}")
    if output == "alpha":
        c[states.index("w")] = 1.0 / speed
    elif output == "beta":
        c[states.index("v")] = 1.0 / speed
    else:
        kw, kq = states.index("w"), states.index("q")
        c = -A[kw, :].copy()
        c[kq] += speed
        c /= G0
        d = -float(b[kw]) / G0
    return pack(c, d)


# ============================================================================ bandwidth

@dataclass
class BandwidthResult:
    """Pitch-attitude bandwidth and phase delay (MIL-STD-1797A 4.2.1.2, Appendix A section D).

    ``omega_bw_phase``: frequency where the attitude phase is -135 deg; ``omega_bw_gain``: the
    frequency where the gain is 6 dB above the gain at ``omega_180`` (gain margin 6 dB); the
    bandwidth is the lower of the two. ``tau_p = -(Phi(2 omega_180) + 180) / (57.3 * 2 omega_180)``
    (phase in degrees). ``None`` with a reason where a crossing does not exist.
    """

    omega_bw: float | None
    omega_bw_gain: float | None
    omega_bw_phase: float | None
    omega_180: float | None
    tau_p: float | None
    gain_180_db: float | None
    sign: float
    limited_by: str | None
    reasons: list = field(default_factory=list)

    def to_dict(self):
        return dataclasses.asdict(self)


#: Largest eigenvector condition number (after balancing) for which :func:`_eig_response` is used.
EIG_COND_MAX = 1.0e6
#: Largest relative difference from the LAPACK solves at the check frequencies for :func:`_eig_response` [-].
EIG_CHECK_RTOL = 1.0e-9
#: Grid values of the bandwidth closer than this to a target (deg or dB) send the grid to the solves.
EIG_GRID_MARGIN = 1.0e-6
#: The bandwidth's dense grid goes through the eigen-decomposition (False: the LAPACK solves, the reference).
_EIG = True


def _eig_response(A, b, c, d, check):
    """``w -> c (j w I - A)^-1 b + d`` through ``A = V diag(lambda) V^-1`` (O(n) per frequency: a sum of
    first-order terms ``(c V)_k (V^-1 b)_k / (j w - lambda_k)``, after a diagonal balancing similarity), or
    None where it cannot be trusted: an eigenvector matrix of condition number above :data:`EIG_COND_MAX`
    (near-defective ``A``), or a response that differs from the LAPACK solves (:func:`_ss_response`) by more
    than :data:`EIG_CHECK_RTOL` relative at the frequencies ``check`` [rad/s]."""
    n = A.shape[0]
    if not n or not (np.all(np.isfinite(A)) and np.all(np.isfinite(b)) and np.all(np.isfinite(c))):
        return None
    # a diagonal similarity (powers of 2, exact) balances the states' scales first: the pilot loops mix
    # m/s, rad and filter states: eigenvector condition numbers ~1e8 unbalanced, ~1e4 balanced
    Ab, (sc, _) = linalg.matrix_balance(A, permute=False, separate=True)
    lam, V = np.linalg.eig(Ab)
    kappa = np.linalg.cond(V)
    if not np.isfinite(kappa) or kappa > EIG_COND_MAX:
        return None
    bb = np.asarray(b, dtype=complex).reshape(-1) / sc
    r = ((np.asarray(c, dtype=float).reshape(-1) * sc) @ V) * np.linalg.solve(V, bb)
    d0 = complex(np.asarray(d).reshape(-1)[0])

    def h(w):
        w = np.atleast_1d(np.asarray(w, dtype=float))
        return (1.0 / (1j * w[:, None] - lam[None, :])) @ r + d0

    check = np.asarray(check, dtype=float)
    ref = _ss_response(A, b, c, d, check)
    if not np.all(np.abs(h(check) - ref) <= EIG_CHECK_RTOL * np.abs(ref)):
        return None
    return h


def _callable(system, input, output, delay, rate, check=None):
    """``h(w)`` of the channel by LAPACK solves, and (``check`` given) ``h_grid(w)`` for dense grids by the
    eigen-decomposition where :func:`_eig_response` trusts it (else None)."""
    if _is_data(system):
        raise LoesError("bandwidth needs a system that can be evaluated at any frequency, not (omega, response) data")
    A, b, c, d = _abcd(system, input, output)

    def wrap(resp):
        def h(w):
            w = np.atleast_1d(np.asarray(w, dtype=float))
            r = resp(w) * np.exp(-1j * w * delay)
            return r / (1j * w) if rate else r
        return h
    h = wrap(lambda w: _ss_response(A, b, c, d, w))
    if check is None:
        return h
    fast = _eig_response(A, b, c, d, check)
    return h, (wrap(fast) if fast is not None else None)


def pitch_bandwidth(system, *, input=0, output=0, delay: float = 0.0, rate: bool = False,
                    sign: float | str = "auto", w_min: float = 0.01, w_max: float = 100.0,
                    n_grid: int = 4000, eig: bool | None = None) -> BandwidthResult:
    """Pitch-attitude bandwidth and phase delay of theta/F (or q/F with ``rate=True``).

    ``sign="auto"`` flips the response so a positive pilot input gives a positive attitude
    (wrapped phase at 1 rad/s in (-180, 0] deg); pass ``sign=1`` or ``-1`` to force it. The
    phase is unwrapped continuously from ``w_min`` and put on the branch that is in (-180, 0]
    at 1 rad/s (for rate=False; the attitude phase of a conventional aircraft is near -90..-180
    there). Crossings are located on a dense log grid and refined with Brent's method.
    """
    h0, h0_grid = _callable(system, input, output, delay, rate, check=(w_min, 1.0, math.sqrt(w_min * w_max), w_max))
    if sign == "auto":
        ph1 = math.degrees(np.angle(h0(1.0)[0]))
        sg = 1.0 if (ph1 <= 0.0 or ph1 >= 180.0 - 1e-9) else -1.0   # (-180, 0], -180 included
    elif sign in (1, -1, 1.0, -1.0):
        sg = float(sign)
    else:
        raise LoesError(f"sign = {sign!r}; expected 'auto', 1 or -1")

    def h(w):
        return sg * h0(w)

    grid = np.logspace(math.log10(w_min), math.log10(w_max), n_grid)
    # the dense grid only brackets the crossings (every value at a crossing, the phase at any frequency and
    # the gains come from the LAPACK solves; phase_at adds the grid's exact angle back): the eigen-
    # decomposition response there, unless a grid value lies within EIG_GRID_MARGIN of a target (a bracket
    # its error could move) or it is not trusted; then the solves (the reference, eig=False)
    use_fast = bool((eig if eig is not None else _EIG) and h0_grid is not None)
    k1 = np.searchsorted(grid, 1.0)
    ref = math.degrees(np.angle(h(grid[k1])[0]))
    ref = ref - 360.0 if ref > 1e-9 else ref

    def phase_at(w):
        j = int(np.clip(np.searchsorted(grid, w), 1, len(grid) - 1))
        return ph[j] + math.degrees(np.angle(h(w)[0] / hg[j]))

    def crossing(values, target, fun):
        idx = np.nonzero((values[:-1] - target) * (values[1:] - target) <= 0)[0]
        if idx.size == 0:
            return None
        j = int(idx[0])
        if values[j] == target:
            return float(grid[j])
        from scipy import optimize

        return float(optimize.brentq(lambda w: fun(w) - target, grid[j], grid[j + 1], xtol=1e-14, rtol=1e-14))

    def near(values, target):
        return bool(np.any(np.abs(values - target) < EIG_GRID_MARGIN))

    while True:
        hg = sg * h0_grid(grid) if use_fast else h(grid)
        ph = np.unwrap(np.angle(hg)) * RAD2DEG
        ph = ph + 360.0 * np.round((ref - ph[k1]) / 360.0)
        if use_fast and (near(ph, -135.0) or near(ph, -180.0)):
            use_fast = False
            continue
        reasons = []
        w135 = crossing(ph, -135.0, phase_at)
        if w135 is None:
            reasons.append(f"phase never reaches -135 deg between {w_min} and {w_max} rad/s")
        w180 = crossing(ph, -180.0, phase_at)
        wgain = g180 = taup = None
        if w180 is None:
            reasons.append(f"phase never reaches -180 deg between {w_min} and {w_max} rad/s: "
                           "no gain-margin bandwidth, no phase delay")
        else:
            g180 = 20 * math.log10(abs(h(w180)[0]))
            gdb = 20 * np.log10(np.abs(hg))
            below = grid <= w180
            if use_fast and near(gdb[below], g180 + 6.0):
                use_fast = False
                continue
            wgain = crossing(np.where(below, gdb, -np.inf), g180 + 6.0,
                             lambda w: 20 * math.log10(abs(h(w)[0])))
            if wgain is None:
                reasons.append("gain never 6 dB above its value at omega_180 below omega_180")
            if 2 * w180 <= w_max:
                taup = -(phase_at(2 * w180) + 180.0) / (57.3 * 2 * w180)
            else:
                reasons.append(f"2 omega_180 = {2 * w180:.4g} rad/s beyond the grid ({w_max} rad/s)")
        break
    cands = [(v, n) for v, n in ((wgain, "gain"), (w135, "phase")) if v is not None]
    if cands:
        wbw, lim = min(cands)
    else:
        wbw, lim = None, None
    return BandwidthResult(omega_bw=wbw, omega_bw_gain=wgain, omega_bw_phase=w135, omega_180=w180,
                           tau_p=taup, gain_180_db=g180, sign=sg, limited_by=lim, reasons=reasons)


# ============================================================================ dropback

@dataclass
class DropbackResult:
    """Gibson's pitch-attitude dropback from a held, then released, pitch-rate step.

    Definition as explained by Hendarko (ICAS 2002, paper 533; paraphrased in the secondary
    note cited in ``docs/loes.md``): ``dropback`` [rad] = pitch attitude when the controller is
    released minus the steady attitude afterwards; positive = the attitude drops back, negative
    = it keeps rising (sluggish). For the pitch LOES released in steady state this is
    ``q_ss (T_theta2 - 2 zeta_sp / omega_sp)`` (the first moment of the step response).
    ``dropback_from_peak`` = largest attitude after release minus the steady attitude (>= 0),
    given beside it because some readings of Gibson measure from the peak. ``q_peak`` is the
    largest pitch rate during the hold; ratios are per ``q_ss`` (pitch rate at release).
    """

    q_ss: float
    q_peak: float
    q_peak_ratio: float
    dropback: float
    dropback_ratio: float
    dropback_from_peak: float
    dropback_from_peak_ratio: float
    t_hold: float
    dt: float

    def to_dict(self):
        return {k: float(v) for k, v in dataclasses.asdict(self).items()}


#: Two-state pulses (the pitch LOES) by the recursion on Python floats; False = numpy per sample (reference).
_SCALAR_PULSE = True


def _pulse_2(Ad, bd, c, d, u):
    """q[k] = c x_k + d u_k, x_{k+1} = Ad x_k + bd u_k for two states, on Python floats (the same recursion
    as the numpy loop of :func:`_simulate_pulse`, without a numpy call per sample; equal to round-off)."""
    a00, a01, a10, a11 = (float(v) for v in np.asarray(Ad, dtype=float).ravel())
    b0, b1 = (float(v) for v in np.asarray(bd, dtype=float).ravel())
    c0, c1 = (float(v) for v in np.asarray(c, dtype=float).ravel())
    d = float(d)
    x0 = x1 = 0.0
    out = []
    for uk in u.tolist():
        out.append(c0 * x0 + c1 * x1 + d * uk)
        x0, x1 = a00 * x0 + a01 * x1 + b0 * uk, a10 * x0 + a11 * x1 + b1 * uk
    return np.array(out)


def _simulate_pulse(A, b, c, d, t_hold, t_after, dt, delay=0.0):
    """Exact ZOH simulation of q(t) for a unit input held for t_hold, released, + theta = int q."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A * dt
    M[:n, n] = b * dt
    E = linalg.expm(M)
    Ad, bd = E[:n, :n], E[:n, n]
    nt = int(round((t_hold + t_after + delay) / dt)) + 1
    t = np.arange(nt) * dt
    u = ((t >= delay - 1e-12) & (t < t_hold + delay - 1e-12)).astype(float)
    if n == 2 and _SCALAR_PULSE:
        q = _pulse_2(Ad, bd, c, d, u)
    else:
        x = np.zeros(n)
        q = np.empty(nt)
        for k in range(nt):
            q[k] = c @ x + d * u[k]
            x = Ad @ x + bd * u[k]
    # attitude: trapezoid on the exact samples (refined dt keeps the error O(dt^2))
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (q[1:] + q[:-1]) * dt)])
    return t, u, q, theta


def dropback(system, *, input=0, output=0, t_hold: float = 10.0, t_after: float = 10.0,
             dt: float = 0.002, delay: float = 0.0) -> DropbackResult:
    """Dropback of the pitch-rate channel ``output`` of ``system`` to a held, released step.

    The pitch-rate command step of unit size is held for ``t_hold`` [s] and released; the
    attitude is integrated for ``t_after`` [s] more. The response should be settled at release
    (q_ss = q at release); a sign flip makes q_ss positive.
    """
    if _is_data(system):
        raise LoesError("dropback needs a state-space system, not frequency-response data")
    for name, v in (("t_hold", t_hold), ("t_after", t_after), ("dt", dt)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise LoesError(f"{name} = {v!r} s; expected a positive number")
    A, b, c, d = _abcd(system, input, output)
    t, u, q, th = _simulate_pulse(A, b, c, d, t_hold, t_after, dt, delay)
    k_rel = int(round((t_hold + delay) / dt))
    q_ss = q[k_rel - 1]
    if q_ss == 0 or not math.isfinite(q_ss):
        raise LoesError(f"pitch rate at release is {q_ss!r}; no dropback can be defined")
    sg = math.copysign(1.0, q_ss)
    q, th, q_ss = q * sg, th * sg, abs(q_ss)
    th_rel, th_fin = th[k_rel], th[-1]
    db = th_rel - th_fin
    db_peak = th[k_rel:].max() - th_fin
    q_peak = q[:k_rel].max()
    return DropbackResult(q_ss=q_ss, q_peak=q_peak, q_peak_ratio=q_peak / q_ss, dropback=db,
                          dropback_ratio=db / q_ss, dropback_from_peak=db_peak,
                          dropback_from_peak_ratio=db_peak / q_ss, t_hold=t_hold, dt=dt)


def _pitch_loes_ss(params):
    """State-space (A, B, C, D) of the rational part of the pitch LOES (controllable form)."""
    K, z, a1, a0 = params["K"], params["inv_T_theta2"], params["a1_sp"], params["a0_sp"]
    A = np.array([[0.0, 1.0], [-a0, -a1]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[K * z, K]])
    return A, B, C, np.zeros((1, 1))


def dropback_from_loes(fit: LoesFit, **kw) -> DropbackResult:
    """Dropback of a pitch LOES fit: its short-term part (K, 1/T_theta2, zeta_sp, omega_sp; the delay only
    shifts time and a fitted phugoid is left out, dropback being a short-term criterion)."""
    if fit.form not in ("pitch", "pitch_nz", "pitch_phugoid"):
        raise LoesError(f"dropback needs a pitch LOES, got form {fit.form!r}")
    p = fit.params
    roots = np.roots([1.0, p["a1_sp"], p["a0_sp"]])
    if np.max(roots.real) >= 0:
        raise LoesError(f"pitch LOES short-period roots {np.round(roots, 4).tolist()} are not all stable: "
                        "no steady pitch rate, no dropback")
    kw.setdefault("t_hold", max(10.0, 12.0 / float(np.min(-roots.real))))
    kw.setdefault("t_after", kw["t_hold"])
    return dropback(_pitch_loes_ss(p), **kw)


# ============================================================================ quantities

def _p(key):
    def get(fit):
        return float(fit.params[key])
    get.__name__ = f"loes_param_{key}"
    return get


def _cap_e(fit, speed):
    """CAP with equivalent parameters: omega_sp^2 / (n/alpha), n/alpha ~= (V/g)/T_theta2 [g/rad]."""
    n_alpha = speed / G0 * fit.params["inv_T_theta2"]
    return fit.params["a0_sp"] / n_alpha


#: Quantity declarations, ready for ``fbwhq.core.quantities`` (helper "grader"). ``system``
#: names the result a quantity is read from: ``loes:<form>`` = :class:`LoesFit` of that form,
#: ``bandwidth:theta`` = :class:`BandwidthResult` of theta/F_es, ``dropback:q`` =
#: :class:`DropbackResult`. ``function`` maps that result (plus keyword context) to the value.
LOES_QUANTITIES: list[dict[str, Any]] = [
    dict(name="omega_sp_e", unit="rad/s", system="loes:pitch", function=_p("omega_sp"),
         doc="equivalent short-period undamped natural frequency (q/F_es LOES)"),
    dict(name="zeta_sp_e", unit="1", system="loes:pitch", function=_p("zeta_sp"),
         doc="equivalent short-period damping ratio"),
    dict(name="inv_T_theta2_e", unit="1/s", system="loes:pitch", function=_p("inv_T_theta2"),
         doc="equivalent 1/T_theta2 (numerator zero of q/F_es)"),
    dict(name="omega_sp_e_T_theta2", unit="1", system="loes:pitch",
         function=lambda f: float(f.params["omega_sp"] / f.params["inv_T_theta2"]),
         doc="omega_sp_e * T_theta2_e (MIL-STD-1797A 4.2.1.2 lower bound, via Morelli's SIDPAC)"),
    dict(name="tau_e_pitch", unit="s", system="loes:pitch", function=_p("tau"),
         doc="equivalent time delay of q/F_es"),
    dict(name="tau_e_nz", unit="s", system="loes:pitch_nz", function=_p("tau_n"),
         doc="equivalent time delay of nz/F_es (joint fit)"),
    dict(name="mismatch_pitch", unit="1", system="loes:pitch", function=lambda f: float(f.mismatch),
         doc="MIL-STD-1797A mismatch of the pitch fit (graded against guidance, see MISMATCH_GUIDANCE)"),
    dict(name="cap_e", unit="(rad/s)^2/(g/rad)", system="loes:pitch", function=_cap_e,
         doc="CAP with equivalent parameters omega_sp_e^2/(n/alpha), n/alpha = (V/g)/T_theta2_e; needs speed="),
    dict(name="tau_R_e", unit="s", system="loes:roll", function=_p("tau_R"),
         doc="equivalent roll-mode time constant (p/F_as LOES)"),
    dict(name="tau_e_roll", unit="s", system="loes:roll", function=_p("tau"),
         doc="equivalent time delay of p/F_as"),
    dict(name="mismatch_roll", unit="1", system="loes:roll", function=lambda f: float(f.mismatch),
         doc="mismatch of the roll fit"),
    dict(name="zeta_d_e", unit="1", system="loes:dutch_roll", function=_p("zeta_d"),
         doc="equivalent Dutch-roll damping ratio (beta/F_rp or r/F_rp LOES)"),
    dict(name="omega_d_e", unit="rad/s", system="loes:dutch_roll", function=_p("omega_d"),
         doc="equivalent Dutch-roll undamped natural frequency"),
    dict(name="tau_e_dutch_roll", unit="s", system="loes:dutch_roll", function=_p("tau"),
         doc="equivalent time delay of the Dutch-roll fit"),
    dict(name="mismatch_dutch_roll", unit="1", system="loes:dutch_roll", function=lambda f: float(f.mismatch),
         doc="mismatch of the Dutch-roll fit"),
    dict(name="omega_bw_theta", unit="rad/s", system="bandwidth:theta", function=lambda r: r.omega_bw,
         doc="pitch-attitude bandwidth min(omega_BW_gain, omega_BW_phase) (MIL-STD-1797A 4.2.1.2)"),
    dict(name="omega_bw_gain", unit="rad/s", system="bandwidth:theta", function=lambda r: r.omega_bw_gain,
         doc="6 dB gain-margin bandwidth"),
    dict(name="omega_bw_phase", unit="rad/s", system="bandwidth:theta", function=lambda r: r.omega_bw_phase,
         doc="45 deg phase-margin bandwidth (phase -135 deg)"),
    dict(name="omega_180", unit="rad/s", system="bandwidth:theta", function=lambda r: r.omega_180,
         doc="frequency of -180 deg attitude phase"),
    dict(name="tau_p", unit="s", system="bandwidth:theta", function=lambda r: r.tau_p,
         doc="phase delay -(Phi(2 omega_180)+180)/(57.3 * 2 omega_180)"),
    dict(name="dropback_ratio", unit="s", system="dropback:q", function=lambda r: r.dropback_ratio,
         doc="Gibson attitude dropback per steady pitch rate DB/q_ss (attitude at release - steady attitude)"),
    dict(name="q_peak_ratio", unit="1", system="dropback:q", function=lambda r: r.q_peak_ratio,
         doc="Gibson pitch-rate overshoot q_peak/q_ss"),
]
