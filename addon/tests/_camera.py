"""Shared by the native-module tests: a camera placed by eye and target."""
import numpy as np


def cam_from_world_looking_at(eye, target):
    """cam_from_world (4x4) for an OpenCV camera (x right, y down, z forward) at `eye` looking
    at `target`, kept upright: its x axis is horizontal (world Z up)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z])
    T[:3, 3] = -T[:3, :3] @ eye
    return T
