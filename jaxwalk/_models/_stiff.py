"""The hybrid structure shared by walkers with two rigid, equal legs (the compass
and simplest walkers): an early swing that ends when the legs are `ARM_ANGLE`
apart, then a swing that ends at heel strike, where the legs swap."""

from ._abstract import AbstractWalker
from ._guards import arming_guard, leg_sum

__all__ = ["AbstractStiffLegWalker"]


class AbstractStiffLegWalker(AbstractWalker):
    """Phase 0 (early swing) ends on `arming_guard` with no impact; phase 1 ends at
    heel strike (`leg_sum`), a plastic impact that swaps the legs. The
    configuration is `(stance, swing)` angles, the section state `(q1, q̇1, q̇2)`."""

    def guard(self, phase, q, qd):
        if phase == 0:
            return arming_guard(q[0], q[1])
        return leg_sum(q[0], q[1])

    def impact_plan(self, phase):
        # Early swing ends without an impact; the heel strike swaps the legs.
        return None if phase == 0 else (1, True, lambda q: q[::-1])

    def enter(self, phase, q, qd):
        return q, qd

    def swap_permutation(self):
        return (0, 2, 1)
