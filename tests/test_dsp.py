"""offline.dsp against scipy.signal, whose definitions it follows (and whose import it saves),
its monotone cubic against scipy.interpolate, its 1-D filters against scipy.ndimage, and the
numpy Euler angles of offline.motion.skeleton against scipy's Rotation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.ndimage as ndimage
from scipy.interpolate import CubicHermiteSpline, PchipInterpolator
from scipy.signal import find_peaks
from scipy.signal import resample_poly as scipy_resample_poly
from scipy.spatial.transform import Rotation

from offline import dsp
from offline.dsp import hermite, pchip_slopes, peaks_with_bases, resample_poly
from offline.errors import ParameterError
from offline.motion.skeleton import quat_to_euler


def test_peaks_and_bases_are_scipys() -> None:
    rng = np.random.default_rng(0)
    for trial in range(600):
        n = int(rng.integers(3, 300))
        kind = trial % 3
        if kind == 0:
            x = rng.normal(size=n)
        elif kind == 1:
            x = np.round(rng.normal(size=n) * 2) / 2  # flat tops and ties
        else:
            x = np.round(np.cumsum(rng.normal(size=n)), 1)
        d = int(rng.integers(1, 20))
        want, props = find_peaks(x, distance=d, prominence=0.0, plateau_size=1)
        got, left, right = peaks_with_bases(x, distance=d)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(left, props["left_bases"])
        np.testing.assert_array_equal(right, props["right_bases"])
    assert peaks_with_bases(np.array([1.0, 2.0]))[0].size == 0
    with pytest.raises(ParameterError):
        peaks_with_bases(np.zeros(5), distance=0)


@pytest.mark.parametrize(("up", "down"), [(1, 2), (147, 320), (160, 147), (2, 1), (1, 3), (3, 3)])
def test_resampling_is_scipys(up: int, down: int) -> None:
    rng = np.random.default_rng(up * 1000 + down)
    for n in (1, 2, 7, 10007):
        x = rng.normal(size=n)
        want = scipy_resample_poly(x, up, down)
        got = resample_poly(x, up, down)
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_euler_angles_are_scipys_and_survive_gimbal_lock() -> None:
    rng = np.random.default_rng(1)
    q = rng.normal(size=(5000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for order in ("".join(p) for p in itertools.permutations("XYZ")):
        want = Rotation.from_quat(q).as_euler(order, degrees=True)
        got = quat_to_euler(q, order)
        np.testing.assert_allclose(((got - want) + 180.0) % 360.0 - 180.0, 0.0, atol=1e-9)
        # at and next to gimbal lock the angles still give the rotation back
        lock = np.c_[
            rng.uniform(-180, 180, 200),
            90.0 * rng.choice([-1.0, 1.0], 200) + rng.normal(scale=1e-6, size=200),
            rng.uniform(-180, 180, 200),
        ]
        ql = Rotation.from_euler(order, lock, degrees=True).as_quat()
        back = Rotation.from_euler(order, quat_to_euler(ql, order), degrees=True)
        assert (back.inv() * Rotation.from_quat(ql)).magnitude().max() < 1e-6
    # a repeated axis (proper Euler angles) still works, through scipy
    zxz = quat_to_euler(q[:10], "ZXZ")
    np.testing.assert_allclose(zxz, Rotation.from_quat(q[:10]).as_euler("ZXZ", degrees=True))


def test_monotone_cubic_is_scipys() -> None:
    rng = np.random.default_rng(3)
    for trial in range(400):
        n = int(rng.integers(2, 12))
        x = np.cumsum(rng.uniform(0.05, 2.0, size=n))
        kind = trial % 4
        if kind == 0:  # a time map: increasing
            y = np.cumsum(rng.uniform(0.01, 2.0, size=n))
        elif kind == 1:  # flat stretches and ties
            y = np.round(rng.normal(size=n))
        elif kind == 2:  # sign changes at the ends (the 3x rule)
            y = rng.normal(size=n) * rng.uniform(0.1, 10.0)
        else:
            y = np.cumsum(rng.normal(size=n))
        slopes = pchip_slopes(x, y)
        np.testing.assert_allclose(slopes, PchipInterpolator(x, y).derivative()(x), atol=1e-12)
        t = np.linspace(x[0] - 1.0, x[-1] + 1.0, 97)  # extrapolated at both ends too
        m = rng.normal(size=n)
        want = CubicHermiteSpline(x, y, m, extrapolate=True)(t)
        np.testing.assert_allclose(hermite(x, y, m, t), want, rtol=1e-10, atol=1e-10)
    with pytest.raises(ParameterError):
        pchip_slopes(np.array([0.0, 0.0, 1.0]), np.zeros(3))


def test_filters_are_ndimages_to_the_bit() -> None:
    rng = np.random.default_rng(4)
    for trial in range(120):
        x = rng.normal(size=int(rng.integers(1, 150)))
        if trial % 3 == 0:
            x = x.astype(np.float32)
        for mode in ("nearest", "reflect", "constant"):
            for size in (1, 2, 3, 5, 8):
                for name in ("minimum_filter1d", "maximum_filter1d"):
                    want = getattr(ndimage, name)(x, size, mode=mode)
                    np.testing.assert_array_equal(getattr(dsp, name)(x, size, mode=mode), want)
        for mode in ("nearest", "reflect"):
            for size in (3, 100):
                want = ndimage.uniform_filter1d(x, size, mode=mode)
                np.testing.assert_array_equal(dsp.uniform_filter1d(x, size, mode=mode), want)
            for sigma in (0.5, 1.0, 7.3):
                want = ndimage.gaussian_filter1d(x, sigma, mode=mode)
                np.testing.assert_array_equal(dsp.gaussian_filter1d(x, sigma, mode=mode), want)
    # along the first axis of a matrix: the time-lag matrix's erosion and dilation
    X = rng.normal(size=(60, 45))
    for size in (1, 2, 3, 8):
        want = ndimage.grey_erosion(X, size=(size, 1), mode="constant", cval=0.0)
        got = dsp.minimum_filter1d(X, size, axis=0, mode="constant")
        np.testing.assert_array_equal(got, want)
        out = np.empty_like(X)
        dsp.maximum_filter1d(X, size, axis=0, origin=-1 if size % 2 == 0 else 0, out=out)
        np.testing.assert_array_equal(out, ndimage.grey_dilation(X, size=(size, 1)))
    want = ndimage.gaussian_filter1d(X, 1.7, axis=0, mode="nearest")
    np.testing.assert_array_equal(dsp.gaussian_filter1d(X, 1.7, axis=0, mode="nearest"), want)
    with pytest.raises(ParameterError):
        dsp.maximum_filter1d(x, 3, mode="wrap")
