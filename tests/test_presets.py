"""Walkers from real bodies: de Leva (1996) and the paper's GB/T Table 1."""

import numpy as np
import pytest

import jaxwalk as jw
from jaxwalk.presets import DE_LEVA


def test_de_leva_reference_female_reproduces_the_table():
    # The reference sample's own stature: lengths are the table's mean lengths.
    m = jw.presets.from_body(1.735, 61.9, "female")
    np.testing.assert_allclose(m.thigh_length, 0.3685)
    np.testing.assert_allclose(m.thigh_mass, 0.1478 * 61.9)
    np.testing.assert_allclose(m.thigh_com, 0.3612 * 0.3685)
    np.testing.assert_allclose(m.thigh_inertia, 0.1478 * 61.9 * (0.369 * 0.3685) ** 2)
    np.testing.assert_allclose(m.shank_length, 0.4323 + 0.039 * 1.735)
    np.testing.assert_allclose(m.shank_com, 0.4416 * 0.4323)
    np.testing.assert_allclose(m.shank_inertia, 0.0481 * 61.9 * (0.271 * 0.4323) ** 2)
    np.testing.assert_allclose(m.foot_radius, 0.4 * (m.thigh_length + m.shank_length))
    assert float(m.hip_mass) == 0.0


def test_de_leva_male_scales_with_height_and_mass():
    a = jw.presets.from_body(1.741, 73.0, "male")
    b = jw.presets.from_body(2 * 1.741, 2 * 73.0, "male")
    np.testing.assert_allclose(a.thigh_length, 0.4222)
    np.testing.assert_allclose(b.thigh_length, 2 * a.thigh_length)
    np.testing.assert_allclose(b.thigh_mass, 2 * a.thigh_mass)
    np.testing.assert_allclose(b.shank_inertia, 8 * a.shank_inertia)  # m L²
    assert DE_LEVA["male"]["thigh"]["mass"] == 14.16


def test_measured_lengths_override_and_foot_is_lumped():
    m = jw.presets.from_body(1.70, 60, "female", thigh_length=0.40, shank_length=0.46)
    base = jw.presets.from_body(1.70, 60, "female")
    assert float(m.thigh_length) == 0.40 and float(m.shank_length) == 0.46
    np.testing.assert_allclose(
        m.thigh_com / m.thigh_length, base.thigh_com / base.thigh_length
    )
    f = jw.presets.from_body(1.70, 60, "female", include_foot=True)
    np.testing.assert_allclose(f.shank_mass, base.shank_mass + 0.0129 * 60)
    # The lumped foot sits at the ankle, below the shank's own CoM.
    assert float(f.shank_com) > float(base.shank_com)
    # Parallel axes: inertia about the knee is additive.
    about_knee = lambda s: s.shank_inertia + s.shank_mass * s.shank_com**2  # noqa: E731
    ankle = base.shank_length - 0.039 * 1.70
    np.testing.assert_allclose(
        about_knee(f), about_knee(base) + 0.0129 * 60 * ankle**2, rtol=1e-12
    )


def test_gbt_table_at_reference_is_the_paper_walker():
    m = jw.presets.from_body(1.57, 52.0, "female", table="gbt17245")
    g = jw.presets.gb_female()
    for k in g.__dataclass_fields__:
        np.testing.assert_allclose(getattr(m, k), getattr(g, k), rtol=1e-14)


def test_the_kneed_anchor_is_the_paper_walker():
    # `KneedWalker.anchor` builds the GB/T walker from the table in its own module;
    # it must be `gb_female()` to the bit (the homotopy fallback and the CLI start
    # from it).
    anchor, _ = jw.KneedWalker.anchor()
    paper = jw.presets.gb_female()
    for name in type(paper).__dataclass_fields__:
        assert float(getattr(anchor, name)) == float(getattr(paper, name)), name


def test_from_body_errors():
    with pytest.raises(ValueError, match="height must be a positive"):
        jw.presets.from_body(-1.7, 60, "female")
    with pytest.raises(ValueError, match="sex must be"):
        jw.presets.from_body(1.7, 60, "f")
    with pytest.raises(ValueError, match="only the adult female"):
        jw.presets.from_body(1.7, 60, "male", table="gbt17245")
    with pytest.raises(ValueError, match="table must be"):
        jw.presets.from_body(1.7, 60, "male", table="winter")


def test_a_de_leva_woman_walks(gbt_gait):
    m = jw.presets.from_body(1.65, 58.0, "female")
    g = jw.find_gait(m, gbt_gait)
    assert 0.8 < float(g.speed) < 2.5
