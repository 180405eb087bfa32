"""`./reenact track` (filled in by its area)."""
from .common import ReenactError


def add_parser(sub):
    return sub.add_parser("track", help="(track: not built yet)", description="Not built yet.")


def run(args):
    raise ReenactError("'track' is not built yet")
