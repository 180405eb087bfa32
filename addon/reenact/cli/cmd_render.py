"""`./reenact render` (filled in by its area)."""
from .common import ReenactError


def add_parser(sub):
    return sub.add_parser("render", help="(render: not built yet)", description="Not built yet.")


def run(args):
    raise ReenactError("'render' is not built yet")
