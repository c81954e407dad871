"""The fallback to BFGS alone: it starts from the same prepared state, without
stabilising the boundary postures or making the start feasible again."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

from musclemotion.core.synthesis import SynthesisSettings

# the package exports the function under the module's name
synthesize_module = importlib.import_module("musclemotion.core.synthesis.synthesize")


@dataclass(frozen=True)
class _Result:
    motion: object
    criterion_value: float
    warnings: tuple = ()
    seconds: float = 0.0


def _result(frames_out: int, criterion: float) -> _Result:
    inside = np.ones(10, dtype=bool)
    inside[:frames_out] = False
    return _Result(SimpleNamespace(stability=SimpleNamespace(inside=inside)), criterion)


@pytest.fixture
def calls(monkeypatch):
    """Replace the two steps with recorders; ``outcomes[lm]`` is what each optimiser gives."""
    record = SimpleNamespace(prepared=0, optimisers=[], outcomes={})

    def prepare(*args, **kwargs):
        record.prepared += 1
        return "prepared"

    def optimise(prepared, settings, *args):
        assert prepared == "prepared"
        record.optimisers.append(settings.levenberg_marquardt)
        return record.outcomes[settings.levenberg_marquardt]

    monkeypatch.setattr(synthesize_module, "_prepare", prepare)
    monkeypatch.setattr(synthesize_module, "_optimise", optimise)
    return record


def test_a_stable_levenberg_marquardt_result_is_kept_alone(calls) -> None:
    calls.outcomes = {True: _result(0, 5.0), False: _result(0, 1.0)}
    result = synthesize_module.synthesize(None, None, SynthesisSettings())
    assert calls.prepared == 1 and calls.optimisers == [True]
    assert result.criterion_value == 5.0 and result.warnings == ()


@pytest.mark.parametrize(("lm", "bfgs", "taken"), [
    ((3, 1.0), (1, 9.0), 9.0),  # fewer frames out wins over the criterion
    ((2, 1.0), (2, 4.0), 1.0),  # as many out: the lower criterion
    ((2, 4.0), (0, 7.0), 7.0),
])
def test_the_fallback_starts_from_the_same_preparation(calls, lm, bfgs, taken) -> None:
    calls.outcomes = {True: _result(*lm), False: _result(*bfgs)}
    result = synthesize_module.synthesize(None, None, SynthesisSettings())
    assert calls.prepared == 1, "the boundary and the feasible start are prepared once"
    assert calls.optimisers == [True, False]
    assert result.criterion_value == taken
    assert "BFGS alone gave" in result.warnings[-1]
    assert result.warnings[-1].endswith("taken") == (taken == bfgs[1])


def test_bfgs_alone_has_no_fallback(calls) -> None:
    calls.outcomes = {False: _result(4, 1.0)}
    result = synthesize_module.synthesize(None, None,
                                          SynthesisSettings(levenberg_marquardt=False))
    assert calls.optimisers == [False] and result.warnings == ()

