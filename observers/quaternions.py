"""Unit quaternions ``[w, x, y, z]`` (Hamilton convention, as Drake's ``Quaternion``).

These run in the per-sample updates of the sensors, the controllers and the
attitude filter on 3- and 4-vectors, where numpy's cost per call (about
1 us) is far more than the arithmetic: they work on Python floats and make
one array for the result.
"""

from __future__ import annotations

import math

import numpy as np


def _floats(v) -> list:
    """The entries of a 1-D array-like as Python floats."""
    return v.tolist() if type(v) is np.ndarray else [float(c) for c in v]


def normalized(quat) -> np.ndarray:
    """``quat / |quat|`` (NaN for a zero quaternion, as numpy's 0/0)."""
    w, x, y, z = _floats(quat)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n == 0.0:
        return np.full(4, np.nan)
    return np.array([w / n, x / n, y / n, z / n])


def rotation_matrix(quat) -> np.ndarray:
    """``R`` of the quaternion ``quat`` (normalized here; all NaN for a zero quaternion).

    The same matrix as ``RotationMatrix(Quaternion(quat)).matrix()`` in a
    fraction of its cost, for blocks that run every sample.
    """
    w, x, y, z = _floats(quat)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n == 0.0:  # as numpy's 0/0: NaN, for the caller's finiteness checks to see
        return np.full((3, 3), np.nan)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]).reshape(3, 3)


def _multiply(w1, x1, y1, z1, w2, x2, y2, z2) -> tuple:
    """Hamilton product on floats: ``[w1 w2 - v1.v2; w1 v2 + w2 v1 + v1 x v2]``."""
    return (w1 * w2 - (x1 * x2 + y1 * y2 + z1 * z2),
            w1 * x2 + w2 * x1 + (y1 * z2 - z1 * y2),
            w1 * y2 + w2 * y1 + (z1 * x2 - x1 * z2),
            w1 * z2 + w2 * z1 + (x1 * y2 - y1 * x2))


def quaternion_multiply(a, b) -> np.ndarray:
    """Hamilton product ``a (x) b`` of ``[w, x, y, z]`` quaternions."""
    return np.array(_multiply(*_floats(a), *_floats(b)))


def _rotation_quaternion(tx, ty, tz) -> tuple:
    angle = math.sqrt(tx * tx + ty * ty + tz * tz)
    if angle < 1e-12:
        # To first order; normalized (the second-order terms are below round-off).
        w, x, y, z = 1.0, 0.5 * tx, 0.5 * ty, 0.5 * tz
        n = math.sqrt(w * w + x * x + y * y + z * z)
        return w / n, x / n, y / n, z / n
    s = math.sin(angle / 2)
    return math.cos(angle / 2), s * tx / angle, s * ty / angle, s * tz / angle


def rotation_quaternion(theta) -> np.ndarray:
    """``exp(theta / 2)``: the rotation by the vector ``theta`` (rad) as ``[w, x, y, z]``."""
    return np.array(_rotation_quaternion(*_floats(theta)))


def rotate_by_increment(q, theta, normalize: bool = False) -> np.ndarray:
    """``q (x) exp(theta / 2)``: ``q`` turned by the small rotation ``theta`` (rad, in the
    frame of ``q``), the attitude filter's propagation and reset, in one call; with
    ``normalize``, also divided by its norm (``normalized`` of it, the same numbers)."""
    w, x, y, z = _multiply(*_floats(q), *_rotation_quaternion(*_floats(theta)))
    if not normalize:
        return np.array([w, x, y, z])
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n == 0.0:
        return np.full(4, np.nan)
    return np.array([w / n, x / n, y / n, z / n])


def attitude_error_components(q_ref, q) -> tuple:
    """``attitude_error`` as three Python floats, for callers that go on computing on floats
    (``q_ref``, ``q``: four numbers each, any sequence)."""
    w0, x0, y0, z0 = q_ref
    w, x, y, z = _multiply(w0, -x0, -y0, -z0, *q)
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-15:
        return 0.0, 0.0, 0.0
    k = 2 * math.atan2(s, w)
    return k * x / s, k * y / s, k * z / s


def attitude_error(q_ref, q) -> np.ndarray:
    """Rotation vector ``theta`` (in the body frame) with ``q = q_ref (x) exp(theta/2)``."""
    return np.array(attitude_error_components(_floats(q_ref), _floats(q)))
