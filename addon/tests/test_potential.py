"""Potential fields: Coulomb-law avoidance and chase, fused with a real tracked walk."""
import numpy as np
import pytest

from reenact.core.motion import gaussian_lowpass, heading
from reenact.core.potential import Agent, Prop, apply_path, bend_paths

from _modify_data import load_walk


def _turned(path, angle, pivot):
    c, s = np.cos(angle), np.sin(angle)
    d = path - pivot
    return np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], axis=1) + pivot


def _at(path, t):
    return path[min(t, len(path) - 1)]


def test_two_walkers_on_a_collision_course_avoid_and_arrive(shared_data):
    m = load_walk(shared_data)
    a_path = m.root_translation[:, :2]
    mid = 0.5 * (a_path[0] + a_path[-1])
    b_path = _turned(a_path, np.pi, mid) + [0.05, 0.0]  # head-on, 5 cm apart sideways
    # without the field they would walk through each other
    assert np.linalg.norm(a_path - b_path, axis=1).min() < 0.3
    radius = 0.3
    res = bend_paths([Agent(a_path, "avoid", radius=radius, name="A"),
                      Agent(b_path, "avoid", radius=radius, name="B")], k=1.0, fps=m.fps)
    n = max(len(r.path) for r in res)
    dist = [np.linalg.norm(_at(res[0].path, t) - _at(res[1].path, t)) for t in range(n)]
    assert min(dist) > 2 * radius + 0.1          # kept apart by the field itself
    assert res[0].contact_frames == 0 and res[1].contact_frames == 0
    for r, path in ((res[0], a_path), (res[1], b_path)):
        assert r.reached
        assert np.linalg.norm(r.path[-1] - gaussian_lowpass(path, m.fps / 2)[-1]) < 0.05
        assert 1.0 < r.stride_scale < 1.15        # a detour, not a loop
        assert np.all(np.diff(r.source_times) >= -1e-9) and np.isclose(r.source_times[-1], m.n_frames - 1)


def test_avoided_walk_turns_the_body_and_keeps_speed(shared_data):
    m = load_walk(shared_data)
    a_path = m.root_translation[:, :2]
    post = Prop(position=0.5 * (a_path[0] + a_path[-1]) + [0.1, 0.0], radius=0.4, charge=1.5)
    res, = bend_paths([Agent(a_path, "avoid", radius=0.3)], props=[post], k=1.0, fps=m.fps)
    assert res.reached and res.min_clearance > 0.05
    out = apply_path(m, res)
    assert out.n_frames == len(res.path)
    # the body faces along its new path (as the tracked walker faced along its own)
    def along(path):
        d = np.gradient(gaussian_lowpass(path, 8), axis=0)
        return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    bias = np.median(heading(m) - along(a_path))
    off = np.angle(np.exp(1j * (heading(out) - along(out.root_translation[:, :2]) - bias)))
    off0 = np.angle(np.exp(1j * (heading(m) - along(a_path) - bias)))
    assert np.degrees(np.abs(off[15:-15])).max() < np.degrees(np.abs(off0[15:-15])).max() + 5.0
    # it did turn (the detour is visible in the heading)
    assert np.degrees(np.ptp(heading(out)[15:-15])) > 20.0
    # speed stays that of the walk
    v0 = np.linalg.norm(np.diff(a_path, axis=0), axis=1).mean()
    v1 = np.linalg.norm(np.diff(res.path, axis=0), axis=1).mean()
    assert abs(v1 / v0 - 1.0) < 0.05
    # the gait's vertical bounce is the tracked one, replayed
    assert np.isclose(np.ptp(out.root_translation[:, 2]), np.ptp(m.root_translation[:, 2]), rtol=0.1)


def test_chase_closes_in_without_interpenetration(shared_data):
    m = load_walk(shared_data)
    a_path = m.root_translation[:, :2]
    # the target walks the same line at half the speed; the chaser starts 3 m to its side
    slow = np.stack([np.interp(np.arange(2 * len(a_path)) / 2.0, np.arange(len(a_path)), a_path[:, c])
                     for c in range(2)], axis=1)
    chaser_path = a_path + [3.0, 0.5]
    res = bend_paths([Agent(slow, "fixed", radius=0.3, name="target"),
                      Agent(chaser_path, "chase", radius=0.3, target=0, name="chaser")], k=1.0, fps=m.fps)
    r = res[1]
    d = np.array([np.linalg.norm(r.path[t] - _at(slow, t)) for t in range(len(r.path))])
    assert d[-1] < 0.5 * d[0]                         # the distance shrinks
    closing = d[: int(np.argmax(d < 0.7))]
    assert len(closing) > 10 and np.all(np.diff(closing[::10]) < 0)  # ... steadily while closing in
    assert d.min() >= 0.6 - 1e-6                      # bodies never overlap
    assert r.reached


def test_bad_agents_are_reported():
    with pytest.raises(ValueError, match="mode"):
        Agent(np.zeros((5, 2)), "flee")
    with pytest.raises(ValueError, match="target"):
        bend_paths([Agent(np.zeros((5, 2)) + np.arange(5)[:, None], "chase", target=3)])
