"""Schedule-to-timeline rules shared by the NLA builder (no bpy): strip timing, repeats that fill
a gap, and the left/right partner of a bone for `mirror`."""
import math
import re

_SIDE_RULES = (
    # (pattern, replacement) pairs tried in order; each swaps one way, the table holds both ways.
    (r"^(left)(?=[_.\- A-Z]|$)", "right"), (r"^(right)(?=[_.\- A-Z]|$)", "left"),
    (r"^(Left)", "Right"), (r"^(Right)", "Left"), (r"^(LEFT)", "RIGHT"), (r"^(RIGHT)", "LEFT"),
    (r"([_.\-])(left)$", r"\1right"), (r"([_.\-])(right)$", r"\1left"),
    (r"([_.\-])(Left)$", r"\1Right"), (r"([_.\-])(Right)$", r"\1Left"),
    (r"([_.\-])L$", r"\1R"), (r"([_.\-])R$", r"\1L"),
    (r"([_.\-])l$", r"\1r"), (r"([_.\-])r$", r"\1l"),
    (r"^L([_.\-])", r"R\1"), (r"^R([_.\-])", r"L\1"),
    (r"^l([_.\-])", r"r\1"), (r"^r([_.\-])", r"l\1"),
)


def mirror_name(name, names):
    """The bone on the other side (`left_thigh` <-> `right_thigh`, `thigh.L` <-> `thigh.R`,
    `mixamorig:LeftArm` <-> `mixamorig:RightArm`), or `name` itself for a centre bone."""
    prefix, _, bare = name.rpartition(":")
    prefix = prefix + ":" if prefix else ""
    for pattern, repl in _SIDE_RULES:
        other, n = re.subn(pattern, repl, bare, count=1)
        if n and prefix + other in names:
            return prefix + other
    return name


def fill_repeats(line, next_line, action_length):
    """Repeats a cyclic action needs to last until the next line's cross-fade is over."""
    if next_line is None or line.hold or action_length <= 0:
        return max(line.repeat, 1)
    span = (next_line.start + next_line.blend - line.start) * line.speed
    return max(line.repeat, int(math.ceil(span / action_length - 1e-9)))


def strip_length(action_length, repeats, speed):
    """Scene frames a strip lasts."""
    return action_length * repeats / speed
