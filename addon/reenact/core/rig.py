"""Which bone of an existing armature plays which robot-model segment (pure Python, no bpy).

Rigs name their bones in a few families: Rigify meta-rigs (`spine.003`, `thigh.L`), Mixamo
(`mixamorig:LeftUpLeg`), BVH exports named after segments (`LeftUpLeg`, `UpperLeg_L`) or after
joints (`LeftHip`, `LeftKnee`: a bone starts at its joint, so `LeftKnee` is the shin). Both the
robot model's segment names and the rig's bone names are turned into body *roles*; segments
and bones that share a role are paired.
"""
import re

SIDES = ("left", "right")
LIMB_ROLES = ("clavicle", "upper_arm", "forearm", "hand", "thigh", "shin", "foot", "toe")
CENTRE_ROLES = ("pelvis", "abdomen", "chest", "neck", "head")

# Per limb role, name patterns (the side already stripped), most specific first. A bone named
# after its joint maps to the segment that starts there.
_LIMB_PATTERNS = {
    "upper_arm": (r"upper_?arm", r"up_?arm", r"^arm$", r"humerus", r"shoulder"),
    "forearm": (r"fore_?arm", r"lower_?arm", r"low_?arm", r"elbow", r"radius", r"ulna"),
    "hand": (r"^hand$", r"wrist", r"^hand"),
    "clavicle": (r"clavicle", r"collar", r"shoulder"),
    "thigh": (r"thigh", r"up_?leg", r"upper_?leg", r"femur", r"^hip$", r"^leg$"),
    "shin": (r"shin", r"calf", r"lower_?leg", r"low_?leg", r"knee", r"tibia", r"^leg$"),
    "foot": (r"^foot$", r"ankle", r"^foot"),
    "toe": (r"toe", r"ball"),
}
_LIMB_ORDER = ("upper_arm", "forearm", "hand", "clavicle", "thigh", "shin", "foot", "toe")
_CENTRE_PATTERNS = {
    "pelvis": (r"^hips?$", r"pelvis", r"^root$", r"^spine$"),
    "head": (r"^head$", r"^head"),
    "neck": (r"^neck$", r"^neck"),
    "chest": (r"^chest$", r"upper_?chest", r"^chest", r"thorax", r"^spine_?2$", r"^spine_?002$"),
    "abdomen": (r"abdomen", r"lower_?back", r"^spine_?1$", r"^spine_?001$", r"^spine$", r"waist"),
}


def _split(name):
    """'mixamorig:LeftUpLeg' -> ('left', 'up_leg'); 'thigh.L' -> ('left', 'thigh')."""
    n = name.split(":")[-1]
    n = re.sub(r"^(def|org|mch|orig)[-_.]", "", n, flags=re.I)
    n = re.sub(r"([a-z])([A-Z])", r"\1_\2", n).lower()
    n = re.sub(r"[\s.\-]+", "_", n).strip("_")
    side = None
    for s, short in (("left", "l"), ("right", "r")):
        m = re.match(rf"^({s}|{short})_(.+)$", n) or re.match(rf"^(.+)_({s}|{short})$", n)
        if m:
            side = s
            n = m.group(2) if m.group(1) in (s, short) else m.group(1)
            break
        if n.startswith(s) and len(n) > len(s):
            side, n = s, n[len(s):].lstrip("_")
            break
    return side, n


def guess_roles(names, parents=None):
    """Map body roles ('pelvis', 'left_thigh', ...) to names. `parents` (name -> parent name or
    None) lets a spine chain without telling names (a Rigify meta-rig's spine.00N) be split into
    pelvis/abdomen/chest/neck/head by position along the chain."""
    roles = {}
    used = set()
    split = {n: _split(n) for n in names}

    for side in SIDES:
        for role in _LIMB_ORDER:
            for pattern in _LIMB_PATTERNS[role]:
                hit = [n for n in names if n not in used and split[n][0] == side
                       and re.search(pattern, split[n][1])]
                if hit:
                    roles[f"{side}_{role}"] = hit[0]
                    used.add(hit[0])
                    break

    centre = [n for n in names if split[n][0] is None and n not in used]
    rigify_spine = sorted(n for n in centre if re.fullmatch(r"spine(\.\d{3})?", n))
    if len(rigify_spine) >= 5 and parents is not None:
        # Rigify human meta-rig: spine (hips), .001, .002, .003 (chest), .004-.005 (neck), .006 (head)
        chain = rigify_spine
        roles.update(pelvis=chain[0], abdomen=chain[1], chest=chain[min(3, len(chain) - 3)],
                     neck=chain[-3] if len(chain) >= 7 else chain[-2], head=chain[-1])
        return roles
    for role in ("pelvis", "head", "neck", "chest", "abdomen"):
        for pattern in _CENTRE_PATTERNS[role]:
            hit = [n for n in centre if n not in used and re.search(pattern, split[n][1])]
            if hit:
                roles[role] = hit[0]
                used.add(hit[0])
                break
    return roles


def guess_mapping(segment_names, bone_names, bone_parents=None):
    """{segment: bone} for the segments whose role is found among the bones."""
    seg_roles = guess_roles(segment_names)
    bone_roles = guess_roles(bone_names, bone_parents)
    return {seg: bone_roles[role] for role, seg in seg_roles.items() if role in bone_roles}


def missing_required(mapping, segment_names):
    """Segments a tracker cannot do without (pelvis, thighs, shins) that are unmapped."""
    seg_roles = guess_roles(segment_names)
    need = ("pelvis", "left_thigh", "right_thigh", "left_shin", "right_shin")
    return [seg_roles[r] for r in need if r in seg_roles and seg_roles[r] not in mapping]
