"""`./reenact bench` (filled in by its area)."""
from .common import ReenactError


def add_parser(sub):
    return sub.add_parser("bench", help="(bench: not built yet)", description="Not built yet.")


def run(args):
    raise ReenactError("'bench' is not built yet")
