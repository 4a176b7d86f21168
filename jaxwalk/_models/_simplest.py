"""Garcia et al.'s simplest walking model (J. Biomech. Eng. 120:281, 1998)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._misc import as_field
from ._abstract import up
from ._stiff import AbstractStiffLegWalker

__all__ = ["SimplestWalker"]


class SimplestWalker(AbstractStiffLegWalker):
    """Point-foot compass walker in the limit hip mass ≫ foot mass.

    Dimensionless (Garcia et al. 1998): leg length 1, gravity 1, hip mass 1; time is
    in units of `sqrt(l/g)`. The stance dynamics are those of the hip alone; the swing
    leg is a massless rod with a point foot hanging from the moving hip. Both are
    obtained as the leading-order rows of the Euler-Lagrange equations of the
    hip/foot model (`row_weights`), not typed in.

    **Fields:**

    - `slope`: slope angle γ, rad.
    """

    slope: jax.Array = eqx.field(converter=as_field)

    kind = "simplest"
    units = (
        "dimensionless: lengths in leg lengths, times in sqrt(l/g), speeds in sqrt(g l)"
    )
    n_phases = 2
    phase_names = ("early swing", "late swing")
    n_dof_per_phase = (2, 2)

    @property
    def gravity(self):
        return np.float64(1.0)

    @property
    def foot_radius(self):
        return np.float64(0.0)

    def length(self):
        return jnp.asarray(1.0)

    def masses(self):
        # hip, stance foot, swing foot (the foot masses only enter the swing row).
        return jnp.array([1.0, 1.0, 1.0]), jnp.zeros(3)

    def row_weights(self, phase):
        # Row 0 (stance): the hip alone, O(1). Row 1 (swing): the swing foot alone,
        # whose equation is exactly proportional to the foot mass β, so β cancels.
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

    def pose(self, phase, q):
        q1, q2 = q[0], q[1]
        hip = up(q1)
        stance_foot = jnp.zeros(2) * q1
        swing_foot = hip - up(q2)
        pos = jnp.stack([hip, stance_foot, swing_foot])
        return pos, jnp.stack([0.0 * q1, q1, q2])

    def points(self, phase, q):
        pos, _ = self.pose(phase, q)
        hip = pos[0]
        return dict(
            hip=hip,
            stance_center=pos[1],
            swing_center=pos[2],
            stance_knee=0.5 * (hip + pos[1]),
            swing_knee=0.5 * (hip + pos[2]),
        )

    def default_guess(self):
        # Garcia's long-period gait: θ* ≈ 0.96 γ^(1/3), θ̇* ≈ -θ*, and the swing
        # leg's rate after heel strike θ̇*(1 - cos 2θ*).
        theta = 0.96 * jnp.cbrt(jnp.abs(self.slope))
        return jnp.stack([theta, -theta, -theta * (1 - jnp.cos(2 * theta))])

    @classmethod
    def anchor(cls):
        # Garcia et al.'s (1998) long-period gait at γ = 0.009 (find_gait, 1e-10).
        return cls(0.009), (0.2003109004, -0.1998324729, -0.184009473)

    def validation_errors(self):
        s = self.slope
        return [("slope", abs(s) < np.pi / 2, "|slope| < π/2")]
