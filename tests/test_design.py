"""Pole-assignment design against the numbers printed in Tu & Lee (2004), Sections V–VI (E4)."""

import numpy as np
import pytest

from mlflc import design

# Coefficients as printed (Eq. 29, Eq. 31, Section VI.2), highest power first.
PRINTED = {
    "table2_pole_0.2": [1, 0.6, 2.1, 0.8, 2402.1, 480.4],
    "fig07_large_error": [1, 0.2, 32, 5.7, 1156, 207.4],
    "fig09_small_error": [1, 0.2, -22, -3.9, 3721, 667.5],
}
EQ31_PRINTED = [1, 1.6, 2.5, 2.8, 2402.5, 2882.4]


@pytest.mark.parametrize("name", sorted(PRINTED))
def test_coefficients_match_the_paper_to_its_rounding(name):
    coeff = design.characteristic_polynomial(design.PAPER_DESIGNS[name])
    # The paper prints one decimal (0.1794 printed as 0.2): within half a unit of the last digit.
    np.testing.assert_allclose(coeff, PRINTED[name], atol=0.05 + 1e-9)


def test_eq31_belongs_to_pole_minus_1_2_not_minus_1_0():
    """E4: the text says −1.0, the printed coefficients are those of −1.2."""
    minus_one = design.characteristic_polynomial(design.PAPER_DESIGNS["table2_pole_1.0"])
    minus_one_two = design.characteristic_polynomial(design.PAPER_DESIGNS["eq31_printed_pole_1.2"])
    np.testing.assert_allclose(minus_one_two, EQ31_PRINTED, atol=0.05 + 1e-9)
    np.testing.assert_allclose(minus_one, [1, 1.4, 2.44, 2.44, 2402.4, 2402.0], atol=1e-9)
    assert np.max(np.abs(minus_one - EQ31_PRINTED)) > 400


def test_scaling_factors_follow_the_papers_assignment():
    """Section VI.1's G lists for poles −0.2, −5±5i, 4.8±5i (with the typos of E4 read as G16, G26)."""
    s = design.scaling_factors(design.PAPER_DESIGNS["table2_pole_0.2"], 62.8) * 62.8
    printed = np.array(
        [
            [480.4, 2402.1, 0.8, 2.1, 0.6, 1.0],
            [0.6, 1.0, 480.4, 2402.1, 0.8, 2.1],
            [0.8, 2.1, 0.6, 1.0, 480.4, 2402.1],
        ]
    )
    np.testing.assert_allclose(s, printed, atol=0.05 + 1e-9)
    assert s.shape == (3, 6)


def test_fig09_assignment_and_normalization():
    s = design.scaling_factors(design.PAPER_DESIGNS["fig09_small_error"], normalization=62.8)
    np.testing.assert_allclose(s[0, :2] * 62.8, [667.5, 3721], atol=0.05)
    np.testing.assert_allclose(s[2, 4:] * 62.8, [667.5, 3721], atol=0.05)
    np.testing.assert_allclose(s[1, 2:4] * 62.8, [667.5, 3721], atol=0.05)
    doubled = design.scaling_factors(design.PAPER_DESIGNS["fig09_small_error"], normalization=125.6)
    np.testing.assert_allclose(doubled * 2, s, rtol=1e-14)


def test_rhp_poles_are_reported():
    assert design.rhp_poles(design.PAPER_DESIGNS["fig09_small_error"]) == [6 + 5j, 6 - 5j]
    assert design.rhp_poles([-1, -2 + 1j, -2 - 1j, -3, -4]) == []


@pytest.mark.parametrize("bad", [[-1, -6 + 5j, -6 - 4j, 6 + 5j, 6 - 5j], [-1, -6 + 5j, -2, 6 + 5j, 6 - 5j]])
def test_complex_poles_must_come_in_conjugate_pairs(bad):
    with pytest.raises(ValueError, match="conjugate"):
        design.characteristic_polynomial(bad)


def test_wrong_number_of_poles():
    with pytest.raises(ValueError, match="5 poles are needed"):
        design.scaling_factors([-1, -2, -3])


@pytest.mark.parametrize(
    "text, value",
    [("-6+5j", -6 + 5j), ("-6+5i", -6 + 5j), (" 4.8 - 5j", 4.8 - 5j), (-0.1794, -0.1794), ([3, -5], 3 - 5j)],
)
def test_parse_pole(text, value):
    assert design.parse_pole(text) == value


@pytest.mark.parametrize("bad", ["abc", [1, 2, 3], True, None])
def test_parse_pole_rejects(bad):
    with pytest.raises(ValueError):
        design.parse_pole(bad)
