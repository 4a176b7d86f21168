"""Draw docs/images/walker_diagram.png: the kneed walker with its angles, segments,
centres of mass, round feet and the slope, in one pose computed by jaxwalk itself.

Every position comes from `KneedWalker.points` and `KneedWalker.pose` (slope frame),
turned into the world frame with the rotation of docs/model.md, so the drawing
follows the code's conventions: each angle is a segment's absolute angle from the
slope normal, counter-clockwise positive, of the vector from its distal end up to
its proximal end.

Run: `python docs/scripts/walker_diagram.py` (a few seconds).
"""

from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Arc  # noqa: E402

import jaxwalk as jw  # noqa: E402

OUT = Path(__file__).resolve().parent.parent / "images" / "walker_diagram.png"

#: A late-swing pose, knee free (phase 0): the stance leg leaning forward
#: (`q1 < 0`: the hip ahead of the foot), the swing thigh and shank ahead
#: (`q2, q3 > 0`), the knee flexed by `q2 - q3`.
Q = np.array([-0.2, 0.5, 0.15])
SLOPE = 0.2
#: The preset's foot (0.4 L) has its centre 3 cm below the knee, which hides the
#: knee; a smaller one, stated in the caption, keeps every label apart.
FOOT_RADIUS = 0.12
KNEE_FREE = 0

STANCE, SWING, NORMAL, DIM = "#1f5fa8", "#c0392b", "#7f8c8d", "#2c3e50"


def world(p, slope):
    """Slope frame `(x, y)` to world `(X, Y)`: `X = x cos γ + y sin γ`,
    `Y = -x sin γ + y cos γ`."""
    p = np.asarray(p, dtype=float)
    c, s = np.cos(slope), np.sin(slope)
    return np.stack([p[..., 0] * c + p[..., 1] * s, -p[..., 0] * s + p[..., 1] * c], -1)


def up(q):
    """The slope-frame unit vector from a segment's distal end to its proximal end."""
    return np.array([-np.sin(q), np.cos(q)])


def angle_mark(ax, origin, q, slope, radius, label, color, label_radius=None):
    """The angle `q` from the slope normal at `origin` (both slope-frame), drawn in
    the world: a dashed normal, an arc from it to the segment, and the label."""
    normal_deg = 90.0 - np.degrees(slope)  # the slope normal's world direction
    seg_deg = normal_deg + np.degrees(q)  # counter-clockwise positive
    o = world(origin, slope)
    tip = o + 1.25 * radius * np.array(
        [np.cos(np.radians(normal_deg)), np.sin(np.radians(normal_deg))]
    )
    ax.plot(*np.stack([o, tip]).T, ls="--", lw=1.0, color=NORMAL, zorder=1)
    lo, hi = sorted([normal_deg, seg_deg])
    ax.add_patch(
        Arc(o, 2 * radius, 2 * radius, theta1=lo, theta2=hi, color=color, lw=1.6)
    )
    # A narrow angle's label goes outside the wedge, beyond the segment.
    if abs(q) > 0.3:
        mid = np.radians(0.5 * (lo + hi))
    else:
        mid = np.radians(seg_deg + np.sign(q) * 9.0)
    r = label_radius or radius * 1.35
    ax.text(
        o[0] + r * np.cos(mid),
        o[1] + r * np.sin(mid),
        label,
        color=color,
        fontsize=15,
        ha="center",
        va="center",
    )


def dimension(ax, a, b, label, offset, color=DIM, fontsize=12):
    """A dimension line parallel to `a`-`b` (world), shifted by `offset` (world),
    its label beside it on the side away from the segment."""
    a, b = np.asarray(a) + offset, np.asarray(b) + offset
    ax.annotate(
        "",
        xy=b,
        xytext=a,
        arrowprops=dict(arrowstyle="<->", color=color, lw=1.0, shrinkA=0, shrinkB=0),
    )
    for end in (a, b):  # extension lines back to the segment
        ax.plot(*np.stack([end, end - 0.9 * offset]).T, color=color, lw=0.5)
    m = 0.5 * (a + b) + 0.012 * offset / np.linalg.norm(offset)
    ha = "right" if offset[0] < 0 else "left"
    ax.text(*m, label, color=color, fontsize=fontsize, ha=ha, va="center")


def main():
    walker = jw.presets.gb_female(foot_radius=FOOT_RADIUS, slope=SLOPE)
    g = SLOPE
    r = float(walker.foot_radius)
    pts = {k: np.asarray(v) for k, v in walker.points(KNEE_FREE, Q).items()}
    com, _ = walker.pose(KNEE_FREE, Q)
    com = np.asarray(com)
    q1, q2, q3 = Q
    hip, s_knee, w_knee = pts["hip"], pts["stance_knee"], pts["swing_knee"]
    s_center, w_center = pts["stance_center"], pts["swing_center"]
    s_end = s_center - r * up(q1)  # the leg's end on the leg axis, slope frame
    w_end = w_center - r * up(q3)
    contact = np.array([s_center[0], 0.0])  # the rolling contact: below the centre
    clearance = w_center[1] - r
    assert clearance > 0, f"the drawn swing foot is {clearance:.3f} m into the slope"

    fig, ax = plt.subplots(figsize=(13, 8.4), dpi=130)
    W = lambda p: world(p, g)  # noqa: E731

    # The slope, and γ against the horizontal, at its lower end.
    xs = contact[0] + np.array([-0.58, 0.72])
    ground = W(np.stack([xs, [0.0, 0.0]], -1))
    ax.fill(
        [*ground[:, 0], ground[1, 0], ground[0, 0]],
        [*ground[:, 1], ground[1, 1] - 0.12, ground[1, 1] - 0.12],
        color="#ecf0f1",
        zorder=0,
    )
    ax.plot(*ground.T, color="k", lw=1.5)
    base = ground[1]
    ax.plot([base[0] - 0.36, base[0]], [base[1], base[1]], color=DIM, lw=1.0)
    ax.add_patch(
        Arc(base, 0.56, 0.56, theta1=180 - np.degrees(g), theta2=180, color=DIM, lw=1.4)
    )
    ax.text(base[0] - 0.35, base[1] + 0.012, "γ", fontsize=16, color=DIM, va="bottom")
    ax.text(base[0] - 0.36, base[1] - 0.012, "slope γ against the horizontal",
            fontsize=11, color=DIM, va="top")  # fmt: skip
    ax.text(*(W(np.array([contact[0] + 0.58, 0.06]))), "x: down the slope, y: normal to it", fontsize=10,
            color=DIM, rotation=-np.degrees(g), ha="center", va="bottom")  # fmt: skip

    # Round feet: the arc about each shank's axis, its centre on the axis at R from
    # the leg's end, and the stance foot's rolling contact straight below its centre.
    for center, q, color in ((s_center, q1, STANCE), (w_center, q3, SWING)):
        c = W(center)
        d = W(center - r * up(q)) - c
        down = np.degrees(np.arctan2(d[1], d[0]))
        ax.add_patch(
            Arc(
                c, 2 * r, 2 * r, theta1=down - 40, theta2=down + 40, color=color, lw=3.5
            )
        )
        ax.plot(*c, "+", color=color, ms=12, mew=2, zorder=6)
    ax.plot(*np.stack([W(s_center), W(contact)]).T, color="k", lw=1.0)
    ax.text(*(0.5 * (W(s_center) + W(contact)) + [-0.012, 0.0]), "R", fontsize=15,
            ha="right", va="center")  # fmt: skip
    ax.plot(*W(contact), "o", color="k", ms=7, zorder=7)
    ax.annotate(
        "rolling contact: the foot rolls without slipping,\n"
        "its centre at (−R q1, R) in the slope frame",
        xy=W(contact),
        xytext=W(contact) + np.array([-0.5, -0.15]),
        fontsize=11,
        arrowprops=dict(arrowstyle="-", color="k", lw=0.8),
    )

    # Segments: the stance leg (rigid, knee locked), the swing thigh and shank.
    for a, b, color in (
        (s_end, s_knee, STANCE),
        (s_knee, hip, STANCE),
        (hip, w_knee, SWING),
        (w_knee, w_end, SWING),
    ):
        ax.plot(*np.stack([W(a), W(b)]).T, color=color, lw=5, solid_capstyle="round")
    for p, color in ((hip, "k"), (s_knee, STANCE), (w_knee, SWING)):
        ax.plot(*W(p), "o", color=color, ms=10, zorder=8)
    ax.text(*(W(hip) + [0.0, 0.035]), "hip", fontsize=14, ha="center")
    ax.text(*(W(w_knee) + [0.03, 0.0]), "swing knee", fontsize=13, color=SWING,
            va="center")  # fmt: skip

    # Centres of mass: `pose` lists hip, stance thigh, stance shank, swing thigh,
    # swing shank.
    for i, color in ((1, STANCE), (2, STANCE), (3, SWING), (4, SWING)):
        ax.plot(
            *W(com[i]), marker="o", ms=13, mfc="white", mec=color, mew=2.2, zorder=9
        )
        ax.plot(*W(com[i]), marker="o", ms=4, color=color, zorder=10)

    # Lengths, dimensioned on the straight stance leg (to its left).
    n1 = W(np.array([np.cos(q1), np.sin(q1)]))  # the stance leg's unit normal
    dimension(ax, W(hip), W(com[1]), "$c_t$\nthigh_com", -0.05 * n1)
    dimension(ax, W(s_knee), W(com[2]), "$c_s$\nshank_com", -0.05 * n1)
    dimension(ax, W(hip), W(s_knee), "$l_t$\nthigh_length", -0.25 * n1)
    dimension(ax, W(s_knee), W(s_end), "$l_s$\nshank_length", -0.25 * n1)
    ax.text(*(W(s_knee) + 0.025 * n1), "stance knee", fontsize=13, color=STANCE,
            va="center")  # fmt: skip

    # The angles, each between the slope normal (dashed) and the segment, measured
    # at a point of the segment's axis: the foot centre for q1 and q3, the swing
    # knee for q2.
    angle_mark(ax, s_center, q1, g, 0.15, "$q_1$", STANCE, label_radius=0.19)
    angle_mark(ax, w_knee, q2, g, 0.16, "$q_2$", SWING)
    angle_mark(ax, w_center, q3, g, 0.14, "$q_3$", SWING, label_radius=0.15)

    handles = [
        plt.Line2D(
            [], [], color=STANCE, lw=5, label="stance leg, angle q1 (knee locked)"
        ),
        plt.Line2D([], [], color=SWING, lw=5, label="swing thigh q2, swing shank q3"),
        plt.Line2D(
            [],
            [],
            ls="",
            marker="o",
            ms=12,
            mfc="white",
            mec="k",
            mew=2,
            label="segment centre of mass",
        ),  # fmt: skip
        plt.Line2D(
            [],
            [],
            ls="",
            marker="+",
            ms=12,
            color="k",
            mew=2,
            label="foot arc centre, on the shank axis",
        ),  # fmt: skip
        plt.Line2D([], [], ls="--", color=NORMAL, label="slope normal"),
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=12)
    fig.text(
        0.02,
        0.02,
        "Angles are absolute, from the slope normal, counter-clockwise positive, of "
        "each segment\nfrom its distal to its proximal end: e(q) = (−sin q, cos q). "
        "Knee free (phase 0): the knee locks when q2 − q3 falls to 0.\n"
        "The section state after heel strike is x = (q1, q̇1, q̇2), where "
        "q2 = q3 = −q1.\n"
        f"Drawn by jaxwalk's KneedWalker.points and .pose at q = ({q1:+.2f}, "
        f"{q2:+.2f}, {q3:+.2f}) rad, GB/T 17245-2004 female legs, γ = {g} rad;\n"
        f"R = {r:.2f} m here for legibility (the preset's is 0.4 L = 0.31 m).",
        fontsize=11,
        va="bottom",
    )
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_xlim(ground[0, 0], ground[1, 0])
    ax.set_ylim(ground[1, 1] - 0.1, W(hip)[1] + 0.13)
    fig.subplots_adjust(left=0.01, right=0.7, top=0.99, bottom=0.14)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT)
    print(f"wrote {OUT}; swing foot {clearance * 1e3:.0f} mm above the slope")


if __name__ == "__main__":
    main()
