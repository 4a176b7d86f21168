"""Strategies: which attempts look for a gait, and how a gait was found.

A `Strategy` names the compiled gait program's attempts (Newton from the guess, the
retries, the homotopy) and whether the host-level walk fallback follows; `Found`
names each way a gait can be found, the codes `Gait.found_by` and `Gait.strategy`
hold. The registry `STRATEGIES` is what every front end (`find_gait`'s
`strategy=`, `sweep`, `continuation`, the CLI's `--strategy`) reads.
"""

import enum

import equinox as eqx
import numpy as np

__all__ = [
    "STRATEGIES",
    "STRATEGY_NAMES",
    "Found",
    "Strategy",
    "as_plan",
    "as_strategy",
]


class Found(enum.IntEnum):
    """How a gait was found: the value of `Gait.strategy` (an integer array, so
    that it travels through `jit` and `vmap`; compare it with these names).

    `description` is the phrase `print(gait)` shows (`STRATEGY_NAMES`)."""

    def __new__(cls, value: int, description: str):
        member = int.__new__(cls, value)
        member._value_ = value
        member.description = description
        return member

    GUESS = 0, "Newton from the guess"
    DEFLATED = 1, "deflated Newton from the guess"
    CAUTIOUS = 2, "deflated Newton from the guess in a small trust region"
    HOMOTOPY = 3, "homotopy from the anchor walker"
    WALK = 4, "Newton from a walk of the released walker"
    WALK_PERIOD = 5, "the period-k attractor of a walk"
    BESIDE_ROOT = 6, "deflated Newton from beside the root Newton converged to"
    SMALL_REGION = 7, "Newton from the guess in a small scaled trust region"


#: `Gait.strategy` in words, indexed by its value (`Found`).
STRATEGY_NAMES = tuple(f.description for f in Found)


class Strategy(eqx.Module):
    """Which attempts look for a gait (`find_gait`'s `strategy=`).

    - `name`: the spelling callers use (`"auto"`, ...).
    - `newton`, `retries`, `homotopy`: the compiled gait program's attempts, run
      in that order until one verifies: Newton from the guess; the retries after
      it converged to a root that is not a gait (deflated Newton,
      `_gait.RETRIES`) or did not converge (`_gait.STALLED_RETRIES`); the
      homotopy from the class's anchor walker.
    - `walk`: the host-level walk fallback follows when those find no verified
      gait (concrete calls only; `sweep` runs it batched).
    """

    name: str = eqx.field(static=True)
    newton: bool = eqx.field(static=True)
    retries: bool = eqx.field(static=True)
    homotopy: bool = eqx.field(static=True)
    walk: bool = eqx.field(static=True)

    @property
    def compiled(self) -> bool:
        """Whether the compiled gait program runs (else the walk fallback alone)."""
        return self.newton or self.retries or self.homotopy

    @property
    def plan(self) -> np.ndarray:
        """The program's attempts as a `(3,)` bool array: an argument of the
        compiled program, not a static option, so every strategy runs one program.
        A strategy with no compiled attempts restarts from its walks with plain
        Newton."""
        if not self.compiled:
            return STRATEGIES["newton"].plan
        return np.asarray((self.newton, self.retries, self.homotopy))


#: Every strategy, by name.
STRATEGIES = {
    s.name: s
    for s in (
        Strategy("auto", newton=True, retries=True, homotopy=True, walk=True),
        # Without the retries, whose deflation can leave the gait family of the
        # start (a sweep's default: it follows families from point to point).
        Strategy("nearby", newton=True, retries=False, homotopy=True, walk=True),
        Strategy("newton", newton=True, retries=False, homotopy=False, walk=False),
        Strategy("homotopy", newton=False, retries=False, homotopy=True, walk=False),
        Strategy("walk", newton=False, retries=False, homotopy=False, walk=True),
    )
}


def as_strategy(strategy: "str | Strategy") -> Strategy:
    """The `Strategy` of a name (a `Strategy` passes through).

    **Raises:** `ValueError` for an unknown name.
    """
    if isinstance(strategy, Strategy):
        return strategy
    if not isinstance(strategy, str) or strategy not in STRATEGIES:
        raise ValueError(
            f"unknown strategy {strategy!r}; choose one of {', '.join(STRATEGIES)}"
        )
    return STRATEGIES[strategy]


def as_plan(strategy) -> np.ndarray:
    """The compiled attempts `(3,)` bool of a strategy (a name or a `Strategy`);
    an array (already a plan, possibly traced) passes through."""
    if isinstance(strategy, str | Strategy):
        return as_strategy(strategy).plan
    return strategy
