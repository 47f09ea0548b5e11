"""The FSC and the cascade Γ against the rule table of Fig. 3 and independent inference (E10)."""

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

import reference
from mlflc import fuzzy


def paper_rule_table(labels, levels):
    """Fig. 3 written out: rule (i, j) fires U_clip(i+j), labels −h … h."""
    h = (labels - 1) // 2
    return np.array([[levels[min(max(i + j, -h), h) + h] for j in range(-h, h + 1)] for i in range(-h, h + 1)])


@pytest.mark.parametrize(
    "labels, levels",
    [
        (7, None),
        (5, None),
        (9, None),
        (7, [-1.0, -0.9, -0.5, 0.0, 0.5, 0.9, 1.0]),
    ],
)
def test_fsc_is_the_bilinear_interpolation_of_its_rule_table(labels, levels):
    lv = np.linspace(-1, 1, labels) if levels is None else np.array(levels)
    grid = np.linspace(-1, 1, labels)
    interp = RegularGridInterpolator((grid, grid), paper_rule_table(labels, lv), method="linear")
    rng = np.random.default_rng(1)
    e, ec = rng.uniform(-1.5, 1.5, (2, 2000))  # outside the universe the inputs saturate
    expected = interp(np.column_stack([np.clip(e, -1, 1), np.clip(ec, -1, 1)]))
    np.testing.assert_allclose(fuzzy.fsc(e, ec, labels=labels, levels=levels), expected, atol=1e-13)


def test_fsc_equals_full_product_inference():
    rng = np.random.default_rng(2)
    lv = np.linspace(-1, 1, 7)
    for e, ec in rng.uniform(-1.2, 1.2, (300, 2)):
        assert fuzzy.fsc(e, ec) == pytest.approx(reference.fsc_inference(e, ec, lv), abs=1e-13)


def test_switching_line_of_lemma_1():
    """U_0 lies on the diagonal: the output vanishes on E_e + E_c = 0 and has its sign elsewhere."""
    e = np.linspace(-1, 1, 101)
    np.testing.assert_allclose(fuzzy.fsc(e, -e), 0.0, atol=1e-15)
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-1, 1, (2, 5000))
    out = fuzzy.fsc(a, b)
    mask = np.abs(a + b) > 1e-9
    assert np.all(np.sign(out[mask]) == np.sign(a + b)[mask])


def test_e10_shape_of_the_surface():
    """In label units: the sum where |E_e + E_c| ≤ 2, saturated where ≥ 4, up to 0.25 from clip in between."""
    g = np.linspace(-1, 1, 601)
    e, ec = np.meshgrid(g, g)
    out = fuzzy.fsc(e, ec) * 3
    s = (e + ec) * 3
    inner = np.abs(s) <= 2
    outer = np.abs(s) >= 4
    np.testing.assert_allclose(out[inner], s[inner], atol=1e-12)
    np.testing.assert_allclose(out[outer], np.sign(s[outer]) * 3, atol=1e-12)
    gap = np.max(np.abs(out - np.clip(s, -3, 3)))
    assert gap == pytest.approx(0.25, abs=2e-3)


def test_inputs_saturate():
    assert fuzzy.fsc(5.0, 5.0) == 1.0
    assert fuzzy.fsc(-3.0, 0.2) == fuzzy.fsc(-1.0, 0.2)


def test_cascade_of_six_inputs_is_the_three_layer_tree_of_fig_4():
    rng = np.random.default_rng(4)
    z = rng.uniform(-0.8, 0.8, (500, 6))
    f = fuzzy.fsc
    expected = f(f(f(z[:, 0], z[:, 1]), f(z[:, 2], z[:, 3])), f(z[:, 4], z[:, 5]))
    np.testing.assert_allclose(fuzzy.cascade(z), expected, atol=1e-15)


@pytest.mark.parametrize("n", [3, 5, 7])
def test_cascade_odd_counts_pass_the_odd_one_on(n):
    rng = np.random.default_rng(n)
    z = rng.uniform(-0.8, 0.8, (200, n))
    f = fuzzy.fsc
    if n == 3:
        expected = f(f(z[:, 0], z[:, 1]), z[:, 2])
    elif n == 5:
        expected = f(f(f(z[:, 0], z[:, 1]), f(z[:, 2], z[:, 3])), z[:, 4])
    else:
        expected = f(f(f(z[:, 0], z[:, 1]), f(z[:, 2], z[:, 3])), f(f(z[:, 4], z[:, 5]), z[:, 6]))
    np.testing.assert_allclose(fuzzy.cascade(z), expected, atol=1e-15)
    for row in z[:20]:
        assert fuzzy.cascade(row) == pytest.approx(reference.cascade_inference(row, np.linspace(-1, 1, 7)), abs=1e-13)


def test_cascade_switching_surface_eq_13():
    """Near the origin every FSC is linear, so Γ = Σ G_j x_j: its zero set is the surface of Eq. (13)."""
    rng = np.random.default_rng(5)
    z = rng.uniform(-0.05, 0.05, (300, 6))
    np.testing.assert_allclose(fuzzy.cascade(z), z.sum(axis=1), atol=1e-15)


@pytest.mark.parametrize("labels, levels", [(4, None), (1, None), (7, [0.0] * 5)])
def test_bad_fsc_shapes(labels, levels):
    with pytest.raises(ValueError):
        fuzzy.fsc(0.1, 0.2, labels=labels, levels=levels)
