"""The SciPy baseline: jaxwalk's `KneedWalker` stride map as people write it today.

An independent NumPy/SciPy implementation (the Python twin of MATLAB `ode45` with
event functions): hand-derived equations of motion, `scipy.integrate.solve_ivp` with
terminal events, `scipy.optimize.root` on the stride map, and finite differences for
the Floquet multipliers and the speed gradient. It shares no code with jaxwalk (it
imports jaxwalk only in the `__main__` self-check and in the tests) and computes the
same thing, so it is the reference that jaxwalk's timings are compared with.

Run `python benchmarks/scipy_baseline.py [--repeats N]` for the self-check against
jaxwalk (state, speed, multipliers, speed gradient) and the timings.

The model (slope frame: x down the slope, y away from it; absolute segment angles
from the slope normal, counter-clockwise positive, of the vector from a segment's
distal end to its proximal end, `e(q) = (-sin q, cos q)`): `q1` stance leg (rigid),
`q2` swing thigh, `q3` swing shank. The stance foot is an arc of radius `r` whose
centre `C = (-r q1, r)` rolls without slipping; the hip is at `C + D e(q1)` with
`D = L - r`, `L = thigh_length + shank_length`. Bodies: hip point mass, stance thigh
and shank, swing thigh and shank (CoM inertias `It`, `Is`).

Equations of motion, derived by hand from `T = ½ Σ m|v|² + ½ Σ I ω²` (every body
velocity is `Σ_k J_k q̇_k` with `∂v/∂q̇1 = k × (r_b - P0)` for stance bodies,
`k × (r_hip - P0)` for swing bodies, `P0` the contact point; `e'(q) = (-cos q, -sin q)`,
`e'(a)·e'(b) = cos(a - b)`):

    M11 = A0 + 2 r W cos q1          M22 = mt ct² + ms lt² + It
    M12 = -B2 (r cos q2 + D cos(q1 - q2))      M33 = ms cs² + Is
    M13 = -B3 (r cos q3 + D cos(q1 - q3))      M23 = E cos(q2 - q3)

with, for the stance bodies at distances `d = D, D - ct, D - lt - cs` from the foot
centre (hip, thigh, shank): `W = Σ_stance m d + (mt + ms) D` (first moment of the
whole walker about the foot centre), `A0 = Mtot r² + Σ_stance m d² + (mt + ms) D² +
It + Is`, `B2 = mt ct + ms lt`, `B3 = ms cs`, `E = ms lt cs`, `Mtot = mh + 2(mt + ms)`.
The potential is `V = g [Mtot r (q1 sin γ + cos γ) + W cos(q1 - γ) - B2 cos(q2 - γ)
- B3 cos(q3 - γ)]`, and the Euler-Lagrange equations `M q̈ = f` with
`f = -h - ∂V/∂q`, `h_i = Σ_jk (∂M_ij/∂q_k - ½ ∂M_jk/∂q_i) q̇_j q̇_k`:

    h1 = -r W sin q1 q̇1² + B2 (r sin q2 - D s12) q̇2² + B3 (r sin q3 - D s13) q̇3²
    h2 = B2 D s12 q̇1² + E s23 q̇3²,     h3 = B3 D s13 q̇1² - E s23 q̇2²
    ∂V/∂q1 = g [Mtot r sin γ - W sin(q1 - γ)],  ∂V/∂q2 = g B2 sin(q2 - γ),
    ∂V/∂q3 = g B3 sin(q3 - γ)                    (sij = sin(qi - qj)).

Knee locked (`q3 = q2`, 2 dof): `M11`, `M12 = -B (r cos q2 + D cos(q1 - q2))`,
`M22 = J = mt ct² + ms (lt + cs)² + It + Is` with `B = B2 + B3`;
`h1 = -r W sin q1 q̇1² + B (r sin q2 - D s12) q̇2²`, `h2 = B D s12 q̇1²`.

Plastic impacts conserve angular momenta about the points where no impulse acts:
the knee strike conserves the whole walker's about the stance contact point and the
swing leg's about the hip; the heel strike the whole walker's about the new contact
point and the trailing (old stance) leg's about the hip. With absolute angles the
post-impact generalised momenta are `M⁺ q̇⁺ = (H_whole - H_leg, H_leg)` (`q̇1` alone
moves the hip but does not turn the leg that swings about it).
"""

import argparse
import math
import statistics
import time
from typing import NamedTuple

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

__all__ = [
    "FIELDS",
    "GB_FEMALE",
    "Gait",
    "Stride",
    "accelerations",
    "default_guess",
    "energy",
    "find_gait",
    "forces",
    "heel_strike",
    "knee_strike",
    "mass_matrix",
    "multipliers",
    "params_from_model",
    "speed",
    "speed_gradient_implicit",
    "speed_gradient_resolve",
    "stride",
    "stride_jacobian",
]

#: The 12 fields of jaxwalk's `KneedWalker`, in its order.
FIELDS = (
    "thigh_mass",
    "thigh_length",
    "thigh_com",
    "thigh_inertia",
    "shank_mass",
    "shank_length",
    "shank_com",
    "shank_inertia",
    "hip_mass",
    "foot_radius",
    "slope",
    "gravity",
)

#: `jaxwalk.presets.gb_female()`: GB/T 17245-2004 adult female legs, no hip mass,
#: foot radius 0.4 × leg length, slope 0.2 rad (SI units).
GB_FEMALE = dict(
    thigh_mass=7.52,
    thigh_length=0.43817,
    thigh_com=0.19367,
    thigh_inertia=0.102537,
    shank_mass=2.36,
    shank_length=0.34365,
    shank_com=0.14605,
    shank_inertia=0.020092,
    hip_mass=0.0,
    foot_radius=0.312728,
    slope=0.2,
    gravity=9.8,
)

#: The heel-strike guard is lifted until the swing leg is this far (rad) ahead of the
#: stance leg (rejects the mid-stance pass of a straight swing leg), as in jaxwalk.
ARM_ANGLE = 0.05
#: A phase longer than this many `sqrt(L/g)` is a fall.
TIME_BOUND = 20.0
#: Default integration tolerances (`rtol = atol`).
TOL = 1e-10
#: Central-difference step of the stride Jacobian in the section state. The error of
#: the quotient is truncation `h² |P'''| / 6` plus integration noise `ε / h`. Measured
#: on the GB/T gait against jaxwalk's autodiff multipliers (DOP853 and RK45 at 1e-10):
#: the integration error is smooth in `x` (nearby starts take the same step
#: sequence), so truncation dominates down to h ~ 1e-6: multiplier errors ~3e-6 at
#: h = 3e-4, ~3e-7 at 1e-4, ~1e-8 at 1e-5 and 1e-6. 1e-5 sits at that floor with
#: margin: even a stride map noisy at its tolerance, ε ~ 1e-11, costs only ~1e-6.
JAC_STEP = 1e-5
#: Relative central-difference step in the parameters (absolute 1e-5 for a field at
#: zero). The gait solves converge to residuals ~1e-14 and the integration error is
#: smooth in the parameters, so truncation dominates down to ~1e-5. Measured worst
#: field (12 fields, DOP853) against jaxwalk's implicit gradient, relative: 6e-5 at
#: 1e-3 (`shank_length`, strongly curved), 6e-7 at 1e-4, 6e-8 at 1e-5, 2e-7 at 1e-6
#: (noise). Both gradient methods use it.
PARAM_STEP = 1e-5


class _Consts(NamedTuple):
    r: float
    D: float
    W: float
    A0: float
    B2: float
    B3: float
    B: float
    E: float
    M22: float
    M33: float
    J: float
    gM: float  # g Mtot r sin γ: the rolling term of ∂V/∂q1
    gW: float
    gB2: float
    gB3: float
    gB: float
    slope: float
    gravity: float
    mtot: float
    length: float


def _consts(p):
    mh, mt, ms = p["hip_mass"], p["thigh_mass"], p["shank_mass"]
    it, is_ = p["thigh_inertia"], p["shank_inertia"]
    lt, ls = p["thigh_length"], p["shank_length"]
    ct, cs = p["thigh_com"], p["shank_com"]
    r, slope, g = p["foot_radius"], p["slope"], p["gravity"]
    length = lt + ls
    D = length - r
    d = (D, D - ct, D - lt - cs)  # stance hip, thigh CoM, shank CoM from foot centre
    m = (mh, mt, ms)
    msw = mt + ms
    mtot = mh + 2.0 * msw
    W = sum(mi * di for mi, di in zip(m, d, strict=True)) + msw * D
    A0 = (
        mtot * r * r
        + sum(mi * di * di for mi, di in zip(m, d, strict=True))
        + msw * D * D
        + it
        + is_
    )
    B2, B3 = mt * ct + ms * lt, ms * cs
    return _Consts(
        r=r,
        D=D,
        W=W,
        A0=A0,
        B2=B2,
        B3=B3,
        B=B2 + B3,
        E=ms * lt * cs,
        M22=mt * ct * ct + ms * lt * lt + it,
        M33=ms * cs * cs + is_,
        J=mt * ct * ct + ms * (lt + cs) ** 2 + it + is_,
        gM=g * mtot * r * math.sin(slope),
        gW=g * W,
        gB2=g * B2,
        gB3=g * B3,
        gB=g * (B2 + B3),
        slope=slope,
        gravity=g,
        mtot=mtot,
        length=length,
    )


def params_from_model(model):
    """The parameter dict of a jaxwalk `KneedWalker` (floats)."""
    return {f: float(getattr(model, f)) for f in FIELDS}


# --- equations of motion -------------------------------------------------------------


def _free_equations(c, q1, q2, q3, u1, u2, u3):
    """Knee free: the symmetric mass matrix (upper triangle) and `f`."""
    r, D = c.r, c.D
    s12, s13, s23 = math.sin(q1 - q2), math.sin(q1 - q3), math.sin(q2 - q3)
    m11 = c.A0 + 2.0 * r * c.W * math.cos(q1)
    m12 = -c.B2 * (r * math.cos(q2) + D * math.cos(q1 - q2))
    m13 = -c.B3 * (r * math.cos(q3) + D * math.cos(q1 - q3))
    m23 = c.E * math.cos(q2 - q3)
    g = c.slope
    u11, u22, u33 = u1 * u1, u2 * u2, u3 * u3
    f1 = (
        r * c.W * math.sin(q1) * u11
        - c.B2 * (r * math.sin(q2) - D * s12) * u22
        - c.B3 * (r * math.sin(q3) - D * s13) * u33
        - c.gM
        + c.gW * math.sin(q1 - g)
    )
    f2 = -c.B2 * D * s12 * u11 - c.E * s23 * u33 - c.gB2 * math.sin(q2 - g)
    f3 = -c.B3 * D * s13 * u11 + c.E * s23 * u22 - c.gB3 * math.sin(q3 - g)
    return m11, m12, m13, c.M22, m23, c.M33, f1, f2, f3


def _locked_equations(c, q1, q2, u1, u2):
    """Knee locked: `(M11, M12, M22, f1, f2)`."""
    r, D = c.r, c.D
    s12 = math.sin(q1 - q2)
    m11 = c.A0 + 2.0 * r * c.W * math.cos(q1)
    m12 = -c.B * (r * math.cos(q2) + D * math.cos(q1 - q2))
    u11 = u1 * u1
    f1 = (
        r * c.W * math.sin(q1) * u11
        - c.B * (r * math.sin(q2) - D * s12) * u2 * u2
        - c.gM
        + c.gW * math.sin(q1 - c.slope)
    )
    f2 = -c.B * D * s12 * u11 - c.gB * math.sin(q2 - c.slope)
    return m11, m12, c.J, f1, f2


def _solve3(a, b, c_, d, e, f, y1, y2, y3):
    """Solve the symmetric system [[a b c][b d e][c e f]] x = y (cofactors)."""
    k11 = d * f - e * e
    k12 = c_ * e - b * f
    k13 = b * e - c_ * d
    det = a * k11 + b * k12 + c_ * k13
    k22 = a * f - c_ * c_
    k23 = b * c_ - a * e
    k33 = a * d - b * b
    return (
        (k11 * y1 + k12 * y2 + k13 * y3) / det,
        (k12 * y1 + k22 * y2 + k23 * y3) / det,
        (k13 * y1 + k23 * y2 + k33 * y3) / det,
    )


def _solve2(a, b, d, y1, y2):
    det = a * d - b * b
    return (d * y1 - b * y2) / det, (a * y2 - b * y1) / det


def _rhs_free(c):
    def rhs(t, y):
        q1, q2, q3, u1, u2, u3 = y.tolist()
        a, b, c_, d, e, f, f1, f2, f3 = _free_equations(c, q1, q2, q3, u1, u2, u3)
        return (u1, u2, u3, *_solve3(a, b, c_, d, e, f, f1, f2, f3))

    return rhs


def _rhs_locked(c):
    def rhs(t, y):
        q1, q2, u1, u2 = y.tolist()
        a, b, d, f1, f2 = _locked_equations(c, q1, q2, u1, u2)
        return (u1, u2, *_solve2(a, b, d, f1, f2))

    return rhs


def _rhs_free_numpy(c):
    # The same right-hand side with np.linalg.solve (kept for the timing comparison).
    def rhs(t, y):
        q1, q2, q3, u1, u2, u3 = y.tolist()
        a, b, c_, d, e, f, f1, f2, f3 = _free_equations(c, q1, q2, q3, u1, u2, u3)
        m = np.array([[a, b, c_], [b, d, e], [c_, e, f]])
        return np.concatenate([y[3:], np.linalg.solve(m, np.array([f1, f2, f3]))])

    return rhs


def mass_matrix(params, phase, q):
    """`M(q)`: `(3, 3)` knee free (`phase` 0), `(2, 2)` knee locked (`phase` 1)."""
    c = _consts(params)
    if phase == 0:
        a, b, c_, d, e, f, *_ = _free_equations(c, *q, 0.0, 0.0, 0.0)
        return np.array([[a, b, c_], [b, d, e], [c_, e, f]])
    a, b, d, *_ = _locked_equations(c, *q, 0.0, 0.0)
    return np.array([[a, b], [b, d]])


def forces(params, phase, q, qd):
    """`f(q, q̇)` with `M q̈ = f` (Coriolis/centrifugal and gravity)."""
    c = _consts(params)
    if phase == 0:
        return np.array(_free_equations(c, *q, *qd)[6:])
    return np.array(_locked_equations(c, *q, *qd)[3:])


def accelerations(params, phase, q, qd):
    """`q̈ = M⁻¹ f`."""
    c = _consts(params)
    if phase == 0:
        return np.array(_solve3(*_free_equations(c, *q, *qd)))
    return np.array(_solve2(*_locked_equations(c, *q, *qd)))


def energy(params, phase, q, qd):
    """`T + V`, J, with the stance foot centre at `(-r q1, r)` (jaxwalk's zero)."""
    c = _consts(params)
    m = mass_matrix(params, phase, q)
    qd = np.asarray(qd, dtype=float)
    q1, q2 = q[0], q[1]
    q3 = q[2] if phase == 0 else q[1]
    g, s = c.gravity, c.slope
    v = g * (
        c.mtot * c.r * (q1 * math.sin(s) + math.cos(s))
        + c.W * math.cos(q1 - s)
        - c.B2 * math.cos(q2 - s)
        - c.B3 * math.cos(q3 - s)
    )
    return 0.5 * float(qd @ m @ qd) + v


# --- impacts -------------------------------------------------------------------------


def _bodies(params, q1, q2, q3, u1, u2, u3):
    """`(mass, inertia, position, velocity, angular velocity)` of the five bodies
    (hip, stance thigh, stance shank, swing thigh, swing shank), slope frame."""
    p = params
    r = p["foot_radius"]
    lt, ct, cs = p["thigh_length"], p["thigh_com"], p["shank_com"]
    D = lt + p["shank_length"] - r
    s1, c1 = math.sin(q1), math.cos(q1)
    s2, c2 = math.sin(q2), math.cos(q2)
    s3, c3 = math.sin(q3), math.cos(q3)
    center = np.array([-r * q1, r])
    center_v = np.array([-r * u1, 0.0])

    def stance(dist):  # on the stance leg, `dist` from the foot centre
        return (
            center + dist * np.array([-s1, c1]),
            center_v + dist * u1 * np.array([-c1, -s1]),
        )

    hip, hip_v = stance(D)

    def swing(a, b):  # `a` down the thigh axis from the hip, then `b` down the shank
        pos = hip + a * np.array([s2, -c2]) + b * np.array([s3, -c3])
        vel = hip_v + a * u2 * np.array([c2, s2]) + b * u3 * np.array([c3, s3])
        return pos, vel

    mt, ms = p["thigh_mass"], p["shank_mass"]
    it, is_ = p["thigh_inertia"], p["shank_inertia"]
    return [
        (p["hip_mass"], 0.0, hip, hip_v, 0.0),
        (mt, it, *stance(D - ct), u1),
        (ms, is_, *stance(D - lt - cs), u1),
        (mt, it, *swing(ct, 0.0), u2),
        (ms, is_, *swing(lt, cs), u3),
    ]


def _angular_momentum(bodies, point):
    h = 0.0
    for m, inertia, pos, vel, w in bodies:
        d = pos - point
        h += m * (d[0] * vel[1] - d[1] * vel[0]) + inertia * w
    return h


def knee_strike(params, q, qd):
    """Plastic knee lock at the end of phase 0: `(q⁺, q̇⁺)` of the knee-locked phase.

    Conserved: the whole walker's angular momentum about the stance contact point
    and the swing leg's about the hip (the knee impulse is internal to the swing leg).
    """
    bodies = _bodies(params, *q, *qd)
    r = params["foot_radius"]
    contact = np.array([-r * q[0], 0.0])
    hip = bodies[0][2]
    h_all = _angular_momentum(bodies, contact)
    h_leg = _angular_momentum(bodies[3:], hip)
    qp = np.array([q[0], q[1]])
    m = mass_matrix(params, 1, qp)
    return qp, np.linalg.solve(m, np.array([h_all - h_leg, h_leg]))


def heel_strike(params, q, qd):
    """Plastic heel strike at the end of phase 1, with the legs swapped: `(q⁺, q̇⁺)`
    of the knee-locked model, `q⁺ = (q2, q1)`.

    Conserved: the whole walker's angular momentum about the new contact point and
    the trailing (old stance) leg's about the hip (the trailing foot lifts off freely).
    """
    q1, q2 = q
    bodies = _bodies(params, q1, q2, q2, qd[0], qd[1], qd[1])
    hip = bodies[0][2]
    D = params["thigh_length"] + params["shank_length"] - params["foot_radius"]
    contact = np.array([hip[0] + D * math.sin(q2), 0.0])
    h_all = _angular_momentum(bodies, contact)
    h_leg = _angular_momentum(bodies[1:3], hip)
    qp = np.array([q2, q1])
    m = mass_matrix(params, 1, qp)
    return qp, np.linalg.solve(m, np.array([h_all - h_leg, h_leg]))


# --- the stride map ------------------------------------------------------------------


class Stride(NamedTuple):
    """One step from a section state to the next.

    `x`: next section state `(q1, q̇1, q̇2)` (NaN if the step failed); `step_time` (s);
    `step_length` (m, along the slope); `nfev`: right-hand-side evaluations, total
    and `nfev_phases` per phase; `event_times`: knee strike and heel strike (s from
    the start of the step); `impact_losses`: kinetic energy change at the knee
    strike and at the heel strike (J, negative); `ok`, `message`.
    """

    x: np.ndarray
    step_time: float
    step_length: float
    nfev: int
    nfev_phases: tuple
    event_times: tuple
    impact_losses: tuple
    ok: bool
    message: str


def _event(fn, direction=-1):
    fn.terminal = True
    fn.direction = direction
    return fn


def _knee_flexion(t, y):
    # Zero at the start (knee straight), positive while flexed: the knee strike is
    # its down-crossing; the start (from zero, up) is not a crossing.
    return y[1] - y[2]


def _heel_guard(t, y):
    q1, q2 = y[0], y[1]
    return q1 + q2 + max(ARM_ANGLE - (q2 - q1), 0.0)


def _stance_down(t, y):
    return math.cos(y[0])


_KNEE_EVENTS = (_event(_knee_flexion), _event(_stance_down))
_HEEL_EVENTS = (_event(_heel_guard), _event(_stance_down))


def _failed(nfev, msg):
    _COUNT[1] += sum(nfev)
    nan = float("nan")
    return Stride(np.full(3, nan), nan, nan, sum(nfev), tuple(nfev), (), (), False, msg)


def _kinetic(params, phase, q, qd):
    qd = np.asarray(qd, dtype=float)
    return 0.5 * float(qd @ mass_matrix(params, phase, q) @ qd)


#: Strides and RHS evaluations since the last reset (for the timings).
_COUNT = [0, 0]


def stride(params, x, method="DOP853", rtol=TOL, atol=TOL, _consts_=None):
    """The stride map: one step (knee free, knee strike, knee locked, heel strike,
    leg swap) from the section state `x = (q1, q̇1, q̇2)` just after a heel strike.

    `method`: a `solve_ivp` method ("DOP853", "RK45", ...). Returns a `Stride`.
    """
    p = params
    c = _consts(p) if _consts_ is None else _consts_
    _COUNT[0] += 1
    t_bound = TIME_BOUND * math.sqrt(c.length / c.gravity)
    x0, x1, x2 = (float(v) for v in x)
    y0 = np.array([x0, -x0, -x0, x1, x2, x2])
    nfev = []
    sol = solve_ivp(
        _rhs_free(c),
        (0.0, t_bound),
        y0,
        method=method,
        rtol=rtol,
        atol=atol,
        events=_KNEE_EVENTS,
    )
    nfev.append(sol.nfev)
    if sol.t_events[0].size == 0:
        return _failed(nfev, "no knee strike" if sol.status == 0 else sol.message)
    t_knee = float(sol.t_events[0][0])
    y = sol.y_events[0][0]
    qk, qdk = knee_strike(p, y[:3], y[3:])
    loss_knee = _kinetic(p, 1, qk, qdk) - _kinetic(p, 0, y[:3], y[3:])
    sol = solve_ivp(
        _rhs_locked(c),
        (0.0, t_bound),
        np.concatenate([qk, qdk]),
        method=method,
        rtol=rtol,
        atol=atol,
        events=_HEEL_EVENTS,
    )
    nfev.append(sol.nfev)
    _COUNT[1] += sum(nfev)
    if sol.t_events[0].size == 0:
        return _failed(nfev, "no heel strike" if sol.status == 0 else sol.message)
    t_heel = float(sol.t_events[0][0])
    y = sol.y_events[0][0]
    q1, q2 = float(y[0]), float(y[1])
    # The swing foot centre is at C + D (e(q1) - e(q2)); the stance foot centre
    # started at -r x0 along the slope.
    step_length = -c.r * (q1 - x0) - c.D * (math.sin(q1) - math.sin(q2))
    qh, qdh = heel_strike(p, y[:2], y[2:])
    loss_heel = _kinetic(p, 1, qh, qdh) - _kinetic(p, 1, y[:2], y[2:])
    return Stride(
        x=np.array([qh[0], qdh[0], qdh[1]]),
        step_time=t_knee + t_heel,
        step_length=step_length,
        nfev=sum(nfev),
        nfev_phases=tuple(nfev),
        event_times=(t_knee, t_knee + t_heel),
        impact_losses=(loss_knee, loss_heel),
        ok=True,
        message="",
    )


def speed(params, x, method="DOP853", rtol=TOL, atol=TOL):
    """Horizontal speed of the step from `x`: `step_length cos(slope) / step_time`."""
    s = stride(params, x, method, rtol, atol)
    return s.step_length * math.cos(params["slope"]) / s.step_time


# --- gaits ---------------------------------------------------------------------------


class Gait(NamedTuple):
    """A period-1 gait: the fixed point `x = P(x)` and what the step does there.

    `nstrides`: stride-map evaluations by the root finder; `nfev`: their total
    right-hand-side evaluations; `residual`: `max |P(x) - x|`.
    """

    state: np.ndarray
    speed: float
    step_time: float
    step_length: float
    residual: float
    nstrides: int
    nfev: int
    success: bool
    message: str


def default_guess(params):
    """A guess near the GB/T walker's period-1 gait (rates scaled by sqrt(g/L))."""
    w = math.sqrt(params["gravity"] / (params["thigh_length"] + params["shank_length"]))
    return np.array([0.771108, -0.648875 * w, 0.379990 * w])


def find_gait(
    params, guess=None, method="DOP853", rtol=TOL, atol=TOL, xtol=1e-12, tol=1e-9
):
    """Solve `P(x) = x` with `scipy.optimize.root(method="hybr")` (MINPACK's Powell
    hybrid method, forward-difference Jacobian then Broyden updates).

    `xtol`: hybr's relative step tolerance. The stride map is only good to ~1e-11,
    so hybr may stop with "not making good progress" once it sits in that noise;
    the gait counts as found if the residual is below `tol`.
    """
    c = _consts(params)
    x0 = default_guess(params) if guess is None else np.asarray(guess, dtype=float)
    count = [0, 0]

    def residual(x):
        s = stride(params, x, method, rtol, atol, _consts_=c)
        count[0] += 1
        count[1] += s.nfev
        if not s.ok:
            return np.full(3, 1e6)
        return s.x - x

    # hybr's default forward-difference step (sqrt(machine eps)·|x|) is fine: the
    # integration error is smooth in x, and larger steps did not save iterations.
    sol = root(residual, x0, method="hybr", options=dict(xtol=xtol))
    x = sol.x
    s = stride(params, x, method, rtol, atol, _consts_=c)
    count[0] += 1
    count[1] += s.nfev
    res = float(np.max(np.abs(s.x - x))) if s.ok else float("inf")
    ok = s.ok and res <= tol
    return Gait(
        state=x,
        speed=s.step_length * math.cos(params["slope"]) / s.step_time,
        step_time=s.step_time,
        step_length=s.step_length,
        residual=res,
        nstrides=count[0],
        nfev=count[1],
        success=ok,
        message=sol.message,
    )


def _stride_outputs(params, x, method, rtol, atol):
    """`(P(x), speed)` as one vector of 4."""
    s = stride(params, x, method, rtol, atol)
    if not s.ok:
        raise RuntimeError(f"stride failed: {s.message}")
    v = s.step_length * math.cos(params["slope"]) / s.step_time
    return np.append(s.x, v)


def _state_jacobian(params, x, h, method, rtol, atol):
    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        hi = _stride_outputs(params, x + e, method, rtol, atol)
        lo = _stride_outputs(params, x - e, method, rtol, atol)
        cols.append((hi - lo) / (2 * h))
    return np.stack(cols, axis=-1)  # (4, 3): rows P(x) then speed


def stride_jacobian(params, x, h=JAC_STEP, method="DOP853", rtol=TOL, atol=TOL):
    """`∂P/∂x` `(3, 3)` by central differences with step `h` (see `JAC_STEP`)."""
    return _state_jacobian(params, x, h, method, rtol, atol)[:3]


def multipliers(params, x, h=JAC_STEP, method="DOP853", rtol=TOL, atol=TOL):
    """Floquet multipliers: eigenvalues of the stride Jacobian at the fixed point `x`,
    largest modulus first."""
    lam = np.linalg.eigvals(stride_jacobian(params, x, h, method, rtol, atol))
    return lam[np.argsort(-np.abs(lam))]


def _param_step(value, rel_step):
    return rel_step * (abs(value) if value != 0 else 1.0)


def _param_derivative(fn, params, name, rel_step):
    """d fn(params) / d params[name]: central on a relative step, or a second-order
    forward difference for a field at zero (`hip_mass`: negative is unphysical)."""
    p0 = params[name]
    h = _param_step(p0, rel_step)

    def at(v):
        return np.asarray(fn({**params, name: v}), dtype=float)

    if p0 == 0:
        return (-3 * at(p0) + 4 * at(p0 + h) - at(p0 + 2 * h)) / (2 * h)
    return (at(p0 + h) - at(p0 - h)) / (2 * h)


def speed_gradient_resolve(
    params,
    fields=None,
    guess=None,
    rel_step=PARAM_STEP,
    method="DOP853",
    rtol=TOL,
    atol=TOL,
):
    """d speed / d field by central differences of re-solved gaits (each solve warm
    started from the base gait): a dict over `fields` (default: all 12)."""
    fields = FIELDS if fields is None else fields
    base = find_gait(params, guess, method, rtol, atol)
    if not base.success:
        raise RuntimeError(f"no gait at the base parameters: {base.message}")

    def gait_speed(p):
        g = find_gait(p, base.state, method, rtol, atol)
        if not g.success:
            raise RuntimeError(f"no gait: {g.message}")
        return g.speed

    return {
        f: float(_param_derivative(gait_speed, params, f, rel_step)) for f in fields
    }


def speed_gradient_implicit(
    params,
    x,
    fields=None,
    h=JAC_STEP,
    rel_step=PARAM_STEP,
    method="DOP853",
    rtol=TOL,
    atol=TOL,
):
    """d speed / d field by the implicit function theorem at the fixed point `x`:
    `dx*/dp = -(P_x - I)⁻¹ P_p`, `dv/dp = v_x dx*/dp + v_p`, with every partial by
    central differences of single strides (6 + 2 per field). A dict over `fields`."""
    fields = FIELDS if fields is None else fields
    x = np.asarray(x, dtype=float)
    jx = _state_jacobian(params, x, h, method, rtol, atol)
    px, vx = jx[:3], jx[3]
    lhs = px - np.eye(3)
    out = {}
    for f in fields:
        d = _param_derivative(
            lambda p: _stride_outputs(p, x, method, rtol, atol), params, f, rel_step
        )
        dx = -np.linalg.solve(lhs, d[:3])
        out[f] = float(vx @ dx + d[3])
    return out


# --- self-check against jaxwalk, and timings -------------------------------------------


def _timed(fn, repeats):
    """`(value, median seconds, strides per call, RHS evaluations per call)`."""
    out = fn()  # warm-up, and the value
    times = []
    for _ in range(repeats):
        _COUNT[:] = [0, 0]
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times), _COUNT[0], _COUNT[1]


def _rhs_cost(params, x, calls=20000):
    """Microseconds per knee-free RHS call: cofactor solve vs `np.linalg.solve`."""
    c = _consts(params)
    y = np.array([x[0], -x[0], -x[0], x[1], x[2], x[2]])
    out = []
    for fn in (_rhs_free(c), _rhs_free_numpy(c)):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn(0.0, y)
        out.append((time.perf_counter() - t0) / calls * 1e6)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="timing repeats (median)")
    args = ap.parse_args()
    n = args.repeats

    import jax

    jax.config.update("jax_enable_x64", True)
    import jaxwalk as jw

    model = jw.presets.gb_female()
    params = params_from_model(model)
    assert params == GB_FEMALE, "GB_FEMALE is out of date with jaxwalk's preset"
    g = jw.find_gait(model)
    sens = jw.sensitivity(model, "speed", guess=g)
    x_jw = np.asarray(g.state)
    lam_jw = np.asarray(g.multipliers)
    lam_jw = lam_jw[np.argsort(-np.abs(lam_jw))]
    grad_jw = {f: float(getattr(sens.gradient, f)) for f in FIELDS}
    print(f"jaxwalk gait: state {x_jw}, speed {float(g.speed):.12f} m/s")
    print(f"  multipliers {np.real_if_close(lam_jw)}")
    cof, npy = _rhs_cost(params, x_jw)
    print(
        f"knee-free RHS call: {cof:.2f} us (cofactors), {npy:.2f} us (np.linalg.solve)"
    )

    rows = []
    for method in ("DOP853", "RK45"):
        print(f"\n=== {method}, rtol = atol = {TOL:g} ===")
        s, t_stride, k_stride, f_stride = _timed(
            lambda m=method: stride(params, x_jw, m), 10 * n
        )
        print(
            f"stride from jaxwalk's x*: |P(x) - x| = {np.max(np.abs(s.x - x_jw)):.1e}; "
            f"nfev {s.nfev} (knee free {s.nfev_phases[0]}, "
            f"knee locked {s.nfev_phases[1]})"
        )
        gait, t_gait, k_gait, f_gait = _timed(
            lambda m=method: find_gait(params, method=m), n
        )
        print(
            f"find_gait (default guess): {gait.message.strip()} "
            f"({gait.nstrides} strides), residual {gait.residual:.1e}"
        )
        print(f"  state {gait.state}")
        print(f"  |state - jaxwalk| = {np.max(np.abs(gait.state - x_jw)):.1e}")
        print(f"  |speed - jaxwalk| = {abs(gait.speed - float(g.speed)):.1e}")
        lam, t_lam, k_lam, f_lam = _timed(
            lambda m=method, x=gait.state: multipliers(params, x, method=m), n
        )
        print(f"  multipliers {np.real_if_close(lam)}")
        print(f"  |multipliers - jaxwalk| = {np.max(np.abs(lam - lam_jw)):.1e}")
        g_res, t_res, k_res, f_res = _timed(
            lambda m=method, x=gait.state: speed_gradient_resolve(
                params, guess=x, method=m
            ),
            max(1, n // 2),
        )
        g_imp, t_imp, k_imp, f_imp = _timed(
            lambda m=method, x=gait.state: speed_gradient_implicit(params, x, method=m),
            n,
        )
        print("  d speed / d field: jaxwalk, and relative errors of the baselines")
        print(f"  {'field':<15}{'jaxwalk':>16}{'resolve':>10}{'implicit':>10}")
        worst = [0.0, 0.0]
        for f in FIELDS:
            ref = grad_jw[f]
            e_res = abs(g_res[f] - ref) / abs(ref)
            e_imp = abs(g_imp[f] - ref) / abs(ref)
            worst = [max(worst[0], e_res), max(worst[1], e_imp)]
            print(f"  {f:<15}{ref:>16.10f}{e_res:>10.1e}{e_imp:>10.1e}")
        print(f"  {'worst':<15}{'':>16}{worst[0]:>10.1e}{worst[1]:>10.1e}")
        rows += [
            (method, "stride", t_stride, k_stride, f_stride),
            (method, "find_gait", t_gait, k_gait, f_gait),
            (method, "multipliers (FD)", t_lam, k_lam, f_lam),
            (method, "gradient, resolve (12 fields)", t_res, k_res, f_res),
            (method, "gradient, implicit (12 fields)", t_imp, k_imp, f_imp),
        ]

    _, t_fg, _, _ = _timed(lambda: jax.block_until_ready(jw.find_gait(model).speed), n)
    _, t_se, _, _ = _timed(
        lambda: jax.block_until_ready(jw.sensitivity(model, guess=g).value), n
    )
    print(f"\ntimings (median of {n}; stride: of {10 * n})")
    print(f"  {'method':<8}{'what':<32}{'ms':>10}{'strides':>9}{'nfev':>9}")
    for method, what, t, k, f in rows:
        print(f"  {method:<8}{what:<32}{t * 1e3:>10.2f}{k:>9}{f:>9}")
    print(f"  {'jaxwalk':<8}{'find_gait (warm)':<32}{t_fg * 1e3:>10.2f}")
    print(f"  {'jaxwalk':<8}{'sensitivity speed (warm)':<32}{t_se * 1e3:>10.2f}")


if __name__ == "__main__":
    main()
