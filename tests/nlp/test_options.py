"""Options and Tolerances: bad values name the field, the value and what was expected."""

from __future__ import annotations

import pytest

from drake_prepush import nlp


def test_invalid_options_name_the_field():
    with pytest.raises(ValueError, match="variables"):
        nlp.Options(variables="xi")
    with pytest.raises(ValueError, match="num_steps"):
        nlp.Options(num_steps=0)
    with pytest.raises(ValueError, match="cone"):
        nlp.Options(cone="hull")
    with pytest.raises(ValueError, match="region = 'hull'"):
        nlp.Options(region="hull")
    with pytest.raises(ValueError, match="cover_smoothing_m = 0"):
        nlp.Tolerances(cover_smoothing_m=0)


@pytest.mark.parametrize("value", [-0.01, 0.25, 0.4, float("nan"), "0.1", True, None])
def test_force_margin_bad_values_name_field_value_and_range(value):
    with pytest.raises(ValueError, match=r"force_margin = .*expected a fraction .* in \[0, 0\.25\)") as error:
        nlp.Options(force_margin=value)
    assert repr(value) in str(error.value)


def test_force_margin_needs_the_exact_cone():
    with pytest.raises(ValueError, match="force_margin = 0.1: applies to cone = 'exact' only"):
        nlp.Options(cone="polyhedral", twist_variables=True, force_margin=0.1)
    nlp.Options(cone="polyhedral", twist_variables=True, force_margin=0.0)   # the default is fine
