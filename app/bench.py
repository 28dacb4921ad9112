"""``tourpref bench-app``: latency from answer to next pair, and the question page's weight (placeholder)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench-app", help="web app latency and page weight")
    p.set_defaults(func=lambda args: 0)
