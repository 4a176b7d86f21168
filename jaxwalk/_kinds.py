"""Boundary kinds: the ways a gait family changes stability or ends, each an object
with its own test function and family.

A kind is a bifurcation (a multiplier of the stride map leaves the unit circle:
`Bifurcation`, a test function of the stride Jacobian `DP`) or a constraint (a
physical check of the gait at its limit: `Constraint`, a margin of the step
records, with the `RESULTS` code a gait meets past it). `KINDS` is the one
registry; `BOUNDARY_KINDS` (name to family) and the public strings (`kind="fold"`)
are read from it. To add a kind, add an instance to `KINDS`.
"""

import abc
from collections.abc import Callable
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._results import RESULTS

__all__ = [
    "BIFURCATIONS",
    "BOUNDARY_KINDS",
    "KINDS",
    "Bifurcation",
    "BoundaryKind",
    "Constraint",
    "INSIDE",
    "boundary_kind",
    "complex_pair",
    "has_knee_lock",
    "test_function",
]

#: A multiplier with |Im| above this is one of a complex pair.
_COMPLEX = 1e-7

#: A constraint curve is where the margin equals this (m or rad), just inside the
#: feasible side, not exactly 0: there the check itself passes without doubt, so
#: every other check of the gait is judged too (the step's checks run in order,
#: and a failed one hides those after it). Where another check fails first, the
#: curve has met a second boundary and ends. The curve moves by ~1e-9 / |∂margin/∂p|,
#: far below any parameter resolution that matters.
INSIDE = 1e-9


def has_knee_lock(model) -> bool:
    """The walker has a phase that ends in an impact without swapping legs."""
    plans = [model.impact_plan(p) for p in range(model.n_phases)]
    return any(p is not None and not p[1] for p in plans)


def complex_pair(multipliers) -> bool:
    """Some multiplier is one of a complex pair (|Im| above round-off)."""
    return bool(np.max(np.abs(np.imag(multipliers))) > _COMPLEX)


class BoundaryKind(eqx.Module):
    """One kind of boundary: `name` (its public string, e.g. `"fold"`) and `family`
    (`"bifurcation"` or `"constraint"`)."""

    name: eqx.AbstractVar[str]
    family: eqx.AbstractClassVar[str]

    @abc.abstractmethod
    def missing(self, model) -> str | None:
        """What `model` lacks for this boundary to exist, in words (`None`:
        nothing)."""

    @abc.abstractmethod
    def equation(self, dp, records, integrator):
        """The scalar that is zero on this boundary, at a gait with stride Jacobian
        `dp` `(n, n)` and step `records` (traceable)."""

    @abc.abstractmethod
    def genuine(self, multipliers) -> bool:
        """Whether a zero of `equation` with these multipliers is this boundary."""


class Bifurcation(BoundaryKind):
    """A multiplier through the unit circle.

    - `test(dp)`: the test function of the stride Jacobian `dp` `(n, n)`;
    - `of_multipliers(mult)`: the same function from the multipliers `(..., n)`
      (the product it equals), for a grid of gaits;
    - `neutral_saddle`: a zero with real multipliers is no bifurcation (the
      Neimark–Sacker function also vanishes at a real pair `λ, 1/λ`);
    - `ends_family`: two gaits meet and end there (a fold: the family turns back).
    """

    name: str = eqx.field(static=True)
    test: Callable = eqx.field(static=True)
    of_multipliers: Callable = eqx.field(static=True)
    neutral_saddle: bool = eqx.field(static=True, default=False)
    ends_family: bool = eqx.field(static=True, default=False)
    family: ClassVar[str] = "bifurcation"

    def missing(self, model) -> str | None:
        return None

    def equation(self, dp, records, integrator):
        return self.test(dp)

    def genuine(self, multipliers) -> bool:
        return complex_pair(multipliers) if self.neutral_saddle else True


class Constraint(BoundaryKind):
    """A physical check at its limit: `margin(records, integrator)` (m or rad,
    positive on the feasible side), `code`, the failure a gait meets past it, and
    `needs_knee_lock`: the check is made at knee lock. Its boundary curve sits
    `INSIDE` the feasible side."""

    name: str = eqx.field(static=True)
    margin: Callable = eqx.field(static=True)
    code: RESULTS
    needs_knee_lock: bool = eqx.field(static=True, default=False)
    family: ClassVar[str] = "constraint"

    def missing(self, model) -> str | None:
        if self.needs_knee_lock and not has_knee_lock(model):
            return "knee lock"
        return None

    def equation(self, dp, records, integrator):
        return self.margin(records, integrator) - INSIDE

    def genuine(self, multipliers) -> bool:
        return True


def _fold(dp):
    return jnp.linalg.det(dp - jnp.eye(dp.shape[0], dtype=dp.dtype))


def _period_doubling(dp):
    return jnp.linalg.det(dp + jnp.eye(dp.shape[0], dtype=dp.dtype))


def _neimark_sacker(dp):
    # det² - tr·det + m₂ - 1 (m₂ the sum of the principal 2×2 minors; 3×3 only):
    # the bialternate product Π_{i<j}(λ_i λ_j - 1).
    det, tr = jnp.linalg.det(dp), jnp.trace(dp)
    minors = 0.5 * (tr**2 - jnp.trace(dp @ dp))
    return det * det - tr * det + minors - 1.0


def _minus_one(mult):
    return np.prod(mult - 1, axis=-1).real


def _plus_one(mult):
    return np.prod(mult + 1, axis=-1).real


def _pairs_minus_one(mult):
    pairs = [(0, 1), (0, 2), (1, 2)]
    return np.prod([mult[..., i] * mult[..., j] - 1 for i, j in pairs], axis=0).real


def _knee_clearance(records, integrator):
    return jnp.min(records.knee_clearance)


def _contact_angle(records, integrator):
    return integrator.max_contact_angle - jnp.max(records.contact_angle)


#: Every boundary kind: the three where a multiplier leaves the unit circle, then
#: the physical checks a gait can end at.
KINDS = (
    Bifurcation(
        name="fold",
        test=_fold,
        of_multipliers=_minus_one,
        ends_family=True,
    ),
    Bifurcation(
        name="period_doubling",
        test=_period_doubling,
        of_multipliers=_plus_one,
    ),
    Bifurcation(
        name="neimark_sacker",
        test=_neimark_sacker,
        of_multipliers=_pairs_minus_one,
        neutral_saddle=True,
    ),
    Constraint(
        name="knee_clearance",
        margin=_knee_clearance,
        code=RESULTS.foot_below_ground_at_knee_lock,
        needs_knee_lock=True,
    ),
    Constraint(name="contact_angle", margin=_contact_angle, code=RESULTS.lies_down),
)

#: The bifurcations, the test functions a branch is searched for (in this order).
BIFURCATIONS = tuple(k for k in KINDS if isinstance(k, Bifurcation))

#: Each kind's name and family (`"bifurcation"` or `"constraint"`), from `KINDS`.
BOUNDARY_KINDS = {k.name: k.family for k in KINDS}


def boundary_kind(kind) -> BoundaryKind:
    """The `BoundaryKind` named `kind` (a kind itself is returned as it is).

    **Raises:** `ValueError` for an unknown name."""
    if isinstance(kind, BoundaryKind):
        return kind
    for k in KINDS:
        if k.name == kind:
            return k
    raise ValueError(
        f"unknown boundary kind {kind!r}; choose one of {', '.join(BOUNDARY_KINDS)}"
    )


def test_function(kind, dp):
    """The test function of a bifurcation `kind` at the stride Jacobian `dp`
    `(n, n)`: `det(DP - I)` for a fold, `det(DP + I)` for a period doubling, and
    for a Neimark–Sacker point `det² - tr·det + m₂ - 1` (`m₂` the sum of the
    principal 2×2 minors; 3×3 only), zero when two multipliers have product 1 (a
    complex pair on the unit circle, or a real pair `λ, 1/λ`: a neutral saddle)."""
    for k in BIFURCATIONS:
        if kind is k or kind == k.name:
            return k.test(dp)
    raise ValueError(f"no test function for {kind!r}")
