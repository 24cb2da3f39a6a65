"""DNNReducer against scikit-learn's estimator checks (sklearn.utils.estimator_checks), on a tiny protocol.

The checks fit on small random data with a handful of columns, so the reducer under test has no angle
columns (the default (3, 4, 5) is the GPRV's [x u] layout) and one component (their targets have one
column or a few). Two epochs of a 4-unit network keep the whole set to seconds.
"""

from __future__ import annotations

from sklearn.utils.estimator_checks import parametrize_with_checks

from lpvkit.reduction.dnn.estimator import DNNReducer
from lpvkit.reduction.dnn.protocol import resolve_protocol

TINY = resolve_protocol("fast", epochs=2, hidden=(4,), batch_size=16, monitor_samples=64)

# Checks that do not apply, with the reason.
NOT_APPLICABLE = {
    "check_fit_score_takes_y": "fit's target is named Gamma (the scheduling entries Γ of the paper), not y; it is the "
    "second positional argument as the check wants, only the name differs",
}


@parametrize_with_checks(
    [DNNReducer(n_components=1, normalization=norm, protocol=TINY, angle_columns=(), threads=1, device="cpu") for norm in ("std", "none")],
    expected_failed_checks=lambda estimator: NOT_APPLICABLE,
)
def test_dnn_reducer_passes_the_scikit_learn_estimator_checks(estimator, check):
    """Every scikit-learn estimator check passes (parameters stored unchanged, validated in fit, n_features_in_,
    NaN/inf/sparse/empty inputs refused with the expected messages, pickling, idempotent fits, ...)."""
    check(estimator)


def test_init_stores_the_parameters_unchanged_and_fit_validates_them():
    """An invalid normalization or protocol is stored as given and refused by fit (scikit-learn convention)."""
    import numpy as np
    import pytest

    rng = np.random.default_rng(0)
    X, Gamma = rng.normal(size=(40, 3)), rng.normal(size=(40, 2))
    bad_norm = DNNReducer(1, "zscore", TINY, angle_columns=(), threads=1)
    assert bad_norm.normalization == "zscore" and bad_norm.get_params()["protocol"] is TINY
    with pytest.raises(ValueError, match="unknown normalization 'zscore'"):
        bad_norm.fit(X, Gamma)
    with pytest.raises(ValueError, match="unknown DNN protocol 'slow'"):
        DNNReducer(1, "std", "slow", angle_columns=(), threads=1).fit(X, Gamma)
    with pytest.raises(ValueError, match="n_components must be an int in 1..2"):
        DNNReducer(3, "std", TINY, angle_columns=(), threads=1).fit(X, Gamma)
    fitted = DNNReducer(2, "std", TINY, angle_columns=(), threads=1).fit(X, Gamma)
    assert fitted.n_features_in_ == 3 and fitted.n_components_ == 2 and fitted.transform(X).shape == (40, 2)
