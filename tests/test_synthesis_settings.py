"""Synthesis settings: refused by name where the synthesis cannot run with them."""

from __future__ import annotations

import pytest

from musclemotion.core.errors import DataMismatchError
from musclemotion.core.synthesis import SynthesisSettings


@pytest.mark.parametrize(("setting", "value"), [
    ("harmonics", 3.0), ("harmonics", -1), ("samples", 1), ("max_iterations", True),
    ("margin", -0.01), ("balance_weight", float("nan")), ("criterion", "minimum-effort"),
    ("floor_limits", "no"), ("stabilise", 1),
])
def test_settings_the_synthesis_cannot_run_with_are_refused_by_name(setting, value) -> None:
    with pytest.raises(DataMismatchError, match=setting if setting != "criterion"
                       else "unknown criterion") as caught:
        SynthesisSettings(**{setting: value})
    assert caught.value.item == setting
