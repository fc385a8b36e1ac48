import numpy as np
import pytest

from mrher.normalizer import Normalizer


def test_matches_numpy_and_is_chunking_invariant():
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 2.0, (1000, 4)) * np.array([1, 10, 0.1, 1])
    a, b = Normalizer(4), Normalizer(4)
    a.update(x)
    for chunk in np.array_split(x, 7):
        b.update(chunk)
    np.testing.assert_allclose(a.mean, x.mean(0), rtol=1e-5)
    np.testing.assert_allclose(a.std, x.std(0), rtol=1e-4)
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_allclose(a.std, b.std, rtol=1e-6)
    z = a(x)
    np.testing.assert_allclose(z.mean(0), 0, atol=1e-3)


def test_eps_floor_and_clip():
    n = Normalizer(2, eps=0.01, clip=5.0)
    n.update(np.array([[1.0, 2.0]] * 10))  # zero variance
    np.testing.assert_allclose(n.std, 0.01)
    out = n(np.array([[1.0, 3.0], [0.0, 2.0]]))
    np.testing.assert_allclose(out, [[0.0, 5.0], [-5.0, 0.0]])
    assert out.dtype == np.float32


def test_state_roundtrip_exact():
    rng = np.random.default_rng(1)
    a = Normalizer(3)
    a.update(rng.normal(size=(50, 3)))
    b = Normalizer(3)
    b.load_state_dict(a.state_dict())
    x = rng.normal(size=(5, 3))
    np.testing.assert_array_equal(a(x), b(x))
    with pytest.raises(ValueError, match="size"):
        Normalizer(4).load_state_dict(a.state_dict())
