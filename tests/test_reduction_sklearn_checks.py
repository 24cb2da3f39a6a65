"""scikit-learn's estimator checks on the PCA reducer and the normalizer (sklearn.utils.estimator_checks).

Both follow scikit-learn's conventions: `__init__` stores the parameters unchanged, `fit(Pi, y=None,
names=None)` validates them and sets the fitted attributes (names ending in ``_``), `transform` and
`inverse_transform` map (N, n_Π) rows. Every check runs except the ones in `NOT_APPLICABLE`, each with
the reason it does not apply; those are run as expected failures, so a check that starts passing is
reported (and its entry should then go). scikit-learn itself skips `check_array_api_input` unless
SCIPY_ARRAY_API=1 is set; it does not apply either: Π tables are numpy float64 arrays, and the reducers
compute with numpy/LAPACK in float64 only.
"""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.utils.estimator_checks import parametrize_with_checks

from lpvkit.reduction.normalization import FixedNormalizer, Normalizer
from lpvkit.reduction.pca import PCAReducer

# The checks that do not apply to these estimators, with the reason (the same for both).
NOT_APPLICABLE: dict[str, str] = {
    "check_n_features_in_after_fitting": (
        "the column count is checked, but the message names the argument (Gamma, theta_hat) and the fitted "
        "entry count instead of scikit-learn's fixed 'X has k features, but ... is expecting n' wording"
    ),
    "check_estimators_nan_inf": (
        "fit refuses nan/inf and names the entries, but transform and inverse_transform are the plain affine "
        "maps N(Γ) and N⁻¹(U_s θ̂) (nan in, nan out, like numpy): a finiteness pass there would change their "
        "behaviour on the workflow's hot path, which must stay bit-identical"
    ),
}


def expected_failures(estimator) -> dict[str, str]:
    """Return the checks expected to fail on `estimator`, with their reasons."""
    return dict(NOT_APPLICABLE)


@parametrize_with_checks([Normalizer(), Normalizer("std"), Normalizer("none"), FixedNormalizer(2.0), FixedNormalizer(0.5, center=1.0),
                          PCAReducer(), PCAReducer(2, "std", "svd"), PCAReducer(2, "none"), PCAReducer(2, normalizer=FixedNormalizer(3.0))],
                         expected_failed_checks=expected_failures)
def test_sklearn_estimator_checks(estimator, check) -> None:
    """Each applicable scikit-learn estimator check passes."""
    check(estimator)


@pytest.mark.parametrize(
    ("estimator", "message"),
    [
        (Normalizer("zscore"), r"unknown normalization 'zscore' \(parameter kind\); allowed: 'std', 'minmax'"),
        (Normalizer(constant_rtol=-1.0), r"constant_rtol must be a real number >= 0, got -1.0"),
        (PCAReducer(normalization="l2"), r"'l2' \(parameter normalization\); allowed: 'std', 'minmax'"),
        (PCAReducer(solver="lu"), r"unknown solver 'lu': allowed values are 'qr', 'svd', 'gram'"),
        (PCAReducer(block_rows=0), r"block_rows must be an int >= 1, got 0"),
        (PCAReducer(n_components=0), r'n_components must be an int in 1..3 or "rank", got 0'),
        (PCAReducer(n_components=2.0), r'n_components must be an int in 1..3 or "rank", got 2.0'),
        (PCAReducer(solver="gram"), r'n_components="rank" .* "gram" solver'),
        (FixedNormalizer([1.0, 1.0]), r"scale must be one number or 3 \(one per entry\), got shape \(2,\)"),
        (FixedNormalizer([1.0, 0.0, 1.0]), r"scale must be > 0 for every entry: not for column 1"),
        (FixedNormalizer(1.0, center=float("inf")), r"center must be finite"),
    ],
)
def test_parameters_stored_unchanged_and_validated_in_fit(estimator, message: str) -> None:
    """An invalid parameter is kept as given by __init__ (and clone), and fit's ValueError names it and the allowed values."""
    params = estimator.get_params()
    assert clone(estimator).get_params() == params
    Pi = np.random.default_rng(0).standard_normal((20, 3))
    with pytest.raises(ValueError, match=message):
        estimator.fit(Pi)
    assert estimator.get_params() == params and not hasattr(estimator, "n_features_in_")


def test_names_label_the_entries_and_y_is_ignored() -> None:
    """names= labels the entries (kept as names_, used in errors); y is ignored, as scikit-learn's API has it."""
    Pi = np.random.default_rng(1).standard_normal((30, 3))
    names = ("A[0,1]", "A[1,1]", "B[0,0]")
    by_keyword = PCAReducer(2).fit(Pi, names=names)
    assert by_keyword.names_ == names
    np.testing.assert_array_equal(PCAReducer(2).fit(Pi, np.arange(30.0)).transform(Pi), by_keyword.transform(Pi))
    np.testing.assert_array_equal(PCAReducer(2).fit_transform(Pi, names=names), by_keyword.transform(Pi))
    assert Normalizer().fit(Pi, np.arange(30.0)).names_ == ("column 0", "column 1", "column 2")
    with pytest.raises(ValueError, match="B\\[0,0\\]"):
        Normalizer().fit(np.column_stack([Pi[:, :2], np.ones(30)]), names=names)  # a constant entry, named
