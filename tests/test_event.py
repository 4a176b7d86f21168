"""The event root finder (`EventNewton`) against `optimistix.Newton`, whose
iteration it is, and against event times known in closed form."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

from jaxwalk._event import EventNewton

_TOL = 1e-13


def _event_time(root_finder, offset):
    """The event of the oscillator `y'' = -y` from `(1, 0)`: conditions `y` (root
    π/2) and `y - offset` (root `arccos(offset)`), Dopri8 at 1e-12."""
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, args: jnp.stack([y[1], -y[0]])),
        diffrax.Dopri8(),
        0.0,
        10.0,
        None,
        jnp.asarray([1.0, 0.0]),
        stepsize_controller=diffrax.PIDController(rtol=1e-12, atol=1e-12),
        event=diffrax.Event(
            (lambda t, y, args, **kw: y[0], lambda t, y, args, **kw: y[0] - offset),
            root_finder=root_finder,
        ),
        throw=False,
    )
    return float(sol.ts[-1]), [bool(m) for m in sol.event_mask]


@pytest.mark.parametrize("offset", [-0.5, 1e-9])
def test_event_time_is_newtons(offset):
    # -0.5: `y` crosses first (at π/2, before `y = -0.5` at 2π/3). 1e-9: both cross
    # in the same solver step; diffrax keeps the first condition that triggered
    # (`y`), the other reads zero in the root find, so either way the event is at
    # π/2.
    with jax.enable_x64(True):
        ours, mask = _event_time(EventNewton(rtol=_TOL, atol=_TOL), offset)
        theirs, mask_theirs = _event_time(optx.Newton(rtol=_TOL, atol=_TOL), offset)
    assert mask == mask_theirs == [True, False]
    # The same iteration: `Σ jf / Σ j²` with one nonzero row is QR's step.
    assert ours == theirs
    # The closed form, to the interpolant's error at rtol 1e-12.
    assert ours == pytest.approx(np.pi / 2, abs=1e-10)


def test_a_vector_unknown_is_refused():
    def fn(y, args):
        return y - 1.0, None

    with pytest.raises(ValueError, match="one scalar"):
        optx.root_find(
            fn, EventNewton(rtol=1e-9, atol=1e-9), jnp.zeros(2), has_aux=True
        )
