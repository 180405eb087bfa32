"""Schedule files (seed Fig. 10): one per character, one line per action.

    # No.  Data   Option
    0      walk   1.2
    50     stand  hold
    70     hit    blend=8
    100    walk   0.8  repeat=2 mirror

`START ACTION [SPEED] [key=value | flag ...]`, `#` starts a comment. START is the scene frame the
line begins at (an integer, strictly increasing down the file), ACTION an action name (in double
quotes when it holds spaces), SPEED the playback speed (1.2 = 20 % faster; > 0). Options:

  blend=N    cross-fade of N frames from the previous line into this one (N >= 0)
  repeat=N   play the action N times in a row (N >= 1); root motion carries over between repeats
  mirror     swap left and right (the action played as its mirror image)
  hold       hold the action's last pose until the next line (a cyclic action otherwise keeps
             cycling to fill the gap; a non-cyclic one holds anyway)
  inplace    play the action in place: its root's horizontal travel is dropped (turns are kept)

No bpy here: the parser is pure Python, so it is tested with pytest and fuzzed. Every error names
`file:line:column: what was expected`.
"""
from dataclasses import dataclass, field

from .errors import ReenactError

MAX_BYTES = 4 * 1024 * 1024  # a schedule is a few hundred lines; anything this big is a mistake
OPTIONS = ("blend", "repeat", "mirror", "hold", "inplace")
_FLAGS = ("mirror", "hold", "inplace")
# Blender's frame range (the same on 3.4 .. 5.0; jobs/probe_limits.py): frame_current goes
# -1048574..1048574; an NLA strip outside it can never play, and NlaStrips.new() takes a C int.
FRAME_MIN, FRAME_MAX = -1048574, 1048574


class ScheduleError(ReenactError):
    """A schedule problem, printed as `file:line:column: message`."""

    def __init__(self, path, line, column, message):
        self.path = path
        super().__init__(message, path, line, column if line else None)


@dataclass
class ScheduleLine:
    start: int
    action: str
    speed: float = 1.0
    blend: int = 0
    repeat: int = 1
    mirror: bool = False
    hold: bool = False
    inplace: bool = False
    line: int = 0            # 1-based line in the file
    action_column: int = 0   # 1-based column of ACTION (for later "unknown action" errors)
    start_column: int = 1    # 1-based column of START (for later "ends past the frame range")


@dataclass
class Schedule:
    path: str
    lines: list = field(default_factory=list)

    def action_names(self):
        return sorted({ln.action for ln in self.lines})


def _tokens(text, lineno, path):
    """Split one line into (column, token) pairs; `#` starts a comment, "..." quotes a name."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c in " \t\r\f\v":
            i += 1
        elif c == "#":
            break
        elif c == '"':
            end = text.find('"', i + 1)
            if end < 0:
                raise ScheduleError(path, lineno, i + 1, 'expected a closing " for the quoted name')
            if end == i + 1:
                raise ScheduleError(path, lineno, i + 1, "expected a name inside the quotes")
            out.append((i + 1, text[i + 1:end], True))
            i = end + 1
        else:
            j = i
            while j < n and text[j] not in " \t\r\f\v#":
                j += 1
            out.append((i + 1, text[i:j], False))
            i = j
    return out


def _int(tok):
    try:
        return int(tok, 10)
    except ValueError:
        return None


def _number(tok):
    try:
        value = float(tok)
    except ValueError:
        return None
    return value if value == value and value not in (float("inf"), float("-inf")) else None


def parse_text(text, path="<schedule>"):
    """Parse schedule text; raises ScheduleError on the first problem."""
    schedule = Schedule(path=path)
    prev = None
    for lineno, raw in enumerate(text.split("\n"), start=1):
        toks = _tokens(raw, lineno, path)
        if not toks:
            continue
        col, tok, _ = toks[0]
        start = _int(tok)
        if start is None:
            raise ScheduleError(path, lineno, col,
                                f"expected a start frame (an integer), found '{tok}'")
        if not FRAME_MIN <= start <= FRAME_MAX:
            raise ScheduleError(path, lineno, col,
                                f"expected a start frame within Blender's frame range "
                                f"{FRAME_MIN}..{FRAME_MAX}, found {start}")
        if len(toks) < 2:
            raise ScheduleError(path, lineno, len(raw.rstrip()) + 2,
                                "expected an action name after the start frame")
        acol, action, quoted = toks[1]
        if not quoted and (_number(action) is not None or "=" in action):
            raise ScheduleError(path, lineno, acol, f"expected an action name, found '{action}'")
        entry = ScheduleLine(start=start, action=action, line=lineno, action_column=acol, start_column=col)
        rest = toks[2:]
        if rest and "=" not in rest[0][1] and rest[0][1] not in _FLAGS and not rest[0][2]:
            scol, stok, _ = rest[0]
            speed = _number(stok)
            if speed is None:
                raise ScheduleError(path, lineno, scol,
                                    f"expected a speed (a number > 0) or an option "
                                    f"({', '.join(OPTIONS)}), found '{stok}'")
            if speed <= 0:
                raise ScheduleError(path, lineno, scol,
                                    f"expected a speed > 0, found {stok} (a line cannot play "
                                    f"backwards or stand still)")
            if speed > 100:
                raise ScheduleError(path, lineno, scol, f"expected a speed <= 100, found {stok}")
            entry.speed = speed
            rest = rest[1:]
        seen = set()
        for ocol, otok, oquoted in rest:
            key, eq, value = otok.partition("=")
            if oquoted or key not in OPTIONS:
                raise ScheduleError(path, lineno, ocol,
                                    f"expected an option ({', '.join(OPTIONS)}), found '{otok}'")
            if key in seen:
                raise ScheduleError(path, lineno, ocol, f"option '{key}' given twice")
            seen.add(key)
            if key in _FLAGS:
                if eq:
                    raise ScheduleError(path, lineno, ocol,
                                        f"expected '{key}' alone (a flag takes no value)")
                setattr(entry, key, True)
                continue
            vcol = ocol + len(key) + 1
            number = _int(value) if eq else None
            if number is None:
                raise ScheduleError(path, lineno, vcol if eq else ocol,
                                    f"expected {key}=N with N an integer, found '{otok}'")
            if key == "blend" and not 0 <= number <= 100000:
                raise ScheduleError(path, lineno, vcol, f"expected blend >= 0 frames, found {number}")
            if key == "repeat" and not 1 <= number <= 10000:
                raise ScheduleError(path, lineno, vcol,
                                    f"expected repeat between 1 and 10000, found {number}")
            setattr(entry, key, number)
        if prev is not None and start <= prev.start:
            raise ScheduleError(path, lineno, col,
                                f"expected a start frame after {prev.start} (line {prev.line}): "
                                f"lines must not overlap, found {start}")
        schedule.lines.append(entry)
        prev = entry
    if not schedule.lines:
        raise ScheduleError(path, 1, 1, "expected at least one line 'START ACTION [SPEED] [options]'")
    return schedule


def decode(data, path):
    """UTF-8 text of a schedule or scene file, or a ScheduleError at the first bad byte."""
    if len(data) > MAX_BYTES:
        raise ScheduleError(path, 1, 1, f"file is too large ({len(data)} bytes; a schedule is "
                                        f"at most {MAX_BYTES // (1024 * 1024)} MB)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ScheduleError(path, line, column,
                            f"expected UTF-8 text, found byte 0x{data[exc.start]:02x}") from None
    if "\x00" in text:
        line = text.count("\n", 0, text.index("\x00")) + 1
        raise ScheduleError(path, line, 1, "expected text, found a NUL byte (a binary file?)")
    return text.lstrip("\ufeff")


def parse_file(path):
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_BYTES + 1)
    except FileNotFoundError:
        raise ScheduleError(path, None, None, "schedule file not found") from None
    except OSError as exc:
        raise ScheduleError(path, None, None, f"cannot read the schedule: {exc.strerror}") from None
    return parse_text(decode(data, path), path)


def check_actions(schedule, known, max_name_bytes=None):
    """Raise at the first line whose action is not in `known` (names of available actions).
    `max_name_bytes`: the Blender's longest ID name (63 bytes before 5.0, 255 from 5.0): a
    longer ACTION can never name an Action there."""
    known = set(known)
    for ln in schedule.lines:
        size = len(ln.action.encode("utf-8"))
        if max_name_bytes and size > max_name_bytes and ln.action not in known:
            raise ScheduleError(schedule.path, ln.line, ln.action_column,
                                f"action name is {size} bytes long; Blender's Action names hold at "
                                f"most {max_name_bytes} bytes, so no action can be called that")
        if ln.action not in known:
            listing = ", ".join(sorted(known)[:12]) or "none"
            more = " ..." if len(known) > 12 else ""
            raise ScheduleError(schedule.path, ln.line, ln.action_column,
                                f"unknown action '{ln.action}' (available: {listing}{more})")


