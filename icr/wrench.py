"""Primitive contact wrenches of frictionless point contacts.

A unit force ``n`` along the inward normal, applied at ``p``, has the scaled wrench
``w = (n, (p - c) x n / lambda)`` in R^6, with ``c`` the reference point (centre of mass) and
``lambda`` the torque length, so that qualities do not depend on the object's scale or units.
"""

from __future__ import annotations

import numpy as np

from .arrays import cross


def contact_wrenches(points, normals, reference_point, torque_length) -> np.ndarray:
    """Scaled primitive wrenches of unit normal forces.

    Parameters
    ----------
    points : (..., 3) float, metres
        Contact points in the mesh frame.
    normals : (..., 3) float
        Unit inward normals at the points (broadcast against ``points``).
    reference_point : (3,) float, metres
        Point about which torques are taken.
    torque_length : float, metres
        Torques are divided by it.

    Returns
    -------
    wrenches : (..., 6) float
        Force in the first three components, scaled torque in the last three.
    """
    points = np.asarray(points, dtype=float)
    normals = np.broadcast_to(np.asarray(normals, dtype=float), points.shape)
    torque = cross(points - np.asarray(reference_point, dtype=float), normals) / torque_length
    return np.concatenate([normals, torque], axis=-1)
