"""Frame counts of C3D files, and the frames of files longer than 65,535 frames.

The 16-bit header and ``POINT:FRAMES`` saturate at 65,535 frames, and ezc3d then reads no
more. The frame count comes from ``TRIAL:ACTUAL_START_FIELD/ACTUAL_END_FIELD`` (two 16-bit
words each, as Vicon writes them) or ``POINT:LONG_FRAMES``; the frames are read here with
numpy from the data section (integer or float format, Intel or MIPS byte order).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from musclemotion.core.errors import InputFileError

from .c3d_params import first_number, param_value, per_channel


def _bytes_per_frame(raw: dict, params) -> int:
    word = 4 if raw["scale"] < 0 else 2
    n_points = int(first_number(params, "POINT", "USED") or raw["n_points"])
    return word * (4 * n_points + raw["n_analog_words"])


def expected_frames(raw: dict, params, path: Path) -> int:
    """Frames the file says it holds; raises if the file is shorter than that."""
    stated = raw["last_frame"] - raw["first_frame"] + 1 if raw["last_frame"] else 0
    if raw["last_frame"] == 0xFFFF or stated >= 0xFFFF:
        stated = max(stated, _long_frame_count(params) or 0)
    per_frame = _bytes_per_frame(raw, params)
    if per_frame == 0:
        return 0
    available = (raw["size"] - (raw["data_start"] - 1) * 512) // per_frame
    if stated > available:
        raise InputFileError(
            f"truncated C3D file: its header announces {stated} frames but the file holds "
            f"only {max(available, 0)}", path=path,
            hint="Copy or export the file again.",
        )
    return max(stated, 0)


def _long_frame_count(params) -> int | None:
    """Frame count of a file longer than 65,535 frames, from TRIAL or POINT:LONG_FRAMES."""
    start = param_value(params, "TRIAL", "ACTUAL_START_FIELD")
    end = param_value(params, "TRIAL", "ACTUAL_END_FIELD")
    if start is not None and end is not None and np.size(start) >= 2 and np.size(end) >= 2:
        first = (int(start[0]) & 0xFFFF) + ((int(start[1]) & 0xFFFF) << 16)
        last = (int(end[0]) & 0xFFFF) + ((int(end[1]) & 0xFFFF) << 16)
        if last >= first > 0:
            return last - first + 1
    long_frames = first_number(params, "POINT", "LONG_FRAMES")
    return int(long_frames) if long_frames else None


def read_long_data(path: Path, raw: dict, params, n_frames: int):
    """Points, residuals and analogs of every frame, read with numpy (files > 65,535 frames)."""
    if raw["processor"] == 85:
        raise InputFileError(
            "C3D files of more than 65,535 frames from a DEC processor are not supported",
            path=path, hint="Export the trial in the Intel (PC) C3D format.",
        )
    n_points = int(first_number(params, "POINT", "USED") or raw["n_points"])
    n_words = 4 * n_points + raw["n_analog_words"]
    is_float = raw["scale"] < 0
    dtype = np.dtype(raw["endian"] + ("f4" if is_float else "i2"))
    offset = (raw["data_start"] - 1) * 512
    data = np.fromfile(path, dtype=dtype, count=n_frames * n_words, offset=offset)
    data = data.reshape(n_frames, n_words).astype(float)
    pts = data[:, : 4 * n_points].reshape(n_frames, n_points, 4)
    point_scale = abs(float(first_number(params, "POINT", "SCALE") or raw["scale"] or 1.0))
    fourth = pts[:, :, 3]
    residuals = np.where(fourth < 0, -1.0, (fourth.astype(np.int64) & 0xFF) * point_scale)
    xyz = pts[:, :, :3] if is_float else pts[:, :, :3] * point_scale
    n_channels = int(first_number(params, "ANALOG", "USED") or 0)
    analog = np.zeros((1, n_channels, 0))
    if n_channels:
        sub = raw["n_analog_words"] // n_channels
        values = data[:, 4 * n_points :].reshape(n_frames * sub, n_channels)
        scales = per_channel(params, "SCALE", n_channels, 1.0)
        offsets = per_channel(params, "OFFSET", n_channels, 0.0)
        gen = float(first_number(params, "ANALOG", "GEN_SCALE") or 1.0)
        analog = ((values - offsets) * scales * gen).T[None, :, :]
    points = np.concatenate([np.transpose(xyz, (2, 1, 0)), np.ones((1, n_points, n_frames))])
    return points, residuals.T[None, :, :], analog
