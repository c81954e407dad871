"""One trial of a batch: its inputs, its content hash, its run, its row of the study table.

:func:`run_trial` is what a worker process (or a Dask worker) runs: it reads the trial's
own files, analyses it as ``musclemotion analyze`` would, writes the results into the
trial's folder and returns a plain ``dict`` row (:data:`SUMMARY_COLUMNS`). It never
raises for a problem of the trial: the row carries status ``failed`` and the message.

A trial's folder holds, besides the results of :func:`~.results.write_analysis`,
``batch.json``: the content hash of its inputs and settings and its row. A later run
whose hash is the same skips the trial (status ``unchanged``). The hash covers the bytes
of every input file (capture, static trial, GRF, ExternalLoads, setups, model file, or the
built-in model's name), the trial's settings, its synthesis settings where it has pairs,
and musclemotion's version; not file names or dates, so a copied or touched file is still
unchanged.

A trial with synthesis pairs (:class:`~.study.SynthesisRequest`) then synthesises each
motion as ``musclemotion synthesize`` would, into ``synthesis_<from>_<to>/`` of its folder
(:func:`~.synthesis_results.write_synthesis`). A failed synthesis keeps the analysis: the
row's ``synthesis_*`` columns and that folder's ``error.txt`` say why, and the trial gets
no ``batch.json`` (the next run tries it again). With several pairs the ``synthesis_*``
cells hold one value per pair, separated by ``;``.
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
from dataclasses import asdict
from datetime import UTC, datetime
from pathlib import Path

from musclemotion.core.errors import Cancelled, InputFileError, MuscleMotionError

from .atomic import atomic_open
from .study import Trial, folder_name, synthesis_folder

HASH_FILE = "batch.json"
ERROR_FILE = "error.txt"
HASH_FORMAT = 1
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
    """The content hash of a trial's inputs and settings (hex SHA-256)."""
    inputs = {role: file_digest(path) for role, path in sorted(trial.inputs().items())}
    described = {
        "format": HASH_FORMAT,
        "musclemotion": _package_version(),
        "inputs": inputs,
        "model": None if "model" in inputs else trial.model,
        "settings": asdict(trial.settings),
    }
    if trial.synthesis.pairs:  # absent otherwise: the hashes of analyses only stay the same
        described["synthesis"] = asdict(trial.synthesis)
    text = json.dumps(described, sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def empty_row(trial: Trial, status: str, message: str = "", output: str = "") -> dict:
    """A row of the study table with only the trial, status and message filled."""
    row = dict.fromkeys(SUMMARY_COLUMNS)
    row.update(trial=trial.name, status=status, message=message, output=output)
    return row


def run_trial(trial: Trial, out_root: str | Path, force: bool = False,
              cancel=None) -> dict:
    """Analyse one trial into ``out_root/<trial folder>`` and return its row.

    Parameters
    ----------
    trial : Trial
    out_root : str or Path
        The study's output folder.
    force : bool
        Run even if the inputs and settings are those of the last successful run.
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
        if not force:
            kept = _unchanged_row(folder, digest)
            if kept is not None:
                return kept
        row = _analyse(trial, out_root, folder, digest, cancel)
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
    row["run_time_s"] = time.perf_counter() - t0
    if "failed" not in str(row.get("synthesis_status") or ""):
        _write_hash_file(folder, digest, row)
    return row


def _unchanged_row(folder: Path, digest: str) -> dict | None:
    try:
        stored = json.loads((folder / HASH_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if (not isinstance(stored, dict) or stored.get("hash") != digest
            or not (folder / "summary.json").is_file()):
        return None
    row = dict.fromkeys(SUMMARY_COLUMNS)
    row.update({k: v for k, v in stored.get("row", {}).items() if k in row})
    row["status"] = "unchanged"
    row["message"] = f"inputs and settings unchanged since {stored.get('finished', '?')}"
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


def _analyse(trial: Trial, out_root: Path, folder: Path, digest: str, cancel) -> dict:
    from musclemotion.core.pipeline import analyze

    from .results import summary, write_analysis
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
        outcomes = [_synthesise(trial, loaded, result, pair, scratch, digest, cancel)
                    for pair in trial.synthesis.pairs]
        _replace_folder(scratch, folder)
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        raise
    row = _result_row(trial, result, summary(result, capture.start_time_s), folder.name)
    if outcomes:
        row.update(_synthesis_cells(trial, outcomes))
    return row


def _synthesise(trial: Trial, loaded, analysis, pair: tuple[float, float],
                trial_folder: Path, digest: str, cancel) -> dict:
    """Synthesise the motion between the two times of ``pair`` into its folder inside
    ``trial_folder``, from the trial's ``analysis`` (its kinematics, contacts and floor:
    the capture is not read or fitted again); its outcome (status, message, criterion
    value, seconds, ZMP inside fraction). Raises only :class:`Cancelled`."""
    from musclemotion.core.synthesis import SynthesisSettings, synthesize

    from .synthesis_inputs import synthesis_inputs_from_analysis
    from .synthesis_results import write_synthesis

    request = trial.synthesis
    out = trial_folder / synthesis_folder(*pair)
    details = None
    try:
        inputs = synthesis_inputs_from_analysis(analysis, loaded.capture, pair[0], pair[1])
        settings = SynthesisSettings(criterion=request.criterion, harmonics=request.harmonics,
                                     samples=request.samples, stabilise=request.stabilise,
                                     max_iterations=request.max_iterations)
        result = synthesize(inputs.model, inputs.boundary, settings,
                            reference=inputs.reference, output_times=inputs.frames,
                            cancel=cancel)
        write_synthesis(result, out, inputs.clock, {
            "inputs": {"capture": str(trial.capture), "model": trial.model,
                       "from_s": pair[0], "to_s": pair[1]},
            "read_seconds": inputs.read_seconds, "trial": trial.name, "input_hash": digest})
        info = result.summary()
        return {"status": "ok", "message": _warnings_text(info["warnings"]),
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
    with contextlib.suppress(OSError):
        out.mkdir(parents=True, exist_ok=True)
        with atomic_open(out / ERROR_FILE) as handle:
            handle.write(f"{trial.name} {pair[0]:g}:{pair[1]:g}: {message}\n")
            if details:
                handle.write("\n" + details)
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


def _write_hash_file(folder: Path, digest: str, row: dict) -> None:
    finished = datetime.now(UTC).astimezone().isoformat(timespec="seconds")
    with atomic_open(folder / HASH_FILE) as handle:
        json.dump({"format": HASH_FORMAT, "hash": digest, "finished": finished, "row": row},
                  handle, indent=2, allow_nan=True)
        handle.write("\n")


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
