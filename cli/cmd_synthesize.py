"""``musclemotion synthesize``: the optimal motion between two frames of a capture.

Reads a capture -- markers (.c3d, or .trc with its ground reactions) fitted to the model by
the analysis pipeline's inverse kinematics around the two frames, or a coordinates file
(.mot/.sto, e.g. an IK result) -- takes the postures, velocities and (optionally)
accelerations at the two chosen times and the contact events between them (``--events``,
else the capture's own events, else its force plates or external loads), synthesises the
motion that minimises the chosen criterion while keeping the ZMP in the support area
(:func:`musclemotion.core.synthesis.synthesize`), and writes into ``--out``:

- ``synthesized.mot``: every coordinate of the model at the capture's frames between the
  two times (OpenSim's layout, rotational coordinates in degrees, the capture's clock);
- ``inverse_dynamics.sto``, ``muscle_forces.sto``, ``activations.sto``, ``zmp.sto``: the
  synthesised motion analysed like a capture (the columns of ``musclemotion analyze``);
- ``summary.json``: criterion value, iterations, seconds, boundary adjustment applied,
  ``zmp_inside_fraction``, the stability integral S before and after stabilisation, the
  boundary errors, the support phases.

The reading is :func:`musclemotion.io.synthesis_inputs.load_synthesis_inputs`, the writing
:func:`musclemotion.io.synthesis_results.write_synthesis`; this module is their options.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .synthesis_options import add_synthesis_options, check_synthesis_options


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("capture", type=Path,
                        help="markers (.c3d or .trc) or coordinates (.mot/.sto, an IK result)")
    parser.add_argument("--from", dest="t_from", type=float, required=True, metavar="S",
                        help="time of the first posture on the capture's clock, s")
    parser.add_argument("--to", dest="t_to", type=float, required=True, metavar="S",
                        help="time of the last posture, s")
    parser.add_argument("--model", default="default",
                        help="an .osim or .json model, or 'default' / 'child' (default: default)")
    parser.add_argument("--grf", type=Path, help="ground reactions (.mot) for a TRC capture")
    parser.add_argument("--external-loads", type=Path,
                        help="OpenSim ExternalLoads .xml: which GRF columns act on which body")
    add_synthesis_options(parser, "--criterion")
    parser.add_argument("--events", nargs="*", default=None, metavar="FOOT:KIND@S",
                        help="contact events on the capture's clock, e.g. right:off@1.20 "
                        "left:strike@1.55 (default: the capture's events, force plates or "
                        "external loads)")
    parser.add_argument("--accelerations", choices=("free", "capture", "zero"),
                        default="free",
                        help="boundary accelerations left to the optimiser (default: the "
                        "paper's trajectories meet positions and velocities), held at the "
                        "capture's, or zero (postures at rest)")
    parser.add_argument("--initial", choices=("auto", "quintic", "motion"), default="auto",
                        help="start the optimiser from the quintics, from the captured "
                        "motion between the frames, or from the better of the two by the "
                        "criterion (default auto)")
    parser.add_argument("--bfgs-only", action="store_true",
                        help="minimise the criterion by BFGS alone, as the paper (default: "
                        "Levenberg-Marquardt first where the criterion is a sum of squares, "
                        "BFGS finishing)")
    parser.add_argument("--floor-limits", action=argparse.BooleanOptionalAction,
                        default=True,
                        help="under the muscle criteria, let the muscles choose how two feet "
                        "down share the ground reaction within the floor's limits, every sole "
                        "point pushing, none pulling, a leaving foot unloading before its "
                        "foot-off (the default); --no-floor-limits: the paper's fractions "
                        "plus an internal wrench between the feet")
    parser.add_argument("--out", type=Path, default=Path("synthesis"),
                        help="output folder (default ./synthesis)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from musclemotion.core.synthesis import SynthesisSettings, synthesize
    from musclemotion.core.synthesis.boundary import acceleration_choice
    from musclemotion.io.synthesis_inputs import load_synthesis_inputs
    from musclemotion.io.synthesis_results import write_synthesis

    from .terminal import ProgressBar, cancel_on_interrupt

    check_synthesis_options(args)
    states, held = acceleration_choice(args.accelerations)
    inputs = load_synthesis_inputs(args.capture, args.t_from, args.t_to, model=args.model,
                                   grf=args.grf, external_loads=args.external_loads,
                                   events=args.events,
                                   accelerations=states)
    for warning in inputs.warnings:
        print(f"synthesize: note: {warning}", file=sys.stderr)
    settings = SynthesisSettings(criterion=args.criterion, harmonics=args.harmonics,
                                 samples=args.samples, stabilise=not args.no_stabilise,
                                 max_iterations=args.max_iterations, initial=args.initial,
                                 boundary_accelerations=held,
                                 levenberg_marquardt=not args.bfgs_only,
                                 floor_limits=args.floor_limits)
    bar = ProgressBar("synthesize") if not args.quiet else None
    with cancel_on_interrupt() as cancel:
        try:
            result = synthesize(inputs.model, inputs.boundary, settings,
                                reference=inputs.reference, output_times=inputs.frames,
                                progress=bar or _silent, cancel=cancel)
        finally:
            if bar is not None:
                bar.close()
    written = write_synthesis(result, args.out, inputs.clock,
                              {"inputs": _inputs(args), "read_seconds": inputs.read_seconds})
    summary = result.summary()
    start, end = inputs.boundary.start.time, inputs.boundary.end.time
    print(f"synthesize: {args.criterion}, {len(inputs.frames)} frames "
          f"({start + inputs.clock:.3f} to {end + inputs.clock:.3f} s), "
          f"{summary['iterations']} iterations, {result.seconds:.1f} s, ZMP inside at "
          f"{100 * summary['zmp_inside_fraction']:.0f} % of frames; wrote {len(written)} files "
          f"to {args.out}")
    for warning in summary["warnings"]:
        print(f"synthesize: warning: {warning}", file=sys.stderr)
    return 0


def _silent(done, total, stage) -> None:
    pass


def _inputs(args) -> dict:
    return {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()
            if k != "quiet"}
