"""`./reenact build`: configure and build the native core (what every other command does first)."""
from cli.common import ensure_built, log


def add_parser(sub):
    return sub.add_parser("build", help="build the native core (incremental)",
                          description="Configure (once) and build the native core and its tests.")


def run(args):
    ensure_built()
    log("reenact: build up to date")
    return 0
