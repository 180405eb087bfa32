"""`./reenact SUBCOMMAND ...` dispatch. Each subcommand lives in cmd_<name>.py with
`add_parser(subparsers)` and `run(args) -> int`."""
import argparse
import importlib
import os
import sys
import traceback

from cli.common import ReenactError

SUBCOMMANDS = ("demo", "test", "install_addon", "package", "build", "detect", "track", "compose", "render", "bench")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line (like every other reenact error)."""

    def error(self, message):
        self.exit(2, f"reenact: error: {message} (see '{self.prog} --help')\n")


def build_parser():
    parser = _Parser(
        prog="reenact",
        description="Capture an actor's performance from a film clip and re-enact it in Blender.")
    parser.add_argument("--debug", action="store_true",
                        help="show tracebacks and Blender's own output on failure")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in SUBCOMMANDS:
        module = importlib.import_module(f".cmd_{name}", __package__)
        p = module.add_parser(sub)
        p.set_defaults(func=module.run)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.debug:
        os.environ["REENACT_DEBUG"] = "1"
    try:
        return int(args.func(args) or 0)
    except ReenactError as exc:
        print(f"reenact: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("reenact: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the last line of defence for the CLI
        if args.debug:
            traceback.print_exc()
        print(f"reenact: internal error: {type(exc).__name__}: {exc} (rerun with --debug for details)",
              file=sys.stderr)
        return 1
