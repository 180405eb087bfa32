#!/usr/bin/env python3
"""Motion-modification measures before/after (issue 8); same as `./reenact bench modify`.
Run with the system Python: /usr/bin/python3 bench/modify_measures.py [--speed-gain 1.1]"""
import argparse
import os
import sys

_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [os.path.join(_root, "addon"), _root]

from bench import bench_modify  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__)
bench_modify.add_arguments(parser)
sys.exit(bench_modify.run(parser.parse_args()))
