"""The paper's four studies (its Figs 4-7): axes, ranges, curves and the two
readings of its foot radius; Pearson's r as the paper reports it."""

import math

import numpy as np

from .. import _axes as axes

__all__ = [
    "FIGURES",
    "RADII",
    "READINGS",
    "SLOPES",
    "curve_axis",
    "curve_label",
    "pearson",
]


#: The paper's four studies: x axis (builder, range) and the three curves.
FIGURES = {
    "fig4": dict(
        name="shank_length",
        title="Speed vs shank length (+ foot height), thigh fixed",
        xlabel="shank length + foot height (m)",
        x=(0.38, 0.48),
        axis=lambda v, reading: axes.shank_length(v),
        curves="radius",
    ),
    "fig5": dict(
        name="shank_ratio",
        title="Speed vs (shank + foot height) / leg length, leg fixed",
        xlabel="shank / leg length",
        x=(0.50, 0.56),
        axis=lambda v, reading: axes.shank_ratio(v),
        curves="radius",
    ),
    "fig6": dict(
        name="leg_length",
        title="Speed vs leg length (whole-leg scaling)",
        xlabel="leg length (m)",
        x=(0.71, 1.00),
        axis=lambda v, reading: axes.leg_length(v),
        curves="radius",
    ),
    "fig7": dict(
        name="foot_radius",
        title="Speed vs foot radius, three slopes",
        xlabel="foot radius",
        x=(0.395, 0.435),
        axis=lambda v, reading: (
            axes.field("foot_radius", v)
            if reading == "metres"
            else axes.foot_radius_fraction(v)
        ),
        curves="slope",
    ),
}


RADII = (0.40, 0.41, 0.42)


SLOPES = (0.20, 0.21, 0.22)


#: The two readings of the paper's foot radius: metres, or a fraction of leg length.
READINGS = ("fraction", "metres")


def pearson(x, y):
    """Pearson correlation `r` and its two-sided p-value (t test, `n - 2` degrees of
    freedom); `(nan, nan)` for fewer than 3 points or a constant series."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = len(x)
    if n < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan, math.nan
    r = float(np.corrcoef(x, y)[0, 1])
    r = max(min(r, 1.0), -1.0)
    df = n - 2
    if abs(r) == 1.0:
        return r, 0.0
    t2 = r * r * df / (1 - r * r)
    import jax
    import jax.scipy.special as jss

    with jax.enable_x64(True):
        p = float(jss.betainc(df / 2, 0.5, df / (df + t2)))
    return r, p


def curve_axis(kind, reading):
    if kind == "slope":
        return axes.field("slope", SLOPES)
    if reading == "metres":
        return axes.field("foot_radius", RADII)
    return axes.foot_radius_fraction(RADII)


def curve_label(kind, reading, value):
    if kind == "slope":
        return f"γ = {value:.2f} rad"
    return f"r = {value:.2f} m" if reading == "metres" else f"r = {value:.2f} × L"
