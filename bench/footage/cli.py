"""Arguments of `./reenact bench footage` (the work is in run.py)."""


def add_arguments(p):
    p.add_argument("--clip", help="only these clips of bench/footage/clips.toml (comma-separated names)")
    p.add_argument("--json", required=True, metavar="OUT", help="write the results here")


def run(args):
    from . import run as R
    return R.run(args)
