"""Detected 2D joints (core.keypoints dicts) as Clip Editor tracks, and back.

One track per joint, named as the artist's joint markers are (the robot model's landmark names,
e.g. "left_knee"), a marker at each detected frame, muted where the detector's confidence is
below the threshold. Blender keeps one weight per track, not per frame, so the per-frame
confidence lives in the clip's custom property DETECTED ("reenact_detected", a JSON string:
{"threshold", "detector", "tracks": {name: {video frame: [x, y, confidence]}}}, x, y normalised
as markers are). A marker is a detection while it sits where the detector put it; one the artist
moved or added is theirs (a trusted marker, as today). MovieTrackingTrack takes no custom
properties, hence the clip's."""
import json

from ..core import keypoints as K

DETECTED = "reenact_detected"
SAME = 1e-5            # normalised distance under which a marker is still the detection


def detections(clip):
    """The clip's stored detections ({} when none): {"threshold", "detector", "tracks"}."""
    raw = clip.get(DETECTED)
    if not raw:
        return {}
    try:
        data = json.loads(raw)
    except ValueError:
        return {}
    data["tracks"] = {n: {int(f): v for f, v in fr.items()} for n, fr in data.get("tracks", {}).items()}
    return data


def is_detection(stored, name, video_frame, co):
    v = stored.get("tracks", {}).get(name, {}).get(video_frame)
    return v is not None and abs(v[0] - co[0]) < SAME and abs(v[1] - co[1]) < SAME


def write_tracks(clip, data, threshold=0.5, joints=K.PROJECT_JOINTS):
    """Writes keypoints `data` (resolution = the clip's) as one track per joint. A marker the
    artist placed or moved keeps its place; earlier detections at the written frames are replaced.
    Returns (tracks written, markers written, markers muted)."""
    w, h = clip.size
    res = data.get("resolution")
    if res and (int(res[0]), int(res[1])) != (w, h):
        raise K.KeypointError(f"keypoints are for {res[0]}x{res[1]} pixels but clip '{clip.name}' "
                              f"is {w}x{h}")
    if not res:
        data = dict(data, resolution=[w, h])
    old = detections(clip)
    stored = {"threshold": float(threshold), "detector": data.get("detector") or {},
              "settings": data.get("settings") or {}, "tracks": old.get("tracks", {})}
    tracks = clip.tracking.tracks
    written = muted = 0
    per_joint = K.joint_tracks(data, threshold, joints)
    for name, obs in per_joint.items():
        track = tracks.get(name)
        mine = stored["tracks"].setdefault(name, {})
        for vf, x, y, c, enabled in obs:
            cf = vf - clip.frame_offset
            if cf < 1:
                continue
            if track is None:
                track = tracks.new(name=name, frame=cf)
            else:
                m = track.markers.find_frame(cf, exact=True)
                if m is not None and not is_detection(stored, name, vf, m.co):
                    mine.pop(vf, None)   # the artist's own (or moved) marker stays theirs
                    continue
            marker = track.markers.insert_frame(cf, co=(x, y))
            marker.mute = not enabled
            mine[vf] = [x, y, c]
            written += 1
            muted += not enabled
    clip[DETECTED] = json.dumps({**stored, "tracks": {n: {str(f): v for f, v in fr.items()}
                                                      for n, fr in stored["tracks"].items()}})
    return len(per_joint), written, muted


def shot_keypoints(clip, landmark_names):
    """The detections still in the tracks, as a core.keypoints dict for shot["keypoints"] (video
    frames, pixels, y down), or None. Muted markers are left out; a detection the artist
    un-muted counts as at least the threshold's confidence."""
    stored = detections(clip)
    if not stored.get("tracks"):
        return None
    w, h = clip.size
    thr = stored.get("threshold", 0.5)
    lower = {n.lower(): n for n in landmark_names}
    frames = {}
    for track in clip.tracking.tracks:
        name = lower.get(track.name.strip().lower())
        if name is None or track.name not in stored["tracks"]:
            continue
        for marker in track.markers:
            vf = marker.frame + clip.frame_offset
            if marker.mute or not is_detection(stored, track.name, vf, marker.co):
                continue
            c = stored["tracks"][track.name][vf][2]
            frames.setdefault(vf, {})[name] = [marker.co[0] * w, (1.0 - marker.co[1]) * h, max(c, thr)]
    if not frames:
        return None
    return K.validate_keypoints(f"clip '{clip.name}'", K.make_keypoints(
        None, (w, h), frames, stored.get("detector") or {"name": "tracks"},
        dict(stored.get("settings") or {}, threshold=thr), fps=clip.fps or None,
        frame_count=clip.frame_duration))


def roi_from_selected(clip, video_frame, pad=0.2):
    """Pixels (x, y, w, h) around the selected tracks' markers at (or before) a video frame,
    widened by `pad` on each side, or None when fewer than two are selected there."""
    w, h = clip.size
    pts = []
    for track in clip.tracking.tracks:
        if not track.select:
            continue
        m = track.markers.find_frame(video_frame - clip.frame_offset, exact=False)
        if m is not None and not m.mute:
            pts.append((m.co[0] * w, (1.0 - m.co[1]) * h))
    if len(pts) < 2:
        return None
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    bw, bh = max(xs) - min(xs), max(ys) - min(ys)
    x0, y0 = max(0.0, min(xs) - pad * bw), max(0.0, min(ys) - pad * bh)
    x1, y1 = min(w, max(xs) + pad * bw), min(h, max(ys) + pad * bh)
    if x1 - x0 < 4 or y1 - y0 < 4:
        return None
    return int(x0), int(y0), int(x1 - x0), int(y1 - y0)
