"""The shared weighted-quantile estimator (used for the bending-strip width w of both models)."""
from __future__ import annotations

import numpy as np
import pytest

from adhesion_common.statistics import weighted_quantiles


def test_equal_weights_give_the_hazen_sample_quantile() -> None:
    rng = np.random.default_rng(3)
    v = rng.normal(size=101)
    qs = (0.25, 0.5, 0.75)
    assert np.allclose(weighted_quantiles(v, np.full(v.size, 2.5), qs), np.quantile(v, qs, method="hazen"),
                       rtol=0, atol=1e-12)


def test_weights_act_as_densities_and_ignore_zero_weights() -> None:
    # a uniform density on [0, 1] sampled finely: quartiles at 1/4 and 3/4, whatever the order
    v = np.linspace(0.0, 1.0, 4001)
    w = np.ones_like(v)
    perm = np.random.default_rng(0).permutation(v.size)
    q = weighted_quantiles(v[perm], w[perm], (0.25, 0.75))
    assert q == pytest.approx([0.25, 0.75], abs=1e-3)
    # far values with zero weight do not move the estimate
    v2 = np.concatenate([v, [50.0, -50.0]])
    w2 = np.concatenate([w, [0.0, 0.0]])
    assert weighted_quantiles(v2, w2, (0.25, 0.75)) == pytest.approx(q, abs=1e-12)
