"""Foot contact correction (Kovar et al. 2002) on real mocap walks with injected sliding."""
import numpy as np
import pytest

from reenact.core.foot_contact import (ContactPhase, _straightness, detect_contacts, fix_foot_contact,
                                       ground_height, inject_sliding, measures)
from reenact.core.motion import find_legs

from _modify_data import WALKS, load_walk


@pytest.mark.parametrize("walk", WALKS)
def test_sliding_walk_gets_planted_feet(shared_data, walk):
    clean = load_walk(shared_data, walk)
    slid = inject_sliding(clean, speed_gain=1.10, wobble=0.02)
    phases = detect_contacts(slid)
    legs = find_legs(slid.skeleton)
    assert {p.leg for p in phases} == {0, 1} and len(phases) >= 6
    before = measures(slid, phases)
    assert before["slide_max"] > 0.03          # the injected sliding is there to fix
    fixed, planted = fix_foot_contact(slid, phases)
    after = measures(fixed, phases)
    # foot slide during every contact phase below 1 cm
    assert max(after["slides"]) < 0.01, after["slides"]
    # no over-extension: every target reached, no leg straighter than allowed or than it was
    assert max(fixed.meta["foot_contact"]["ik_residual"].values()) < 1e-6
    _, pos_in = slid.fk()
    _, pos_out = fixed.fk()
    for leg in legs:
        allowed = np.maximum(0.98, _straightness(pos_in, slid.skeleton, leg)) + 1e-6
        assert np.all(_straightness(pos_out, slid.skeleton, leg) <= allowed)
    # no pop at the contact boundaries: per-frame joint acceleration stays bounded
    assert after["boundary_accel"] <= 1.5 * before["max_accel"]
    assert after["max_accel"] <= 1.5 * before["max_accel"]
    assert after["p99_accel"] <= 1.25 * before["p99_accel"]
    # planted feet are where the phase said (on the floor, at the centroid)
    for ph in planted:
        k = legs[ph.leg].foot if ph.joint == "ankle" else legs[ph.leg].toe
        assert np.abs(pos_out[ph.start:ph.end + 1, k] - ph.position).max() < 0.011
    # the input is untouched
    assert np.allclose(slid.root_translation, inject_sliding(clean, 1.10, 0.02).root_translation)


def test_floor_at_another_height(shared_data):
    m = inject_sliding(load_walk(shared_data), speed_gain=1.10, wobble=0.02)
    tracked = ground_height(m)
    phases = detect_contacts(m)
    fixed, planted = fix_foot_contact(m, phases, floor_height=tracked + 0.15)
    legs = find_legs(m.skeleton)
    _, pos_in = m.fk()
    _, pos_out = fixed.fk()
    assert np.isclose(fixed.meta["foot_contact"]["floor_lift"], 0.15)
    for ph in planted:
        k = legs[ph.leg].foot if ph.joint == "ankle" else legs[ph.leg].toe
        lifted = pos_out[ph.start:ph.end + 1, k, 2] - np.median(pos_in[ph.start:ph.end + 1, k, 2])
        assert np.abs(lifted - 0.15).max() < 0.02
    assert max(measures(fixed, phases)["slides"]) < 0.01


def test_phases_given_as_scene_constraints(shared_data):
    m = inject_sliding(load_walk(shared_data), speed_gain=1.10, wobble=0.02)
    detected = [p for p in detect_contacts(m) if p.leg == 0 and p.joint == "ankle"]
    given = [ContactPhase(0, "ankle", detected[1].start, detected[1].end)]
    fixed, planted = fix_foot_contact(m, given)
    assert len(planted) == 1
    assert measures(fixed, given)["slide_max"] < 1e-6
    assert measures(m, given)["slide_max"] > 0.01
    # the other foot is left alone, far from the constraint
    legs = find_legs(m.skeleton)
    _, a = m.fk()
    _, b = fixed.fk()
    far = [t for t in range(m.n_frames) if abs(t - given[0].start) > 30 and abs(t - given[0].end) > 30]
    assert np.abs(a[far, legs[1].foot] - b[far, legs[1].foot]).max() < 1e-6
    with pytest.raises(ValueError, match="outside the motion"):
        fix_foot_contact(m, [ContactPhase(0, "ankle", 10, m.n_frames + 5)])
