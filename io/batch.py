"""One trial of a batch: its inputs, its content hash, its run, its row of the study table.

:func:`run_trial` is what a worker process (or a Dask worker) runs: it reads the trial's
own files, analyses it as ``musclemotion analyze`` would, writes the results into the
trial's folder and returns a plain ``dict`` row (:data:`SUMMARY_COLUMNS`). It never
raises for a problem of the trial: the row carries status ``failed`` and the message.

A trial's folder holds, besides the results of :func:`~.results.write_analysis`,
``batch.json`` (:mod:`.batch_record`): the content hash of its analysis and each
synthesis, and their rows. A later run does only what is not done:

- an analysis whose hash is the same is not run again (status ``unchanged``). The hash
  covers the bytes of every input file (capture, static trial, GRF, ExternalLoads, setups,
  model file, or the built-in model's name), the trial's settings and musclemotion's
  version; not file names or dates, so a copied or touched file is still unchanged;
- each synthesis pair (:class:`~.study.SynthesisRequest`) has its own hash (the trial's,
  the two times and the synthesis settings). A pair done with the same hash is kept; a
  new, changed or failed one runs, from the trial's motion saved by its analysis
  (:mod:`.synthesis_source`, ``synthesis_source/``), so that neither the capture is read
  nor the analysis run again.

A pair synthesises the motion as ``musclemotion synthesize`` would, into
``synthesis_<from>_<to>/`` of the trial's folder (:func:`~.synthesis_results.write_synthesis`).
A failed synthesis keeps the analysis: the row's ``synthesis_*`` columns and that folder's
``error.txt`` say why, and the next run tries that pair again. With several pairs the
``synthesis_*`` cells hold one value per pair, separated by ``;``.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import tempfile
import time
import traceback
from dataclasses import asdict, replace
from pathlib import Path

from musclemotion.core.errors import Cancelled, InputFileError, MuscleMotionError

from .atomic import atomic_open
from .batch_record import (
    HASH_FILE,
    HASH_FORMAT,
    done_outcome,
    new_record,
    pair_hash,
    read_record,
    record_pair,
    write_record,
)
from .study import Trial, folder_name, synthesis_folder

ERROR_FILE = "error.txt"
#: The sagittal moments whose peaks the study table shows, as OpenSim's ID names them.
PEAK_MOMENTS = tuple(f"{joint}_{side}_moment" for joint in
                     ("hip_flexion", "knee_angle", "ankle_angle") for side in "rl")
SUMMARY_COLUMNS = (
    "trial", "status", "message", "frames", "marker_rms_mean_m", "marker_rms_max_m",
    "marker_max_error_m", "residual_force_rms_n", "residual_moment_rms_nm",
    "residual_moment_about_pelvis_rms_nm",
    *(f"peak_{name}_nm" for name in PEAK_MOMENTS),
    "run_time_s", "model", "ground_reactions", "output",
    "synthesis", "synthesis_status", "synthesis_message", "synthesis_criterion",
    "synthesis_criterion_value", "synthesis_seconds", "synthesis_zmp_inside_fraction",
)
#: Where the ``synthesis_*`` cells of a trial with several pairs separate the pairs' values.
PAIR_SEPARATOR = ";"
STATUSES = ("ok", "unchanged", "failed", "cancelled")
_CHUNK = 1 << 20


def _package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("musclemotion")
    except PackageNotFoundError:
        return "0+unknown"


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes.

    Raises
    ------
    InputFileError
        Missing or unreadable file.
    """
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as handle:
            while chunk := handle.read(_CHUNK):
                digest.update(chunk)
    except FileNotFoundError:
        raise InputFileError("file not found", path=path, hint="Check the study.") from None
    except IsADirectoryError:
        raise InputFileError("is a folder, not a file", path=path) from None
    except OSError as exc:
        raise InputFileError(f"cannot be read ({exc.strerror})", path=path) from None
    return digest.hexdigest()


def trial_hash(trial: Trial) -> str:
    """The content hash of a trial's analysis: its inputs and settings (hex SHA-256). Its
    syntheses have their own (:func:`~.batch_record.pair_hash`), so that adding, changing
    or retrying a pair leaves the analysis done."""
    inputs = {role: file_digest(path) for role, path in sorted(trial.inputs().items())}
    described = {
        "format": HASH_FORMAT,
        "musclemotion": _package_version(),
        "inputs": inputs,
        "model": None if "model" in inputs else trial.model,
        "settings": asdict(trial.settings),
    }
    text = json.dumps(described, sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def empty_row(trial: Trial, status: str, message: str = "", output: str = "") -> dict:
    """A row of the study table with only the trial, status and message filled."""
    row = dict.fromkeys(SUMMARY_COLUMNS)
    row.update(trial=trial.name, status=status, message=message, output=output)
    return row


def run_trial(trial: Trial, out_root: str | Path, force: bool = False,
              cancel=None) -> dict:
    """Analyse one trial into ``out_root/<trial folder>`` and synthesise its pairs; only
    what is not done (see the module docstring) unless ``force``.

    Parameters
    ----------
    trial : Trial
    out_root : str or Path
        The study's output folder.
    force : bool
        Run the analysis and every pair even if they are done.
    cancel : CancelToken, optional
        For a run in the calling process; a cancelled trial gets status ``cancelled``.

    Returns
    -------
    dict
        The trial's row: every key of :data:`SUMMARY_COLUMNS`.
    """
    t0 = time.perf_counter()
    out_root = Path(out_root)
    folder = out_root / folder_name(trial.name)
    output = folder.name
    if trial.problem:
        return _failed(trial, folder, trial.problem, t0)
    try:
        digest = trial_hash(trial)
        record = None if force else read_record(folder, digest)
        if record is not None:
            return _complete(trial, folder, digest, record, t0, cancel)
        row = _analyse(trial, out_root, folder, digest, t0, cancel)
    except Cancelled:
        return empty_row(trial, "cancelled", "cancelled before it finished; nothing written",
                         output)
    except MuscleMotionError as error:
        return _failed(trial, folder, str(error), t0)
    except MemoryError:
        return _failed(trial, folder, "out of memory; try a shorter start/end range", t0)
    except Exception as error:  # noqa: BLE001 - one trial's bug must not stop the study
        message = f"internal error {type(error).__name__}: {error}"
        return _failed(trial, folder, message, t0, traceback.format_exc())
    return row


def load_inputs(trial: Trial):
    """Read a trial's files (:func:`~.trial_inputs.load_trial_inputs`).

    Returns
    -------
    TrialInputs
    """
    from .trial_inputs import load_trial_inputs

    if trial.capture is None:
        raise InputFileError("the trial names no capture", item=trial.name)
    files = {role: path for role, path in trial.inputs().items() if role != "model"}
    return load_trial_inputs(files.pop("capture"), model=trial.model, **files,
                             **asdict(trial.settings))


def _analyse(trial: Trial, out_root: Path, folder: Path, digest: str, t0: float,
             cancel) -> dict:
    """The whole trial: read, analyse, save the motion for syntheses, synthesise every
    pair; all into a new folder that replaces ``folder`` when complete."""
    from musclemotion.core.pipeline import analyze

    from .results import summary, write_analysis
    from .synthesis_inputs import analysis_source
    from .trial_inputs import scaling_summary

    loaded = load_inputs(trial)
    capture = loaded.capture
    result = analyze(loaded.model, capture, loaded.settings, cancel=cancel)
    out_root.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=out_root))
    try:
        inputs = {role: str(path) for role, path in trial.inputs().items()}
        write_analysis(result, scratch, start_time_s=capture.start_time_s,
                       extra_summary={"inputs": {**inputs, "model": trial.model},
                                      "settings": asdict(trial.settings),
                                      "read_seconds": loaded.read_seconds,
                                      "scaling": scaling_summary(loaded.scaling),
                                      "trial": trial.name, "input_hash": digest})
        source = analysis_source(result, capture)
        _save_source(source, scratch)
        row = _result_row(trial, result, summary(result, capture.start_time_s), folder.name)
        record = new_record(digest, row)
        outcomes = []
        for pair in trial.synthesis.pairs:
            pair_digest = pair_hash(digest, trial.synthesis, pair)
            outcome = _synthesise(trial, source, pair, scratch, pair_digest, cancel)
            record_pair(record, pair, pair_digest, outcome)
            outcomes.append(outcome)
        row["run_time_s"] = time.perf_counter() - t0
        record["row"] = row
        write_record(scratch, record)
        _replace_folder(scratch, folder)
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        raise
    return {**row, **_synthesis_cells(trial, outcomes)} if outcomes else row


def _complete(trial: Trial, folder: Path, digest: str, record: dict, t0: float,
              cancel) -> dict:
    """A trial whose analysis is done and current: keep it, run only the pairs not done
    (new, changed or failed), drop the folders of pairs no longer asked for."""
    request = trial.synthesis
    wanted = {synthesis_folder(*pair) for pair in request.pairs}
    dropped = [name for name in record["syntheses"] if name not in wanted]
    for name in dropped:
        shutil.rmtree(folder / name, ignore_errors=True)
        del record["syntheses"][name]
    digests = [pair_hash(digest, request, pair) for pair in request.pairs]
    kept = [done_outcome(record, folder, pair, d)
            for pair, d in zip(request.pairs, digests, strict=True)]
    row = {**dict.fromkeys(SUMMARY_COLUMNS), **{k: v for k, v in record["row"].items()
                                                if k in SUMMARY_COLUMNS}}
    row.update(status="unchanged",
               message=f"inputs and settings unchanged since {record.get('finished', '?')}")
    todo = [i for i, outcome in enumerate(kept) if outcome is None]
    if not todo:
        if dropped:
            write_record(folder, record)
        return {**row, **_synthesis_cells(trial, kept)} if kept else row
    source, origin = _trial_source(trial, folder, cancel)
    try:
        for i in todo:
            pair = request.pairs[i]
            kept[i] = _synthesise(trial, source, pair, folder, digests[i], cancel)
            record_pair(record, pair, digests[i], kept[i])
            write_record(folder, record)  # each pair as it is done: a cancel keeps it
    except Cancelled:
        return empty_row(trial, "cancelled", "cancelled during its syntheses; the analysis "
                         "and the syntheses that finished are kept", folder.name)
    again = ", ".join(f"{a:g}:{b:g}" for a, b in (request.pairs[i] for i in todo))
    row["message"] = (f"analysis unchanged since {record.get('finished', '?')}; "
                      f"synthesised {again} {origin}")
    row["run_time_s"] = time.perf_counter() - t0
    return {**row, **_synthesis_cells(trial, kept)}


def _save_source(source, folder: Path) -> None:
    """Save the trial's motion for later syntheses, where the model file can hold its model
    (else a later pair analyses the trial again, :func:`_trial_source`)."""
    from .synthesis_source import write_synthesis_source

    with contextlib.suppress(ValueError, OSError):
        write_synthesis_source(source, folder)


def _trial_source(trial: Trial, folder: Path, cancel):
    """The trial's motion for its syntheses, and where it came from (for the message).

    Read back from ``synthesis_source/`` (saved by the trial's analysis), the usual case.
    Only where nothing saved can be used (no such folder, another format, a model the
    model file cannot hold) is the trial read and analysed again, without muscle forces
    (the syntheses need none of the capture's) and without rewriting its result files (the
    hash says they are of these inputs and settings); the motion is then saved for next
    time.
    """
    from .synthesis_source import read_synthesis_source

    try:
        return read_synthesis_source(folder), "from the saved analysis"
    except InputFileError as error:
        why = str(error)
    from musclemotion.core.pipeline import analyze

    from .synthesis_inputs import analysis_source

    loaded = load_inputs(trial)
    result = analyze(loaded.model, loaded.capture, replace(loaded.settings, muscles=False),
                     cancel=cancel)
    source = analysis_source(result, loaded.capture)
    _save_source(source, folder)
    return source, f"after analysing again (no saved analysis to use: {why})"


def _synthesise(trial: Trial, source, pair: tuple[float, float], trial_folder: Path,
                digest: str, cancel) -> dict:
    """Synthesise the motion between the two times of ``pair`` from the trial's motion
    ``source`` (:class:`~.synthesis_inputs.MotionSource`) into a new folder that replaces
    its folder inside ``trial_folder``; its outcome (status, message, criterion value,
    seconds, ZMP inside fraction). Raises only :class:`Cancelled`."""
    from musclemotion.core.synthesis import SynthesisSettings, synthesize

    from .synthesis_inputs import synthesis_inputs_from_source
    from .synthesis_results import write_synthesis

    request = trial.synthesis
    name = synthesis_folder(*pair)
    scratch = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=trial_folder))
    details = None
    try:
        try:
            inputs = synthesis_inputs_from_source(source, pair[0], pair[1])
            settings = SynthesisSettings(criterion=request.criterion,
                                         harmonics=request.harmonics,
                                         samples=request.samples, stabilise=request.stabilise,
                                         max_iterations=request.max_iterations)
            result = synthesize(inputs.model, inputs.boundary, settings,
                                reference=inputs.reference, output_times=inputs.frames,
                                cancel=cancel)
            write_synthesis(result, scratch, inputs.clock, {
                "inputs": {"capture": str(trial.capture), "model": trial.model,
                           "from_s": pair[0], "to_s": pair[1]},
                "read_seconds": inputs.read_seconds, "trial": trial.name,
                "input_hash": digest})
            info = result.summary()
            outcome = {"status": "ok", "message": _warnings_text(info["warnings"]),
                       "criterion_value": info["criterion_value"], "seconds": info["seconds"],
                       "zmp_inside_fraction": info["zmp_inside_fraction"]}
        except Cancelled:
            raise
        except MuscleMotionError as error:
            message = str(error)
        except MemoryError:
            message = "out of memory; try fewer samples or harmonics"
        except Exception as error:  # noqa: BLE001 - one synthesis's bug must not stop the trial
            message = f"internal error {type(error).__name__}: {error}"
            details = traceback.format_exc()
        else:
            _replace_folder(scratch, trial_folder / name)
            return outcome
        with contextlib.suppress(OSError):  # the row says why, if not error.txt too
            with atomic_open(scratch / ERROR_FILE) as handle:
                handle.write(f"{trial.name} {pair[0]:g}:{pair[1]:g}: {message}\n")
                if details:
                    handle.write("\n" + details)
            _replace_folder(scratch, trial_folder / name)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)  # nothing left once it is in place
    return {"status": "failed", "message": message}


def _synthesis_cells(trial: Trial, outcomes: list[dict]) -> dict:
    """The ``synthesis_*`` cells of a row: one value per pair (``;`` between pairs)."""
    pairs = trial.synthesis.pairs

    def cell(key: str):
        values = [o.get(key) for o in outcomes]
        if len(values) == 1:
            return values[0]
        return PAIR_SEPARATOR.join(_cell(v) for v in values)

    messages = [f"{a:g}:{b:g}{' failed' if o['status'] == 'failed' else ''}: {o['message']}"
                for (a, b), o in zip(pairs, outcomes, strict=True) if o["message"]]
    return {"synthesis": PAIR_SEPARATOR.join(f"{a:g}:{b:g}" for a, b in pairs),
            "synthesis_status": cell("status"),
            "synthesis_message": " | ".join(messages),
            "synthesis_criterion": trial.synthesis.criterion,
            "synthesis_criterion_value": cell("criterion_value"),
            "synthesis_seconds": cell("seconds"),
            "synthesis_zmp_inside_fraction": cell("zmp_inside_fraction")}


def _replace_folder(new: Path, folder: Path) -> None:
    """Put the freshly written ``new`` folder where ``folder`` is (the old one removed)."""
    os.chmod(new, 0o777 & ~_umask())
    old = None
    if folder.exists():
        old = folder.with_name(f".{folder.name}.old-{os.getpid()}-{time.monotonic_ns()}")
        os.replace(folder, old)
    os.replace(new, folder)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _result_row(trial: Trial, result, info: dict, output: str) -> dict:
    from .results import generalized_force_labels

    labels = generalized_force_labels(result)
    row = empty_row(trial, "ok", _warnings_text(result.warnings), output)
    row.update(
        frames=info["frames"],
        marker_rms_mean_m=info["marker_rms_m"]["mean"],
        marker_rms_max_m=info["marker_rms_m"]["max"],
        marker_max_error_m=info["marker_max_error_m"],
        residual_force_rms_n=info["residual_force_rms_n"],
        residual_moment_rms_nm=info["residual_moment_rms_nm"],
        residual_moment_about_pelvis_rms_nm=info["residual_moment_about_pelvis_rms_nm"],
        model=result.model.name,
        ground_reactions=result.ground.source,
    )
    for name in PEAK_MOMENTS:
        if name in labels:
            column = result.tau[:, labels.index(name)]
            row[f"peak_{name}_nm"] = float(abs(column).max()) if column.size else None
    return row


def _warnings_text(warnings) -> str:
    if not warnings:
        return ""
    first = str(warnings[0])
    if len(first) > 200:
        first = first[:197] + "..."
    more = len(warnings) - 1
    return first + (f" (and {more} more warning(s) in summary.json)" if more else "")


def _failed(trial: Trial, folder: Path, message: str, t0: float,
            details: str | None = None) -> dict:
    """The row of a failed trial; its folder keeps ``error.txt`` and loses ``batch.json``
    (so that the next run tries it again)."""
    with contextlib.suppress(OSError):
        folder.mkdir(parents=True, exist_ok=True)
        (folder / HASH_FILE).unlink(missing_ok=True)
        with atomic_open(folder / ERROR_FILE) as handle:
            handle.write(f"{trial.name}: {message}\n")
            if details:
                handle.write("\n" + details)
    row = empty_row(trial, "failed", message, folder.name)
    row["run_time_s"] = time.perf_counter() - t0
    return row


# ----------------------------------------------------------------------------------
# the study table
# ----------------------------------------------------------------------------------


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def write_study_summary(rows: list[dict], path: str | Path) -> Path:
    """Write the study's table (:data:`SUMMARY_COLUMNS`, SI units) as CSV, atomically."""
    import csv

    path = Path(path)
    with atomic_open(path, newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(SUMMARY_COLUMNS)
        for row in rows:
            writer.writerow([_cell(row.get(column)) for column in SUMMARY_COLUMNS])
    return path


def read_study_summary(path: str | Path) -> list[dict]:
    """The rows of a study table written by :func:`write_study_summary` (strings)."""
    import csv

    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))
