"""Text tables of numbers, as OpenSim's .mot/.sto and .trc files hold them: the file's
lines, a line's fields, and the rows of numbers, with errors that name the line."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from musclemotion.core.errors import InputFileError

__all__ = ["numeric_rows", "read_lines", "split_fields"]


def read_lines(path: Path, not_text: str, hint: str | None = None) -> list[str]:
    """The lines of a UTF-8 text file, without their line ends.

    Raises
    ------
    InputFileError
        No such file; ``not_text`` (with ``hint``) where the file is not UTF-8 text.
    """
    if not path.is_file():
        raise InputFileError("no such file", path=path, hint="Check the path.")
    try:
        return path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise InputFileError(not_text, path=path, hint=hint) from None


def split_fields(line: str) -> list[str]:
    """A line's fields: tab-separated, each stripped, where the line has a tab (a field
    may then be empty); otherwise separated by runs of white space."""
    return [field.strip() for field in line.split("\t")] if "\t" in line else line.split()


def numeric_rows(path: Path, rows: list[tuple[int, str]], n_fields: int, expected: str,
                 hint: str) -> np.ndarray:
    """The rows of numbers of a table, shape (len(rows), n_fields); empty fields NaN.

    Parameters
    ----------
    path : Path
        For the messages.
    rows : list of (int, str)
        The non-blank data lines with their 1-based line numbers.
    n_fields : int
        Fields every row must have (trailing empty fields beyond them are dropped).
    expected, hint : str
        For a row with another number of fields: what the message says after
        ``line N has K values`` (``"but the labels name 5 columns"``), and what to do.

    Raises
    ------
    InputFileError
        A row with another number of fields, or a field that is not a number (naming
        the line and the column).
    """
    table = []
    for line_number, line in rows:
        fields = split_fields(line)
        while len(fields) > n_fields and fields[-1] == "":
            fields.pop()
        if len(fields) != n_fields:
            raise InputFileError(f"line {line_number} has {len(fields)} values {expected}",
                                 path=path, hint=hint)
        table.append([f or "nan" for f in fields])
    if not table:
        return np.zeros((0, n_fields))
    try:
        return np.array(table, dtype=float)
    except ValueError:
        for (line_number, _), fields in zip(rows, table, strict=True):
            for column, text in enumerate(fields, start=1):
                try:
                    float(text)
                except ValueError:
                    raise InputFileError(
                        f"line {line_number}, column {column}: {text!r} is not a number",
                        path=path,
                    ) from None
        raise
