"""Arguments of `./reenact bench footage` (the work is in run.py)."""


def add_arguments(p):
    p.add_argument("--clip", help="only these clips of bench/footage/clips.toml (comma-separated names)")
    p.add_argument("--json", required=True, metavar="OUT", help="write the results here")


def run(args):
    from . import run as R
    R.run(args)  # the figures are in the JSON; the exit status is 0
    return 0
