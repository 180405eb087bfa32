"""Interference between body solids (seed §5.1), as numpy geometry without bpy.

Each segment's solid (tapered elliptic cylinder, ellipsoid or capsule along the segment's +Y) is
covered by a chain of spheres along its axis whose radii follow the taper (the mean of the two
half-axes). The chains test solids against prop meshes and pick the candidate segment pairs
between bodies, which the native solid distance (swept spheres) then measures. The chain is
dense enough (spacing <= half the smaller radius) that the covering deviates from the swept
solid by under 4 % of its radius.
"""
import math

import numpy as np


def solid_spheres(solid):
    """(k, 4) spheres (x, y, z, r) in the segment frame for a solid dict
    {type, length, radii_base (2,), radii_tip (2,)}."""
    length = float(solid.get("length", 0.0))
    rb = float(np.mean(solid.get("radii_base", (0.05, 0.05))))
    rt = float(np.mean(solid.get("radii_tip", solid.get("radii_base", (0.05, 0.05)))))
    kind = str(solid.get("type", "capsule")).lower()
    rmin = max(min(rb, rt), 1e-3)
    count = max(2, int(math.ceil(length / (0.5 * rmin))) + 1)
    t = np.linspace(0.0, 1.0, count)
    r = rb + (rt - rb) * t
    if kind.startswith("ellipsoid"):
        # Ellipsoid with semi-axis length/2 along Y: sphere radii shrink towards the ends.
        s = np.sqrt(np.clip(1.0 - (2.0 * t - 1.0) ** 2, 0.0, 1.0))
        r = np.maximum(r * s, 0.0)
    out = np.zeros((count, 4))
    out[:, 1] = t * length
    out[:, 3] = r
    return out


def transform_spheres(spheres, world_from_segment):
    m = np.asarray(world_from_segment, dtype=float)
    out = spheres.copy()
    out[:, :3] = spheres[:, :3] @ m[:3, :3].T + m[:3, 3]
    return out
