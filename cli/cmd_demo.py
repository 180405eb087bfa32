"""`./reenact demo [--quick]`: the seed's demo (§5.4) end to end, sample_scenes/monster_and_heroine.

Stages (each timed; the slow ones cached by their inputs, so a rerun only redoes what changed):
  build      the native core (incremental)
  hit clip   the second source: a keyframed punch filmed by the benchmark's body (Cycles, film look)
  track      the walk from vtest.avi (the man in the black coat; keyframe markers -> keyframes, floor
             + straight-walk constraints; --walk oldfilm: the gendarme in the old silent film, the
             camera estimated, the keypoint detector's joints as evidence — experimental: it does
             not yet compose, see the scene README) and the hit from the hit clip, by our tracker
             (keyframes interpolated if it is not built); every walk frame labelled keyframe /
             tracked / interpolated / held; the walk judged on held-out annotated frames
  figures    out/demo/oldfilm_walk_tracking.png (or vtest_walk_tracking.png: tracked model over the
             footage + residual curve), out/demo/hit_tracking.png
  compose    in Blender: the action libraries, the scene file, the potential field on the
             monster's approach and chase, foot contact on the floor, the interference check
  render     Cycles -> PNG frames, the MP4 and a contact sheet
"""
import hashlib
import json
import os
import time

from cli.common import OUT_DIR, ROOT, ReenactError, Stopwatch, ensure_built, log, run_blender
from demo import steps as D
from cli.cmd_compose import run_scene_job
from cli.cmd_render import encode_mp4

QUICK = {"resolution": [320, 180], "samples": 4, "frame_step": 3}
FULL = {"resolution": [640, 360], "samples": 6, "frame_step": 1}
MONSTER_HEIGHT = 2.1   # must match scene.toml
HEROINE_HEIGHT = 1.65


def add_parser(sub):
    p = sub.add_parser("demo", help="run the seed's demo end to end (track, compose, render)",
                       description="Tracks the walk in the old silent film (or vtest.avi) and the filmed hit, composes the "
                                   "monster-and-heroine scene (sample_scenes/monster_and_heroine), bends "
                                   "the chase with the potential field, fixes the feet, checks "
                                   "interference and renders out/demo/monster_and_heroine.mp4 with a "
                                   "contact sheet (the old film above the re-enactment). Tracking and the hit clip are cached.")
    p.add_argument("--quick", action="store_true",
                   help="small and short: 320x180, 4 samples, every 3rd frame (a few minutes)")
    p.add_argument("--no-render", action="store_true", help="stop after composing (writes the .blend)")
    p.add_argument("--walk", choices=("vtest", "oldfilm"), default="vtest",
                   help="where the walk is tracked from: the man in the black coat in vtest.avi (default) or "
                        "the gendarme in the old silent film (experimental, with the keypoint detector)")
    p.add_argument("--interpolate", action="store_true",
                   help="use the keyframes interpolated instead of the tracker (for comparison)")
    return p


def _residuals(result, n_out, src_fps, dst_fps=24.0):
    res = [fr.get("residual", float("nan")) for fr in result["frames"]]
    out = []
    for j in range(n_out):
        i = min(len(res) - 1, int(round(j * src_fps / dst_fps)))
        v = res[i]
        out.append(float(v) if v == v else None)  # an untracked frame has no residual (not 0)
    return out


def _action(poses, residuals, source, tags, description, **extra):
    meta = {"source": source}
    meta.update(extra)
    return {"poses": poses, "residuals": residuals or [None] * len(poses), "metadata": meta,
            "tags": list(tags), "description": description}


def run(args):
    watch = Stopwatch()
    t_start = time.monotonic()
    ensure_built(target="_native")
    watch.lap("build")
    S = D.SCENE_DIR
    settings = QUICK if args.quick else FULL
    tag = "quick" if args.quick else "full"
    os.makedirs(D.WORK, exist_ok=True)

    # sources
    hit = D.hit_clip(os.path.join(S, "hit_clip.json"))
    D._say(f"hit clip {hit['clip']} ({hit['frames']} frames at {hit['fps']:g} fps"
           f"{', rendered now' if hit['rendered_seconds'] else ', cached'})")
    watch.lap("hit clip")
    if args.walk == "oldfilm":
        walk_path = os.path.join(S, "oldfilm_walk.shot.json")
        walk_shot, walk_info = D.oldfilm_shot(walk_path)
        c = walk_info["camera"]
        if "focal_px" in c:
            D._say(f"old film camera estimated from the keyframes: f={c['focal_px']:.0f} px, "
                   f"{c['height_m']:.2f} m high, tilt {c['tilt_deg']:.1f} deg")
    else:
        walk_path = os.path.join(S, "vtest_walk.align.json")
        walk_shot = D.walk_shot(walk_path, os.path.join(S, "vtest_walk.constraints.json"))
        walk_info = None
    wa, wb = walk_shot["frame_range"]
    wkeys = [k["frame"] for k in walk_shot["keyframes"]]
    gap = (wkeys[-1] - wkeys[0]) / max(1, len(wkeys) - 1) / float(walk_shot["fps"])
    walk_source = (f"{os.path.basename(walk_shot['clip'])} frames {wa}-{wb} at {walk_shot['fps']:g} fps, "
                   f"{len(wkeys)} keyframes ({gap:.2f} s apart: {wkeys})"
                   + (", with the keypoint detector" if "keypoints" in walk_shot else ""))
    D._say(f"walk source ({args.walk}): {walk_source}")
    walk = D.track("walk", walk_shot, force_interpolate=args.interpolate)
    hit_shot = D.hit_shot(hit)
    hitr = D.track("hit", hit_shot, force_interpolate=args.interpolate)
    for r in (walk, hitr):
        when = "cached" if r["cached"] else f"{r['seconds']:.1f} s"
        n = D.label_counts(D.frame_labels(r))
        D._say(f"{r['name']}: {len(r['frames'])} frames ({r['method']}, {when}): "
               + ", ".join(f"{n[k]} {k}" for k in D.LABELS))
    watch.lap("track")
    walk_labels = D.label_counts(D.frame_labels(walk))
    if args.walk == "oldfilm":
        # judged on the hand-annotated truth, at its judged frames only (never keyframes or tuning frames)
        check = D.check_truth(walk_shot, walk, walk_info["truth"], walk_info["detector"])
        check_json = os.path.join(D.WORK, "oldfilm_walk_check.json")
        D.write_json(check_json, check)
        m = check["methods"]
        D._say(f"walk vs the truth's judged frames {check['judged_frames']} "
               f"({m['walk']['n']} joints; not the keyframes {check['excluded']['truth_keyframes']} "
               f"nor the tuning frames {check['excluded']['tuning_frames']}):")
        for name, title in (("walk", f"walk ({walk['method']})"), ("interpolated", "keyframes interpolated"),
                            ("detector", "detector alone")):
            v = m.get(name) or {}
            if v.get("n"):
                D._say(f"  {title:24s} mean {v['px_mean']:.2f} px, median {v['px_median']:.2f} px "
                       f"({v['pct_height_median']:.2f} % of height), missing {v['missing']}")
        for lab, v in check["walk_by_label"].items():
            D._say(f"  walk at its {lab} frames {v['frames']}: mean {v['px_mean']:.2f} px, median {v['px_median']:.2f} px")
        D._say("  per frame (label: walk/interpolated px): " + ", ".join(
            f"{f} {r['label']}: {r['walk_px']:.1f}/{r['interpolated_px']:.1f}" for f, r in sorted(check["frames"].items())))
        truth = D.read_json(walk_info["truth"], "truth file")
        with open(walk_path) as f:
            markers = json.load(f)["markers"]
        held_out = [{"frame": f, "joints": {j: v for j, v in truth["frames"][str(f)].items() if j != "occluded"}}
                    for f in check["judged_frames"]]
        picks = sorted(set([wa, wb] + check["judged_frames"][::2]))
        fig_walk = D.tracking_figure(walk_shot, walk, markers, os.path.join(D.WORK, "oldfilm_walk_tracking.png"),
                                     picks=picks, held_out=held_out, check=check)
    else:
        with open(walk_path) as f:
            markers = json.load(f)["markers"]
        # judged on the footage: markers placed by eye, never the tracker's input (but seen by choices)
        check_path = os.path.join(S, "vtest_walk.check.json")
        check = D.check_markers(walk_shot, walk["frames"], check_path)
        check["labels"] = walk_labels
        check_json = os.path.join(D.WORK, "vtest_walk_check.json")
        D.write_json(check_json, check)
        D._say(f"walk vs check markers ({len(check['frames'])} frames): {walk['method']} "
               f"{check['mean']['tracked']:.2f} px, keyframes interpolated {check['mean']['interpolated']:.2f} px; "
               "per frame " + ", ".join(f"{f}: {r['tracked']:.1f}/{r['interpolated']:.1f}"
                                        for f, r in sorted(check["frames"].items())))
        for name, v in check["split"].items():
            D._say(f"  {name} frames {v['frames']}: {walk['method']} {v['tracked']:.2f} px, "
                   f"interpolated {v['interpolated']:.2f} px")
        if check.get("seen_clip"):
            D._say("  a seen clip: every check frame took part in a choice (vtest_walk.check.json \"chose\")")
        D._say("  by joints (tracked/interpolated px): " +
               ", ".join(f"{g} {v['tracked']:.1f}/{v['interpolated']:.1f}" for g, v in check["groups"].items()))
        held_out = D.read_json(check_path, "held-out markers")["markers"]
        picks = sorted(set([1, 22] + list(check["frames"])))
        fig_walk = D.tracking_figure(walk_shot, walk, markers, os.path.join(D.WORK, "vtest_walk_tracking.png"),
                                     picks=picks, held_out=held_out, check=check)
    fig_hit = D.tracking_figure(hit_shot, hitr, [], os.path.join(D.WORK, "hit_tracking.png"),
                                picks=[1, 8, 15, 21, 28, 35])
    watch.lap("figures")

    # actions on each character's body (scene rate, retargeted to its height)
    walk24 = D.resample(walk["frames"], walk["fps"])
    truth = D.read_json(hit["truth"], "truth file")
    hit24 = D.resample(hitr["frames"], hitr["fps"])
    fall, _ = D.keyframed(os.path.join(S, "fall.keyframes.json"), MONSTER_HEIGHT)
    turn, _ = D.keyframed(os.path.join(S, "turn.keyframes.json"), HEROINE_HEIGHT)
    walk_res = _residuals(walk, len(walk24), walk["fps"])
    hit_res = _residuals(hitr, len(hit24), hitr["fps"])
    walk_meta = dict(clip=walk_shot["clip"], frame_range=walk_shot["frame_range"], fps=walk["fps"],
                     method=walk["method"], keyframes=walk["keyframes"], frame_labels=walk_labels,
                     detector="keypoints" in walk_shot)
    hit_meta = dict(clip=hit["clip"], frame_range=hit_shot["frame_range"], fps=hit["fps"],
                    method=hitr["method"], keyframes=hitr["keyframes"])
    walk_who = ("the gendarme walking in, the old silent film" if args.walk == "oldfilm"
                else "the man in the black coat, vtest.avi")
    lib = os.path.join(D.WORK, "library")
    walk_height = float(walk_shot["model"].get("height", 1.75))
    monster_walk = D.retarget(walk24, None, walk_height, MONSTER_HEIGHT)
    heroine_walk = D.retarget(walk24, None, walk_height, HEROINE_HEIGHT)
    heroine_hit = D.retarget(hit24, truth["rest_joints"], None, HEROINE_HEIGHT)
    looks = D.read_looks(S)
    job = {
        "scene": os.path.join(S, "scene.toml"),
        "blend": os.path.join(D.WORK, f"monster_and_heroine_{tag}.blend"),
        "characters": {
            "monster": {"height": MONSTER_HEIGHT, "library": os.path.join(lib, "monster.blend"),
                        "look": looks.get("monster", {}),
                        "actions": {
                            "walk": _action(monster_walk, walk_res, f"tracked from {walk_source}", ("tracked", "walk"),
                                            walk_who, **walk_meta),
                            "fall": _action(fall, None, "keyframes (fall.keyframes.json)", ("keyframed", "fall"),
                                            "hit in the chest, sits down hard, gets up")}},
            "heroine": {"height": HEROINE_HEIGHT, "library": os.path.join(lib, "heroine.blend"),
                        "look": looks.get("heroine", {}),
                        "actions": {
                            "walk": _action(heroine_walk, walk_res, f"tracked from {walk_source}", ("tracked", "walk"),
                                            walk_who, **walk_meta),
                            "hit": _action(heroine_hit, hit_res, "tracked from the hit clip", ("tracked", "hit"),
                                           "a left jab filmed as an old movie", **hit_meta),
                            "stand": _action([heroine_hit[0]] * 24, None, "first pose of the hit",
                                             ("tracked", "stand"), "ready stance"),
                            "turn": _action(turn, None, "keyframes (turn.keyframes.json)", ("keyframed", "turn"),
                                            "turns to flee")}},
        },
        "modify": [
            {"op": "chase", "character": "monster", "target": "heroine", "frames": [1, 126], "k": 1.0},
            {"op": "chase", "character": "monster", "target": "heroine", "frames": [189, 300], "k": 1.0},
            {"op": "feet", "character": "monster", "floor": 0.0, "keep": [[132, 188]]},
            {"op": "feet", "character": "heroine", "floor": 0.0},
        ],
        "stage": {"sky": [0.55, 0.63, 0.75], "sky_strength": 0.45, "floor": [0.26, 0.26, 0.24]},
        "render": dict(settings, out=os.path.join(D.WORK, f"frames_{tag}")),
        "interference_step": 3 if args.quick else 1,
    }
    job_path = os.path.join(D.WORK, f"job_{tag}.json")
    D.write_json(job_path, job)
    result_path = os.path.join(D.WORK, f"result_{tag}.json")
    if os.path.exists(result_path):
        os.remove(result_path)
    rc, tail = run_blender(os.path.join(ROOT, "jobs", "demo_blender.py"), [job_path, result_path])
    if not os.path.exists(result_path):
        raise ReenactError(f"compose: Blender stopped without a result (exit {rc}); rerun with REENACT_DEBUG=1\n"
                           + tail[-2000:])
    with open(result_path) as f:
        res = json.load(f)
    if not res.get("ok"):
        raise ReenactError(f"compose: {res.get('error')}")
    watch.lap("compose")
    outputs = {"blend": job["blend"], "walk figure": fig_walk, "walk check": check_json, "hit figure": fig_hit}
    if not args.no_render:
        frames_dir = job["render"]["out"]
        # a new composition invalidates the frames rendered from the previous one
        stamp = os.path.join(frames_dir, ".composed")
        # the composed scene itself, not its size: a change of the composing code may keep the size
        with open(job["blend"], "rb") as f:
            key = json.dumps([job, hashlib.sha1(f.read()).hexdigest()], sort_keys=True, default=str)
        if os.path.exists(stamp) and open(stamp).read() != key:
            for name in os.listdir(frames_dir):
                if name.startswith("frame_") and name.endswith(".png"):
                    os.remove(os.path.join(frames_dir, name))
        os.makedirs(frames_dir, exist_ok=True)
        with open(stamp, "w") as f:
            f.write(key)
        r = run_scene_job(["render", job["blend"], frames_dir, -1, -1, -1, -1, -1], "render")
        first, last = r["frames"]
        name = "monster_and_heroine" + ("_quick" if args.quick else "") + ".mp4"
        mp4 = os.path.join(D.WORK, name)
        encode_mp4(frames_dir, first, last, r["fps"], mp4)
        sheet = D.contact_sheet(frames_dir, first, last, os.path.join(D.WORK, name.replace(".mp4", "_sheet.png")),
                                count=16, fps=r["fps"],
                                source=(D.strip_path(fig_walk), f"the source: {walk_source}; "
                                        "the tracked model drawn over the footage"))
        outputs.update({"video": f"{mp4} ({last - first + 1} frames at {r['fps']:g} fps, "
                                 f"{r['resolution'][0]}x{r['resolution'][1]}, {r['samples']} samples)",
                        "contact sheet": sheet})
        watch.lap("render")
    # the summary
    log("reenact: demo: stages:")
    for stage, secs in watch.stages:
        log(f"  {stage:10s} {secs:7.1f} s")
    log(f"  {'total':10s} {time.monotonic() - t_start:7.1f} s")
    for line in res.get("modifications", []):
        log(f"reenact: demo: {line}")
    if res.get("distance"):
        d = res["distance"]
        log(f"reenact: demo: monster-heroine distance: min {d['min']:.2f} m at frame {d['min_frame']}; "
            f"each second: {d['per_second']}")
    log(f"reenact: demo: interference: {'; '.join(res.get('interference') or ['none'])}")
    for k, v in outputs.items():
        log(f"reenact: demo: {k}: {v}")
    return 0
