"""``tourpref bench``: solver benchmarks (placeholder until the planner benchmarks land)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="solver benchmarks")
    p.set_defaults(func=lambda args: 0)
