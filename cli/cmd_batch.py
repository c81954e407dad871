"""``musclemotion batch``: analyse every trial of a study, in parallel.

    musclemotion batch STUDY --out DIR [--workers N | --scheduler ADDRESS]
        [--model MODEL] [--lowpass HZ] [--criterion C] [--exponent N] [--no-muscles]
        [--force] [--synthesize FROM:TO ...] [--synthesis-criterion C] [--harmonics M]
        [--samples N] [--max-iterations N] [--no-stabilise] [--quiet]

STUDY is a study table (.csv) or a folder with one subfolder per trial (see
:mod:`musclemotion.io.study`). Each trial's results go to ``DIR/<trial>/``; the study's
table is ``DIR/study_summary.csv``. With ``--synthesize`` (or a table's ``synthesize_from``
and ``synthesize_to`` columns) each trial also synthesises the motions between those
times into ``DIR/<trial>/synthesis_<from>_<to>/``; a re-run does only what is not done
(an unchanged trial is not analysed again, only its new, changed or failed pairs run).
Exit status 0 when every trial (and synthesis) ran or was unchanged, 1 when some failed,
130 when cancelled (the table then lists what ran).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from musclemotion.core.errors import InputFileError, MuscleMotionError

from .synthesis_options import add_synthesis_options, check_synthesis_options

SUMMARY_FILE = "study_summary.csv"

EPILOG = """\
study table columns (CSV, header row; only 'capture' is required):
  trial, capture, static, model, grf, external_loads, ik_setup, scale_setup, actuators,
  settings -- paths relative to the table; settings as 'start=0.5; end=2; muscles=no';
  synthesize_from, synthesize_to -- times in s, several separated by ';' (pairs in order);
  synthesis_criterion (or criterion), synthesis_harmonics (or harmonics) -- of that row
study folder: one subfolder per trial with its capture (.c3d/.trc; a second one named
  *static*/*calib* is the static trial), GRF .mot, ExternalLoads/IK/Scale/ForceSet .xml,
  model (.osim/.mmodel.json) and optionally settings.txt (one key=value a line)
settings keys: start, end (s), lowpass (Hz, 0 for none), criterion (pcsa|activation),
  exponent, muscles (yes|no), max_gap (frames)
a re-run skips the trials whose inputs and settings are unchanged and their syntheses
  done; a new or failed pair runs alone, from the saved analysis (--force runs all)
syntheses land in <trial>/synthesis_<from>_<to>/ (the files of 'musclemotion synthesize')
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = EPILOG
    parser.add_argument("study", type=Path, help="study table (.csv) or study folder")
    parser.add_argument("--out", type=Path, required=True, help="output folder of the study")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int,
                       help="local worker processes (default: one per core; 1 runs here)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing Dask distributed scheduler, e.g. "
                       "tcp://HOST:8786 (needs the 'batch' extra)")
    parser.add_argument("--model", default="default",
                        help="model of the trials that name none: .osim, .mmodel.json, "
                        "'default' or 'child' (default: default)")
    parser.add_argument("--lowpass", type=float, default=6.0,
                        help="low-pass cut-off of the coordinates, Hz (default 6; 0 for none)")
    parser.add_argument("--criterion", choices=("pcsa", "activation"), default="pcsa",
                        help="muscle force criterion (default pcsa)")
    parser.add_argument("--exponent", type=float, default=2.0, help="n of the criterion")
    parser.add_argument("--no-muscles", action="store_true", help="skip muscle forces")
    parser.add_argument("--force", action="store_true",
                        help="re-run trials whose inputs and settings are unchanged")
    parser.add_argument("--synthesize", action="append", metavar="FROM:TO", default=[],
                        help="also synthesise the motion between these capture times, s, "
                        "for every trial whose row names no pairs (repeatable)")
    add_synthesis_options(parser, "--synthesis-criterion")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from musclemotion.io.batch import write_study_summary
    from musclemotion.io.batch_parallel import run_study
    from musclemotion.io.study import SynthesisRequest, TrialSettings, parse_pair, read_study

    from .terminal import ProgressBar, cancel_on_interrupt

    t0 = time.perf_counter()
    _check(args)
    defaults = TrialSettings(
        lowpass_hz=args.lowpass if args.lowpass and args.lowpass > 0 else None,
        criterion=args.criterion, exponent=args.exponent, muscles=not args.no_muscles)
    synthesis = SynthesisRequest(
        pairs=tuple(parse_pair(text) for text in args.synthesize),
        criterion=args.synthesis_criterion, harmonics=args.harmonics, samples=args.samples,
        max_iterations=args.max_iterations, stabilise=not args.no_stabilise)
    trials = read_study(args.study, defaults, model=args.model, exclude=args.out,
                        synthesis=synthesis)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputFileError(f"cannot make the output folder ({exc.strerror})",
                             path=args.out, hint="Choose another --out.") from None
    bar = None if args.quiet else ProgressBar("batch")
    with cancel_on_interrupt() as cancel:
        try:
            outcome = run_study(trials, args.out, workers=args.workers,
                                scheduler=args.scheduler, force=args.force, progress=bar,
                                cancel=cancel)
        except KeyboardInterrupt:
            outcome = None
        finally:
            if bar is not None:
                bar.close()
    if outcome is None:
        print("batch: interrupted; the trials that finished keep their results, the study "
              "table was not written", file=sys.stderr)
        return 130
    try:
        table = write_study_summary(outcome.rows, args.out / SUMMARY_FILE)
    except OSError as exc:
        raise InputFileError(f"cannot write the study table ({exc.strerror})",
                             path=args.out / SUMMARY_FILE) from None
    counts = {s: sum(r["status"] == s for r in outcome.rows)
              for s in ("ok", "unchanged", "failed", "cancelled")}
    failed_syntheses = 0
    for row in outcome.rows:
        if row["status"] == "failed":
            print(f"batch: {row['trial']}: failed: {row['message']}", file=sys.stderr)
        n = str(row.get("synthesis_status") or "").split(";").count("failed")
        if n:
            failed_syntheses += n
            print(f"batch: {row['trial']}: {n} synthesis(es) failed: "
                  f"{row['synthesis_message']}", file=sys.stderr)
    shown = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
    if failed_syntheses:
        shown += f"; {failed_syntheses} synthesis(es) failed"
    print(f"batch: {len(trials)} trial(s) on {outcome.backend}: {shown}; "
          f"{time.perf_counter() - t0:.1f} s; table {table}")
    if outcome.cancelled:
        return 130
    return 1 if counts["failed"] or failed_syntheses else 0


def _check(args: argparse.Namespace) -> None:
    if args.workers is not None and args.workers < 1:
        raise MuscleMotionError(f"--workers {args.workers} is not a positive number",
                                item="--workers")
    check_synthesis_options(args)
