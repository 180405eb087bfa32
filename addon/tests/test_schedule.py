"""Schedule parser (core/schedule.py): the seed's Fig. 10 format and its error messages."""
import random

import pytest

from reenact.core import schedule as sch

FIG10 = """# No.  Data   Option
0      walk   1.2
50     stand
70     hit    blend=8   # the hit lands
85     turn   hold
100    walk   0.8  repeat=2 mirror
130    "side step" inplace
"""


def test_fig10_layout():
    s = sch.parse_text(FIG10, "hero.schedule")
    assert [ln.start for ln in s.lines] == [0, 50, 70, 85, 100, 130]
    assert [ln.action for ln in s.lines] == ["walk", "stand", "hit", "turn", "walk", "side step"]
    assert s.lines[0].speed == pytest.approx(1.2)
    assert s.lines[1].speed == 1.0
    assert s.lines[2].blend == 8 and s.lines[2].line == 4
    assert s.lines[3].hold and not s.lines[3].mirror
    assert s.lines[4].repeat == 2 and s.lines[4].mirror and s.lines[4].speed == pytest.approx(0.8)
    assert s.lines[5].inplace
    assert s.action_names() == ["hit", "side step", "stand", "turn", "walk"]


@pytest.mark.parametrize("text, where, words", [
    ("0 walk\nx stand\n", "2:1", "start frame"),
    ("0 walk\n1.5 stand\n", "2:1", "start frame"),
    ("0\n", "1:3", "action name"),
    ("0 12\n", "1:3", "action name"),
    ("0 walk fast\n", "1:8", "speed"),
    ("0 walk -1\n", "1:8", "speed > 0"),
    ("0 walk 0\n", "1:8", "speed > 0"),
    ("0 walk nan\n", "1:8", "speed"),
    ("0 walk inf\n", "1:8", "speed"),
    ("0 walk 1.0 blend=x\n", "1:18", "blend=N"),
    ("0 walk 1.0 blend=-3\n", "1:18", "blend >= 0"),
    ("0 walk repeat=0\n", "1:15", "repeat between"),
    ("0 walk  bogus=1\n", "1:9", "expected an option"),
    ("0 walk 1 2\n", "1:10", "expected an option"),
    ("0 walk mirror=1\n", "1:8", "flag"),
    ("0 walk mirror mirror\n", "1:15", "twice"),
    ("10 walk\n10 stand\n", "2:1", "must not overlap"),
    ("10 walk\n\n# c\n  5 stand\n", "4:3", "after 10 (line 1)"),
    ('0 "walk\n', "1:3", "closing"),
    ("# only a header\n", "1:1", "at least one line"),
    ("0 walk\n99999999999 walk\n", "2:1", "within Blender's frame range -1048574..1048574"),
    ("  1048575 walk\n", "1:3", "frame range"),
    ("-1048575 walk\n", "1:1", "frame range"),
])
def test_errors_name_line_and_column(text, where, words):
    with pytest.raises(sch.ScheduleError) as err:
        sch.parse_text(text, "s.txt")
    msg = str(err.value)
    assert msg.startswith(f"s.txt:{where}: "), msg
    assert words in msg, msg
    assert "\n" not in msg


def test_frame_range_ends_are_accepted():
    s = sch.parse_text("-1048574 walk\n1048574 stand\n", "s.txt")
    assert [ln.start for ln in s.lines] == [-1048574, 1048574]
    assert [ln.start_column for ln in s.lines] == [1, 1]


def test_action_name_longer_than_blenders_limit():
    s = sch.parse_text("0 walk\n10 " + "é" * 32 + "\n", "s.txt")  # 64 bytes
    with pytest.raises(sch.ScheduleError) as err:
        sch.check_actions(s, ["walk"], max_name_bytes=63)
    assert str(err.value).startswith("s.txt:2:4: action name is 64 bytes long; Blender's Action names hold at most 63")
    with pytest.raises(sch.ScheduleError, match="unknown action"):  # 5.0 holds 255: just unknown
        sch.check_actions(s, ["walk"], max_name_bytes=255)


def test_unknown_action_names_its_line(tmp_path):
    p = tmp_path / "a.schedule"
    p.write_text("0 walk\n20  jump 1.0\n")
    s = sch.parse_file(str(p))
    sch.check_actions(s, ["walk", "jump"])
    with pytest.raises(sch.ScheduleError) as err:
        sch.check_actions(s, ["walk", "stand"])
    assert str(err.value).startswith(f"{p}:2:5: unknown action 'jump'")
    assert "stand" in str(err.value)


def test_file_problems(tmp_path):
    bad = tmp_path / "bad.schedule"
    bad.write_bytes(b"0 walk\n10 st\xffand\n")
    with pytest.raises(sch.ScheduleError, match=r"bad.schedule:2:6: expected UTF-8 text, found byte 0xff"):
        sch.parse_file(str(bad))
    nul = tmp_path / "nul.schedule"
    nul.write_bytes(b"0 walk\n\x00\x01")
    with pytest.raises(sch.ScheduleError, match=r"nul.schedule:2:1: .*NUL"):
        sch.parse_file(str(nul))
    with pytest.raises(sch.ScheduleError, match=r"missing.schedule: schedule file not found"):
        sch.parse_file(str(tmp_path / "missing.schedule"))
    huge = tmp_path / "huge.schedule"
    with open(huge, "wb") as f:
        f.write(b"# x\n" * (sch.MAX_BYTES // 4 + 10))
    with pytest.raises(sch.ScheduleError, match=r"huge.schedule:1:1: file is too large"):
        sch.parse_file(str(huge))
    bom = tmp_path / "bom.schedule"
    bom.write_bytes("\ufeff0 walk\r\n5 stand\r\n".encode("utf-8"))
    assert [ln.action for ln in sch.parse_file(str(bom)).lines] == ["walk", "stand"]


def test_fuzz_seeded_mutations_never_crash():
    """Seeded random mutations of a valid schedule: every outcome is a parse or a ScheduleError
    with a file:line:column prefix, never another exception (a bounded run; see README for the
    longer one: REENACT_FUZZ_ITERATIONS)."""
    import os

    rng = random.Random(7)
    alphabet = list(" \t\n#=\"0123456789.-+eE") + list("walkblendrepeatmirrorhold") + ["\r", "\x00", "é"]
    iterations = int(os.environ.get("REENACT_FUZZ_ITERATIONS", "3000"))
    ok = errors = 0
    for _ in range(iterations):
        chars = list(FIG10)
        for _ in range(rng.randint(1, 8)):
            op = rng.random()
            pos = rng.randrange(len(chars) + 1)
            if op < 0.4 and chars:
                del chars[min(pos, len(chars) - 1)]
            elif op < 0.8:
                chars.insert(pos, rng.choice(alphabet))
            elif chars:
                chars[min(pos, len(chars) - 1)] = rng.choice(alphabet)
        try:
            s = sch.parse_text("".join(chars), "f")
            assert all(b.start > a.start for a, b in zip(s.lines, s.lines[1:]))
            assert all(ln.speed > 0 and ln.repeat >= 1 and ln.blend >= 0 for ln in s.lines)
            ok += 1
        except sch.ScheduleError as exc:
            assert str(exc).startswith("f:") and "\n" not in str(exc)
            errors += 1
    assert ok > 0 and errors > 0
