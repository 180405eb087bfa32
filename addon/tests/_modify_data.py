"""Real walks for the motion-modification tests (skip when ../shared is absent)."""
import os

import pytest

WALKS = ("bandai_dataset-1_walk_normal_001.bvh", "cmu_131_01.bvh")
# Units stated by the data README (Bandai: cm; CMU via bvh11: 1/0.45 inch)
UNITS = {"bandai_dataset-1_walk_normal_001.bvh": "cm", "cmu_131_01.bvh": "cmu"}


def load_walk(shared_data, name=WALKS[0]):
    from reenact.core import bvh
    from reenact.core.motion import from_bvh

    path = os.path.join(shared_data, "mocap", name)
    if not os.path.exists(path):
        pytest.skip(f"{path} absent")
    return from_bvh(bvh.load(path), unit=UNITS.get(name))
