"""Small widgets the panels' forms build alike."""

from __future__ import annotations

from PySide6.QtWidgets import QCheckBox


def check_box(name: str, text: str, tip: str, checked: bool = False) -> QCheckBox:
    """A check box showing ``text``, with tool tip ``tip``, object name ``name`` (what
    tests and saved layouts find it by) and the given initial state."""
    box = QCheckBox(text)
    box.setObjectName(name)
    box.setToolTip(tip)
    box.setChecked(checked)
    return box
