"""Sun-lamp rotations for Blender, as quaternions (w, x, y, z).

A sun lamp shines along its local -Z, so its +Z must point at the light's direction.
Each lamp hangs from a pivot (parent) whose rotation P_k is constant during segment k;
the lamp itself turns about a fixed axis a_k (in the pivot's frame) by a linearly keyed
angle. With P_k = Rot(n_k, -theta_k) Q_k (Q_k takes +Z to d_k) and a_k = P_k^-1 n_k, the
lamp's +Z is Rot(n_k, theta - theta_k) d_k: exactly the great circle d_k -> d_k+1 at
constant speed, two keys per segment.
"""
import numpy as np

from ..manifold import Sphere


def quat_from_axis_angle(axis, angle):
    half = 0.5 * np.asarray(angle, float)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def quat_mul(q, r):
    w1, x1, y1, z1 = np.moveaxis(q, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(r, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def quat_rotate(q, v):
    qv = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)
    conj = q * np.array([1.0, -1.0, -1.0, -1.0])
    return quat_mul(quat_mul(q, qv), conj)[..., 1:]


def _perpendicular(d):
    """A unit vector perpendicular to each d, from the axis least aligned with it (the same
    rule as Sphere.geodesic for antipodal pairs)."""
    e = np.eye(3)[np.argmin(np.abs(d), axis=-1)]
    t = e - np.sum(d * e, axis=-1, keepdims=True) * d
    return t / np.linalg.norm(t, axis=-1, keepdims=True)


def quat_between_z(d):
    """Rotation taking +Z to each unit vector d."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(np.broadcast_to(z, d.shape), d)
    s = np.linalg.norm(axis, axis=-1)
    angle = np.arctan2(s, d[..., 2])
    axis = np.where(s[..., None] > 1e-12, axis / np.maximum(s, 1e-300)[..., None], np.array([1.0, 0.0, 0.0]))
    return quat_from_axis_angle(axis, angle)


def great_circle_keys(directions):
    """The great circles every lamp travels, as keys: per segment k its axis n_k (the unit
    normal of the circle from d_k to d_k+1), and the lamp's cumulative angle at every key
    (keys, lamps): the direction at angle theta in segment k is Rot(n_k, theta - theta_k) d_k.
    Equal or antipodal ends take the great circle of Sphere.geodesic."""
    d = np.asarray(directions, float)
    axes, angles = [], [np.zeros(d.shape[1])]
    for k in range(d.shape[0] - 1):
        a, b = d[k], d[k + 1]
        n = np.cross(a, b)
        norm = np.linalg.norm(n, axis=-1, keepdims=True)
        fallback = np.cross(a, _perpendicular(a))
        axes.append(np.where(norm > 1e-9, n / np.maximum(norm, 1e-300), fallback))
        angles.append(angles[-1] + Sphere().distance(a, b))
    return np.stack(axes), np.stack(angles)


def sun_rotation_keys(directions):
    """Per lamp and segment: pivot quaternions (segments, lamps, 4) in (w, x, y, z), lamp
    axes in the pivot frame (segments, lamps, 3), and the lamp's cumulative angle at every
    key (keys, lamps)."""
    d = np.asarray(directions, float)
    axes, angles = great_circle_keys(d)
    pivots, local = [], []
    for k in range(d.shape[0] - 1):
        P = quat_mul(quat_from_axis_angle(axes[k], -angles[k]), quat_between_z(d[k]))
        pivots.append(P)
        local.append(quat_rotate(P * np.array([1.0, -1.0, -1.0, -1.0]), axes[k]))
    return np.stack(pivots), np.stack(local), angles


def disc_rotation_keys(directions):
    """For a world shader that rotates a vector about an axis by an angle (Blender's Vector
    Rotate node): per segment the base vector Rot(n_k, -theta_k) d_k and the axis n_k (both
    held through the segment), and the cumulative angle at every key (keyed linearly):
    rotating the base by theta gives exactly the lamp's great circle."""
    d = np.asarray(directions, float)
    axes, angles = great_circle_keys(d)
    base = np.stack([quat_rotate(quat_from_axis_angle(axes[k], -angles[k]), d[k]) for k in range(d.shape[0] - 1)])
    return base, axes, angles


def sun_direction_from_keys(pivot, axis, angle):
    """The lamp's +Z in the world for a pivot quaternion, lamp axis and angle."""
    child = quat_from_axis_angle(axis, angle)
    return quat_rotate(quat_mul(pivot, child), np.broadcast_to(np.array([0.0, 0.0, 1.0]), axis.shape))

