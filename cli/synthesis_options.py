"""The synthesis options ``synthesize`` and ``batch`` share (one set of names, defaults and
checks)."""

from __future__ import annotations

import argparse

from musclemotion.core.errors import DataMismatchError
from musclemotion.core.synthesis_names import CRITERIA, DEFAULT_CRITERION


def add_synthesis_options(parser: argparse.ArgumentParser, criterion_flag: str) -> None:
    """The criterion (under ``criterion_flag``), harmonics, samples, iterations and
    ``--no-stabilise``."""
    parser.add_argument(criterion_flag, choices=CRITERIA, default=DEFAULT_CRITERION,
                        help=f"what the synthesised motion minimises (default {DEFAULT_CRITERION})")
    parser.add_argument("--harmonics", type=int, default=3, metavar="M",
                        help="Fourier harmonics of every trajectory (default 3)")
    parser.add_argument("--samples", type=int, default=21,
                        help="time samples of the optimisation (default 21)")
    parser.add_argument("--max-iterations", type=int, default=60,
                        help="BFGS iterations of the criterion stage (default 60)")
    parser.add_argument("--no-stabilise", action="store_true",
                        help="skip the stabilisation of the postures and the motion")


def check_synthesis_options(args: argparse.Namespace) -> None:
    """Refuse harmonics below 0, fewer than 5 samples or no iterations, in one line."""
    if args.harmonics < 0 or args.samples < 5 or args.max_iterations < 1:
        raise DataMismatchError("--harmonics must be 0 or more, --samples at least 5 and "
                                "--max-iterations at least 1")
