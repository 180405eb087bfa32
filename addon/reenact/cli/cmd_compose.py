"""`./reenact compose` (filled in by its area)."""
from .common import ReenactError


def add_parser(sub):
    return sub.add_parser("compose", help="(compose: not built yet)", description="Not built yet.")


def run(args):
    raise ReenactError("'compose' is not built yet")
