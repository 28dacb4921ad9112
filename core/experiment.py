"""``tourpref experiment``: the paper's experiments (placeholder until the learning issue lands)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("experiment", help="reproduce the paper's experiments")
    p.set_defaults(func=lambda args: 0)
