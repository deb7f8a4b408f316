"""Unit quaternions, w x y z along the last axis: what the baked poses are made of."""

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray


def multiply(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    aw, ax, ay, az = np.moveaxis(np.asarray(a, float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def conjugate(q: ArrayLike) -> NDArray[np.float64]:
    conjugated: NDArray[np.float64] = np.asarray(q, float) * np.array([1.0, -1.0, -1.0, -1.0])
    return conjugated


def normalized(q: NDArray[np.float64]) -> NDArray[np.float64]:
    norm: NDArray[np.float64] = np.linalg.norm(q, axis=-1, keepdims=True)
    return q / norm


def continuous(q: ArrayLike) -> NDArray[np.float64]:
    """A sequence of quaternions (frames, 4) with each sign chosen nearest the one before.

    Quaternion i is flipped when its dot product with quaternion i-1 as flipped is negative:
    an odd number of negative dot products of the quaternions as given since the last zero
    one (where nothing is flipped), counted without a Python loop over the frames."""
    q = np.array(q, float)
    if len(q) < 2:
        return q
    dot = (q[1:] * q[:-1]).sum(axis=-1)
    negatives = np.cumsum(dot < 0)
    since_zero = negatives - np.maximum.accumulate(np.where(dot == 0, negatives, 0))
    q[1:][since_zero % 2 == 1] *= -1
    return q


def slerp(a: ArrayLike, b: ArrayLike, fraction: NDArray[np.float64]) -> NDArray[np.float64]:
    """Spherical interpolation from a to b (…, 4) by fraction (broadcast, …, 1), the short way."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    dot = (a * b).sum(axis=-1, keepdims=True)
    b = np.where(dot < 0, -b, b)
    dot = np.abs(dot)
    angle = np.arccos(np.clip(dot, -1.0, 1.0))
    sine = np.sin(angle)
    close = sine < 1e-9
    safe = np.where(close, 1.0, sine)
    wa = np.where(close, 1.0 - fraction, np.sin((1.0 - fraction) * angle) / safe)
    wb = np.where(close, fraction, np.sin(fraction * angle) / safe)
    return normalized(wa * a + wb * b)


def quaternion_matrix(q: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices (…, 3, 3) of unit quaternions (…, 4)."""
    w, x, y, z = np.moveaxis(normalized(np.asarray(q, float)), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)], axis=-2)


def matrix_quaternion(m: ArrayLike) -> NDArray[np.float64]:
    """The unit quaternion (w ≥ 0) of one rotation matrix (3, 3)."""
    m = np.asarray(m, float)
    trace = np.trace(m)
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + m[i, i] - m[j, j] - m[k, k], 0.0))
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    quaternion = np.array(q)
    return normalized(quaternion if quaternion[0] >= 0 else -quaternion)


def roll_pitch_yaw(
        quaternions: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Roll (about forward), pitch (nose up) and yaw, degrees, of orientations (n, 4) of a body
    whose axes are forward, left, up."""
    w, x, y, z = quaternions.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = -np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees(roll), np.degrees(pitch), np.degrees(yaw)
