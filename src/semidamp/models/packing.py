"""Python objects into the flat parameter arrays of the compiled blocks
(:mod:`semidamp.models.components`): excitations, activities and restrictor networks.
"""

from __future__ import annotations

import math

import numpy as np

from semidamp.activity import (
    ConstantActivity,
    MultiharmonicActivity,
    PiecewiseCubicActivity,
    SaturatedActivity,
    SingleHarmonicActivity,
)
from semidamp.errors import InputError
from semidamp.excitation import HarmonicMotion, MultiharmonicMotion, SampledMotion
from semidamp.models import components as cp
from semidamp.restrictors import (
    CircularOrifice,
    LaminarTurbulent,
    Parallel,
    PolynomialLaw,
    Pseudosection,
    RationalPolynomialLaw,
    ReliefValve,
    ReynoldsOrifice,
    Series,
    SlotValve,
)

#: How D1 and D2 of a quadratic-loss law scale with each parameter: (e1, e2) in
#: D1 ~ p^e1, D2 ~ p^e2 (slot: D2 = rho/(2 (C_D b x)^2), D1 = 12 eta l/(b x^3); orifice:
#: D2 ~ (C_D d^2)^-2, D1 = 128 eta l/(pi d^4)).
QUADRATIC_EXPONENTS = {
    SlotValve: {"opening": (-3.0, -2.0), "width": (-1.0, -2.0), "discharge_coefficient": (0.0, -2.0),
                "length": (1.0, 0.0)},
    CircularOrifice: {"diameter": (-4.0, -4.0), "discharge_coefficient": (0.0, -2.0), "length": (1.0, 0.0)},
    LaminarTurbulent: {"linear": (1.0, 0.0), "quadratic": (0.0, 1.0)},
}


class NotCompilable(InputError):
    """A model uses a construct the compiled kernels do not cover."""


def memo(owner, key, compute):
    """``compute()``, kept on ``owner`` (an immutable part: a restrictor, a motion) under
    ``key``: a part that many cases share (the members of a
    :class:`~semidamp.cases.CaseFamily`) is packed once. Callers must not modify the value."""
    cache = owner.__dict__.get("_packed")
    if cache is None:
        cache = {}
        object.__setattr__(owner, "_packed", cache)
    value = cache.get(key)
    if value is None:
        value = cache[key] = compute()
    return value


def excitation(motion) -> np.ndarray:
    """[0, mean, n, c.., s..] for a Fourier motion, [1, n, psi_0, breaks, c3, c2, c1, c0] for a spline."""
    return memo(motion, "excitation", lambda: _excitation(motion))


def _excitation(motion) -> np.ndarray:
    if isinstance(motion, HarmonicMotion):
        return np.array([0.0, 0.0, 1.0, 0.0, motion.amplitude])
    if isinstance(motion, MultiharmonicMotion):
        n = len(motion.cos)
        return np.concatenate([[0.0, motion.mean, n], motion.cos, motion.sin])
    if isinstance(motion, SampledMotion):
        spline = motion._spline
        n = spline.c.shape[1]
        return np.concatenate([[1.0, n, spline.x[0]], spline.x, spline.c[0], spline.c[1], spline.c[2], spline.c[3]])
    raise NotCompilable(f"the compiled solver does not know the excitation {type(motion).__name__}.")


def activity(valve) -> np.ndarray:
    """[kind, ratio, lower, upper, ...] of the valve's activity; ratio = reference / the
    restrictor's own value of the active parameter."""
    act = valve.activity
    lower, upper = -np.inf, np.inf
    if isinstance(act, SaturatedActivity):
        lower, upper, act = act.lower, act.upper, act.inner
    own_reference = float(valve.restrictor.parameter(valve.parameter))
    ratio = valve.reference / own_reference
    head = [0.0, ratio, lower, upper]
    if isinstance(act, ConstantActivity):
        return np.array(head + [act.level])
    if isinstance(act, PiecewiseCubicActivity):
        head[0] = 1.0
        n = len(act.azimuth)
        return np.concatenate([head, [n], act.azimuth, act.perturbation])
    if isinstance(act, MultiharmonicActivity):
        head[0] = 2.0
        n = len(act.cos)
        return np.concatenate([head, [n], act.cos, act.sin])
    if isinstance(act, SingleHarmonicActivity):
        # 1 + X cos(k psi + theta) = 1 + X cos(theta) cos(k psi) - X sin(theta) sin(k psi)
        head[0] = 2.0
        k = act.order
        zeros = [0.0] * (k - 1)
        return np.array(head + [k] + zeros + [act.amplitude * math.cos(act.offset)]
                        + zeros + [-act.amplitude * math.sin(act.offset)])
    raise NotCompilable(f"the compiled solver does not know the activity {type(act).__name__}.")


def _flatten(restrictor, kind) -> list:
    if isinstance(restrictor, kind):
        return _flatten(restrictor.first, kind) + _flatten(restrictor.second, kind)
    return [restrictor]


def network(restrictor, parameter: str) -> np.ndarray:
    """[n_branches, n_elements, n_terms, starts, elements, terms]: parallel branches of
    elements in series. The active parameter's own reference is folded into every
    coefficient, so one scale (active value / reference) drives them all."""
    return memo(restrictor, ("network", parameter), lambda: _network(restrictor, parameter))


def _network(restrictor, parameter: str) -> np.ndarray:
    reference = float(restrictor.parameter(parameter))
    rows: list[list[float]] = []
    terms: list[float] = []
    starts = [0]
    for b, branch in enumerate(_flatten(restrictor, Parallel)):
        leaves = _flatten(branch, Series)
        for leaf in leaves:
            if isinstance(leaf, Parallel | Series):
                raise NotCompilable("the compiled solver packs parallel branches of series elements only "
                                    "(a parallel group inside a series is not covered).")
            active = parameter in leaf.parameters
            rel = reference / float(leaf.parameter(parameter)) if active else 1.0
            if type(leaf) in QUADRATIC_EXPONENTS:
                e1, e2 = QUADRATIC_EXPONENTS[type(leaf)][parameter] if active else (0.0, 0.0)
                d1, d2 = float(leaf.d1), float(leaf.d2)
                rows.append([cp.QUADRATIC, b, d1 * rel**e1, d2 * rel**e2, e1, e2, 0.0, 0.0])
            elif isinstance(leaf, ReynoldsOrifice):
                code = {"opening": 1, "diameter": 1, "discharge_coefficient": 2, "width": 3}[parameter] if active else 0
                length = leaf.length * (rel if code == 1 else 1.0)
                width = leaf.width * (rel if code == 3 else 1.0)
                c_d = leaf.flow_constant * (rel if code == 2 else 1.0)
                rows.append([cp.REYNOLDS, b, c_d, leaf.transition_constant, width, length, code, 0.0])
            elif isinstance(leaf, Pseudosection):
                interp = leaf._interpolant
                n = interp.c.shape[1]
                offset = len(terms)
                terms.extend(np.concatenate([interp.x, interp.c[0], interp.c[1], interp.c[2], interp.c[3]]))
                control = float(leaf.control) * (rel if active else 1.0)
                rows.append([cp.PSEUDOSECTION, b, control, 1.0 if active else 0.0, offset, n, 0.0, 0.0])
            elif isinstance(leaf, PolynomialLaw):
                if leaf.exponent == 0.0:
                    raise NotCompilable("a friction law has no flow function.")
                rows.append([cp.POLYNOMIAL, b, leaf.coefficient * (rel if active else 1.0), leaf.exponent,
                             1.0 if active else 0.0, 0.0, 0.0, 0.0])
            elif isinstance(leaf, RationalPolynomialLaw):
                offset = len(terms)
                for d, k in zip(leaf.coefficients, leaf.exponents, strict=True):
                    terms.extend([d * leaf.scale * (rel if active else 1.0), k])
                rows.append([cp.RATIONAL, b, offset, len(leaf.coefficients), 1.0 if active else 0.0, 0.0, 0.0, 0.0])
            elif isinstance(leaf, ReliefValve):
                if active or len(leaves) > 1:
                    raise NotCompilable("a relief valve must be its own, passive, parallel branch.")
                rows.append([cp.RELIEF, b, leaf.max_area, leaf.crack_pressure, leaf.full_open_pressure,
                             leaf.discharge_coefficient * np.sqrt(2.0 / leaf.density), 0.0, 0.0])
            else:
                raise NotCompilable(f"the compiled solver does not know the restrictor {type(leaf).__name__}.")
        starts.append(len(rows))
    elements = np.array(rows, dtype=float).ravel()
    head = [len(starts) - 1, len(rows), len(terms)]
    return np.concatenate([head, starts, elements, terms]).astype(float)


def relief_of(restrictor) -> ReliefValve | None:
    """The static relief valve branch of a network, if it has one."""
    for branch in _flatten(restrictor, Parallel):
        if isinstance(branch, ReliefValve):
            return branch
    return None
