"""``batch.json``: what a batch has done for one trial, so that the next batch does the rest.

A trial's folder holds it once its analysis succeeded::

    {"format": 2, "hash": <trial_hash>, "finished": <ISO time>, "row": {<analysis cells>},
     "syntheses": {"synthesis_<from>_<to>": {"hash": <pair_hash>, "finished": <ISO time>,
                                             "outcome": {"status": "ok" | "failed", ...}}}}

The analysis is done while ``hash`` is the trial's current :func:`~.batch.trial_hash` and
its ``summary.json`` is there; a pair is done while its entry's ``hash`` is the pair's
current :func:`pair_hash`, its status ``ok`` and its ``summary.json`` there. A failed pair
stays recorded as failed (so that the study table lists it) and runs again next time.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from datetime import UTC, datetime
from pathlib import Path

from .atomic import atomic_open
from .study import SynthesisRequest, synthesis_folder

HASH_FILE = "batch.json"
HASH_FORMAT = 2


def now_text() -> str:
    """The local time now, ISO 8601 to the second."""
    return datetime.now(UTC).astimezone().isoformat(timespec="seconds")


def pair_hash(trial_digest: str, request: SynthesisRequest, pair: tuple[float, float]) -> str:
    """The content hash of one synthesis (hex SHA-256): its trial's analysis hash, the two
    times and the synthesis settings (not the other pairs)."""
    settings = asdict(request)
    del settings["pairs"]
    text = json.dumps({"trial": trial_digest, "pair": [float(pair[0]), float(pair[1])],
                       "settings": settings}, sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def read_record(folder: Path, digest: str) -> dict | None:
    """The trial's record if its analysis is done and current (``hash == digest``, its
    ``summary.json`` present); None otherwise (none, unreadable, another format or hash)."""
    try:
        stored = json.loads((folder / HASH_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if (not isinstance(stored, dict) or stored.get("format") != HASH_FORMAT
            or stored.get("hash") != digest or not isinstance(stored.get("row"), dict)
            or not isinstance(stored.get("syntheses"), dict)
            or not (folder / "summary.json").is_file()):
        return None
    return stored


def new_record(digest: str, row: dict) -> dict:
    """The record of an analysis just done (no syntheses yet)."""
    return {"format": HASH_FORMAT, "hash": digest, "finished": now_text(), "row": row,
            "syntheses": {}}


def record_pair(record: dict, pair: tuple[float, float], digest: str, outcome: dict) -> None:
    """Put one synthesis' outcome (done or failed) into ``record``."""
    record["syntheses"][synthesis_folder(*pair)] = {"hash": digest, "finished": now_text(),
                                                   "outcome": outcome}


def done_outcome(record: dict, folder: Path, pair: tuple[float, float],
                 digest: str) -> dict | None:
    """The recorded outcome of a pair done with these settings (``ok``, same hash, its
    files there); None if the pair has to run."""
    name = synthesis_folder(*pair)
    entry = record["syntheses"].get(name)
    if (not isinstance(entry, dict) or entry.get("hash") != digest
            or not isinstance(entry.get("outcome"), dict)
            or entry["outcome"].get("status") != "ok"
            or not (folder / name / "summary.json").is_file()):
        return None
    return entry["outcome"]


def write_record(folder: Path, record: dict) -> None:
    """Write ``folder/batch.json`` atomically."""
    with atomic_open(folder / HASH_FILE) as handle:
        json.dump(record, handle, indent=2, allow_nan=True)
        handle.write("\n")
