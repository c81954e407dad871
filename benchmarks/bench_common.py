"""What the benchmarks share: the reference folder, reading a trial, best-of timing, and
running OpenSim's tools quietly on a temporary copy of a trial (benchmarks only)."""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from musclemotion.io.coordinates import read_coordinates
from musclemotion.io.external_loads import read_external_loads
from musclemotion.io.osim_model import read_osim

REPO = Path(__file__).resolve().parent.parent
REFERENCE = Path(os.environ.get("MUSCLEMOTION_REFERENCE", REPO.parent / "shared" / "reference"))
IK_RESULT = Path("ResultsIK") / "subject01_walk1_ik.mot"
"""Where the trials' setups look for the IK result (OpenSim's own, ``opensim_4.6/ik.mot``)."""


def trial_parser(doc: str, repeat: int,
                 trials=("gait2392_walk", "gait2354_walk")) -> argparse.ArgumentParser:
    """The command line the reference-trial benchmarks share: trial folders under
    :data:`REFERENCE` and ``--repeat`` (runs of ours, best kept); ``doc``'s first line
    describes it."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("trials", nargs="*", default=list(trials))
    parser.add_argument("--repeat", type=int, default=repeat, help="runs of ours (best kept)")
    return parser


def reference_missing() -> bool:
    """True, after saying so on stderr, where :data:`REFERENCE` is not there."""
    if REFERENCE.is_dir():
        return False
    print(f"reference data not found at {REFERENCE} (set MUSCLEMOTION_REFERENCE)",
          file=sys.stderr)
    return True


def read_trial(folder: Path):
    """A reference trial's subject model, OpenSim 4.6's IK result on it
    (:class:`~musclemotion.io.coordinates.CoordinatesFile`: times (F,) s, q (F, n) rad / m)
    and its ground reactions (ExternalLoad tuple)."""
    model = read_osim(folder / "subject01_simbody.osim")
    ik = read_coordinates(model, folder / "opensim_4.6" / "ik.mot")
    return model, ik, read_external_loads(folder / "subject01_walk1_grf.xml")


def best_of(fn: Callable, repeat: int):
    """Run ``fn`` ``repeat`` times; (the shortest wall time in s, the last result)."""
    best, result = float("inf"), None
    for _ in range(max(1, repeat)):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def opensim_or_none():
    """The ``opensim`` package with its logger set to errors, or None where it is not
    installed (the benchmarks then time ours alone)."""
    try:
        import opensim
    except ImportError:
        return None
    opensim.Logger.setLevelString("error")
    return opensim


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Point file descriptor 1 at /dev/null: OpenSim prints model summaries and per-frame
    reports there, even with its logger set to errors."""
    sys.stdout.flush()
    saved, null = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


@contextlib.contextmanager
def quiet_in(folder: Path) -> Iterator[None]:
    """:func:`quiet`, in ``folder`` as the working directory (OpenSim's tools open files
    relative to it)."""
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        with quiet():
            yield
    finally:
        os.chdir(cwd)


@contextlib.contextmanager
def trial_copy(folder: Path, names: Iterable[str], prefix: str, *,
               ik_result: bool = True) -> Iterator[Path]:
    """A temporary folder with copies of ``folder``'s files ``names``, an empty
    ``ResultsIK`` and, with ``ik_result``, OpenSim's IK result in it as the setups name it;
    removed afterwards."""
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        tmp = Path(tmp)
        for name in names:
            shutil.copy(folder / name, tmp / name)
        (tmp / "ResultsIK").mkdir()
        if ik_result:
            shutil.copy(folder / "opensim_4.6" / "ik.mot", tmp / IK_RESULT)
        yield tmp


def opensim_poses(om, state, coordinates, q) -> Iterator[None]:
    """Pose an OpenSim model (``om``, its ``state``) frame by frame: each frame's values
    of ``q`` (F, n; rad / m) set on ``coordinates`` (OpenSim's, in the columns' order)
    and positions realised; yields after each frame."""
    for frame in q:
        for coordinate, value in zip(coordinates, frame, strict=True):
            coordinate.setValue(state, float(value), False)
        om.realizePosition(state)
        yield


def run_tool(folder: Path, make_tool: Callable):
    """Build an OpenSim tool with ``make_tool()`` and run it quietly in ``folder``; returns
    (wall time in s, model loading included, the tool)."""
    with quiet_in(folder):
        start = time.perf_counter()
        tool = make_tool()
        tool.run()
        return time.perf_counter() - start, tool
