import numpy as np
import pytest

from models.core.feature_stats import effective_rank, top_variance


def test_equal_directions_give_their_count():
    rng = np.random.default_rng(0)
    x = np.linalg.qr(rng.normal(size=(64, 5)))[0] * 10.0  # orthonormal scores: equal variances
    x = x - x.mean(0)
    rotation = np.linalg.qr(rng.normal(size=(5, 5)))[0]
    assert effective_rank(x @ rotation.T) == pytest.approx(5.0, rel=0.05)
    assert top_variance(x, 5) == pytest.approx(1.0)


def test_one_direction_and_constant():
    t = np.linspace(0, 1, 50)[:, None]
    line = t @ np.array([[1.0, 2.0, -1.0]])
    assert effective_rank(line) == pytest.approx(1.0)
    assert top_variance(line, 1) == pytest.approx(1.0)
    assert effective_rank(np.ones((10, 4))) == 0.0


def test_unequal_spectrum_is_between():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(500, 4)) * np.array([10.0, 1.0, 1.0, 1.0])
    assert 1.0 < effective_rank(x) < 3.0
    assert top_variance(x, 1) > 0.9


def test_bad_shape_is_an_error():
    with pytest.raises(ValueError, match="shape"):
        effective_rank(np.zeros(5))
