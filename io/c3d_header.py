"""The C3D header and parameter section, checked without ezc3d before ezc3d opens the file.

ezc3d trusts the sizes a file announces (a corrupt one can crash the process), so the file's
own numbers are read and checked here first: the C3D signature, the processor type, the
parameter section's linked list, and the frame range and data start the size check of
:mod:`.c3d_long` needs.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from musclemotion.core.errors import InputFileError

_PROCESSORS = {84: "<", 85: "<", 86: ">"}  # Intel, DEC (little-endian words), MIPS


def read_raw_header(path: Path) -> dict:
    """The C3D header's own numbers, read without ezc3d, to check the file's size."""
    if not path.is_file():
        raise InputFileError("no such file", path=path, hint="Check the path.")
    size = path.stat().st_size
    if size == 0:
        raise InputFileError("the file is empty", path=path)
    not_c3d = InputFileError(
        "not a C3D file (no C3D header in its first bytes)", path=path,
        hint="Open a .c3d file exported by the motion-capture system.",
    )
    with open(path, "rb") as handle:
        head = handle.read(512)
        if len(head) < 512 or head[1] != 0x50 or head[0] < 2 or _looks_like_text(head):
            raise not_c3d
        handle.seek((head[0] - 1) * 512)
        param_head = handle.read(4)
    if len(param_head) < 4:
        raise not_c3d if (head[0] - 1) * 512 >= size else InputFileError(
            "truncated C3D file (it ends inside its parameter section)", path=path,
            hint="Copy or export the file again.",
        )
    if param_head[3] not in _PROCESSORS:
        raise not_c3d if param_head[1] != 0x50 else InputFileError(
            "corrupt C3D file (unknown processor type in its parameter section)", path=path,
            hint="Export the trial again.",
        )
    endian = _PROCESSORS[param_head[3]]
    if size < (head[0] - 1 + param_head[2]) * 512:
        raise InputFileError(
            "truncated C3D file (it ends inside its parameter section)", path=path,
            hint="Copy or export the file again.",
        )
    _check_parameter_section(path, (head[0] - 1) * 512, size, endian)
    words = struct.unpack(endian + "9H", head[2:20])
    n_points, n_analog_words, first_frame, last_frame, _gap = words[:5]
    scale = _decode_float(head[12:16], param_head[3])
    data_start = words[7]
    return {
        "size": size,
        "endian": endian,
        "processor": param_head[3],
        "n_points": n_points,
        "n_analog_words": n_analog_words,
        "first_frame": first_frame,
        "last_frame": last_frame,
        "scale": scale,
        "data_start": data_start,
    }


def _looks_like_text(head: bytes) -> bool:
    """A header block of printable text only (a renamed text file, not binary C3D)."""
    printable = sum(32 <= b < 127 or b in (9, 10, 13) for b in head)
    return printable == len(head)
_PARAMETER_TYPES = {-1: 1, 1: 1, 2: 2, 4: 4}  # C3D type code -> bytes per element


def _check_parameter_section(path: Path, start: int, size: int, endian: str) -> None:
    """Walk the parameter section's linked list and check every entry fits.

    ezc3d trusts the sizes a parameter announces; a corrupt size can make it read past the
    entry (and crash the process). Each entry must lie inside the file, have a known type,
    at most 7 dimensions and a description shorter than 128 characters, and end before the
    next entry begins.
    """
    with open(path, "rb") as handle:
        handle.seek(start)
        section = handle.read(min(size - start, 256 * 512))
    bad = InputFileError(
        "corrupt C3D file (its parameter section is inconsistent)", path=path,
        hint="Export the trial again.",
    )
    pos = 4
    for _ in range(100_000):
        if pos + 2 > len(section):
            raise bad
        n_chars = struct.unpack("b", section[pos : pos + 1])[0]
        if n_chars == 0:
            return
        group_id = struct.unpack("b", section[pos + 1 : pos + 2])[0]
        offset_at = pos + 2 + abs(n_chars)
        if offset_at + 2 > len(section) or group_id == 0:
            raise bad
        offset = struct.unpack(endian + "H", section[offset_at : offset_at + 2])[0]
        if group_id > 0:
            if offset_at + 4 > len(section):
                raise bad
            kind = struct.unpack("b", section[offset_at + 2 : offset_at + 3])[0]
            n_dims = section[offset_at + 3]
            if kind not in _PARAMETER_TYPES or n_dims > 7:
                raise bad
            dims = section[offset_at + 4 : offset_at + 4 + n_dims]
            count = int(np.prod(list(dims))) if n_dims else 1
            desc_at = offset_at + 4 + n_dims + count * _PARAMETER_TYPES[kind]
        else:
            desc_at = offset_at + 2
        # ezc3d reads the description length as a signed byte: >= 128 would be negative
        if desc_at >= len(section) or section[desc_at] >= 128:
            raise bad
        end = desc_at + 1 + section[desc_at]
        if end > len(section):
            raise bad
        if offset == 0:
            return
        following = offset_at + offset
        if following < end or following > len(section):
            raise bad
        pos = following
    raise bad


def _decode_float(four: bytes, processor: int) -> float:
    if processor == 86:
        return struct.unpack(">f", four)[0]
    if processor == 85:  # DEC: swap words, exponent off by 2 (factor 4)
        swapped = four[2:4] + four[0:2]
        return struct.unpack("<f", swapped)[0] / 4.0
    return struct.unpack("<f", four)[0]
