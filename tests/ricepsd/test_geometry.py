import math

import numpy as np
import pytest

from ricepsd.geometry import ellipse_imagej, feret, moment_ellipse_axes, polygon_moments


def ellipse_poly(a, b, theta, cx=10.0, cy=20.0, n=4000):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x, y = a * np.cos(t), b * np.sin(t)
    c, s = math.cos(theta), math.sin(theta)
    return np.stack([cx + c * x - s * y, cy + s * x + c * y], 1)


def test_moments_of_an_ellipse_are_analytic():
    a, b = 33.0, 11.0
    p = ellipse_poly(a, b, 0.3)
    area, cx, cy, mu20, mu02, mu11 = polygon_moments(p)
    assert area == pytest.approx(math.pi * a * b, rel=1e-5)
    assert (cx, cy) == (pytest.approx(10.0, abs=1e-9), pytest.approx(20.0, abs=1e-9))
    major, minor = moment_ellipse_axes(mu20, mu02, mu11)
    assert major == pytest.approx(2 * a, rel=1e-5) and minor == pytest.approx(2 * b, rel=1e-5)
    M, m, ang = ellipse_imagej(area, mu20, mu02, mu11)
    assert M == pytest.approx(2 * a, rel=1e-5) and m == pytest.approx(2 * b, rel=1e-5)
    # image y points down: a rotation of +0.3 rad in image coordinates is -0.3 rad in ImageJ's angle
    assert ang == pytest.approx((-math.degrees(0.3)) % 180, abs=1e-3)


def test_vertex_order_does_not_matter():
    p = ellipse_poly(5, 2, 1.0)
    assert polygon_moments(p)[0] == pytest.approx(polygon_moments(p[::-1])[0])


def test_imagej_rescales_to_area_for_a_rectangle():
    w, h = 40.0, 10.0
    p = np.array([[0, 0], [w, 0], [w, h], [0, h]], float)
    area, _, _, mu20, mu02, mu11 = polygon_moments(p)
    assert mu20 == pytest.approx(w * w / 12) and mu02 == pytest.approx(h * h / 12)
    M, m, _ = ellipse_imagej(area, mu20, mu02, mu11)
    assert math.pi / 4 * M * m == pytest.approx(w * h)
    assert M / m == pytest.approx(w / h)


def test_feret_of_rectangle_and_ellipse():
    p = np.array([[0, 0], [30, 0], [30, 40], [0, 40]], float)
    fmax, fmin, _ = feret(p)
    assert fmax == pytest.approx(50.0) and fmin == pytest.approx(30.0)
    fmax, fmin, _ = feret(ellipse_poly(30, 10, 0.7))
    assert fmax == pytest.approx(60, rel=1e-5) and fmin == pytest.approx(20, rel=1e-5)


def test_mask_outline_is_the_traced_pixel_outline():
    """Its area is the pixel count, also for diagonal neighbours and notches; vertices are pixel corners."""
    import cv2
    from scipy.ndimage import binary_fill_holes

    from ricepsd.geometry import mask_outline, polygon_area

    m = np.zeros((6, 7), bool)
    m[1:3, 1:4] = True
    assert sorted(map(tuple, mask_outline(m).tolist())) == [(1, 1), (1, 3), (4, 1), (4, 3)]  # 3 x 2 px
    m = np.zeros((5, 5), bool)
    m[1, 1] = m[2, 2] = True          # joined at a corner (8-connected)
    assert polygon_area(mask_outline(m)) == 2
    rng = np.random.default_rng(3)
    for _ in range(50):
        img = np.zeros((40, 40), np.uint8)
        cv2.ellipse(img, (20, 20), (int(rng.integers(3, 15)), int(rng.integers(2, 10))),
                    float(rng.uniform(0, 180)), 0, 360, 1, -1)
        img &= (rng.random(img.shape) > 0.1).astype(np.uint8)   # ragged edges, notches, diagonal steps
        n, lab = cv2.connectedComponents(img, connectivity=8)
        own = binary_fill_holes(lab == 1 + int(np.argmax(np.bincount(lab.ravel())[1:])))
        p = mask_outline(own)
        assert polygon_area(p) == own.sum()
        assert np.array_equal(p, np.round(p))
