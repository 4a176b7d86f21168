"""Periodic gaits: the fixed point of the stride map, found, verified and
differentiated.

One concept a module: `_record` (the `Gait`), `_verify` (is a fixed point a
gait?), `_attempts` (Newton, the deflated retries and the homotopy in one
compiled loop), `_implicit` (the implicit-function rules for the derivatives),
`_program` (the traceable `gait_at` and the stored gait program), `_derivatives`
(the stored derivative program, and `derivatives_at`: the derivatives at a gait by
the stored programs).
"""

from ._attempts import (
    BESIDE,
    HOMOTOPY_STAGES,
    NO_DEFLATION,
    RETRIES,
    STALLED_RETRIES,
    Attempt,
    Deflation,
    FixedPoint,
    Retry,
    find_fixed_point,
    newton,
)
from ._derivatives import (
    Derivatives,
    derivatives_at,
    gait_derivatives,
    radius_gradient_at,
)
from ._implicit import (
    GaitPoint,
    JointDerivatives,
    gait_point,
    joint_derivatives,
    multiplier_derivatives,
    point_at,
    radius_gradient,
    spectral_radius,
)
from ._program import fail_where, gait_at, gait_from_point, solve_gait
from ._record import Gait
from ._verify import ENERGY_RTOL, verify_gait

__all__ = [
    "BESIDE",
    "ENERGY_RTOL",
    "HOMOTOPY_STAGES",
    "NO_DEFLATION",
    "RETRIES",
    "STALLED_RETRIES",
    "Attempt",
    "Deflation",
    "Derivatives",
    "FixedPoint",
    "Gait",
    "GaitPoint",
    "JointDerivatives",
    "Retry",
    "fail_where",
    "find_fixed_point",
    "derivatives_at",
    "gait_at",
    "gait_derivatives",
    "gait_from_point",
    "gait_point",
    "joint_derivatives",
    "multiplier_derivatives",
    "newton",
    "point_at",
    "radius_gradient",
    "radius_gradient_at",
    "solve_gait",
    "spectral_radius",
    "verify_gait",
]
