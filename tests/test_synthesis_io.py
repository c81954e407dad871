"""The Qt-free, command-line-free synthesis entry: io.synthesis_inputs and
io.synthesis_results on the bundled sample (``sample_walk.c3d``: 100 Hz, 3.5 s, with gait
events; right foot off at 1.405 s, right strike at 1.825 s).

One small synthesis (torque, 1 harmonic, 7 samples, 5 iterations, no stabilisation) is
shared by the writer's tests: it takes about half a second.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from musclemotion.core.errors import DataMismatchError, InputFileError
from musclemotion.io.storage import Table, read_storage, write_storage
from musclemotion.io.synthesis_inputs import load_synthesis_inputs
from musclemotion.io.synthesis_results import SYNTHESIS_FILES, write_synthesis
from musclemotion.sample_data import sample_capture_path

T_FROM, T_TO = 1.35, 1.6
SMALL = {"criterion": "torque", "harmonics": 1, "samples": 7, "max_iterations": 5,
         "stabilise": False}


@pytest.fixture(scope="module")
def inputs():
    return load_synthesis_inputs(sample_capture_path(), T_FROM, T_TO)


@pytest.fixture(scope="module")
def result(inputs):
    from musclemotion.core.synthesis import SynthesisSettings, synthesize

    return synthesize(inputs.model, inputs.boundary, SynthesisSettings(**SMALL),
                      reference=inputs.reference, output_times=inputs.frames)


def test_inputs_from_a_marker_capture(inputs):
    """Postures by IK around the two times, the capture's frames between them, and the
    capture's own events (the right foot leaves the ground at 1.405 s)."""
    boundary = inputs.boundary
    assert boundary.start.time == pytest.approx(T_FROM, abs=1e-9)
    assert boundary.end.time == pytest.approx(T_TO, abs=1e-9)
    np.testing.assert_allclose(inputs.frames, np.arange(135, 161) / 100, atol=1e-9)
    times, q = inputs.reference
    assert times[0] < T_FROM - 0.2 and times[-1] > T_TO + 0.2  # fitted beyond both ends
    assert q.shape == (times.size, inputs.model.n_coordinates)
    assert inputs.events_origin == "the capture's events"
    assert [(e.foot, e.kind) for e in boundary.events] == [("right", "off")]
    assert boundary.events[0].time == pytest.approx(1.405, abs=1e-6)
    assert inputs.notes[0].startswith("postures by inverse kinematics of")
    assert boundary.notes[0] == "contact events: the capture's events"
    assert inputs.clock == 0.0 and inputs.warnings == ()


def test_given_events_replace_the_captures(tmp_path):
    given = load_synthesis_inputs(sample_capture_path(), T_FROM, T_TO,
                                  events=["right:off@1.42"], accelerations="zero")
    assert given.events_origin == "given on the command line"
    assert [(e.foot, e.kind, round(e.time, 3)) for e in given.boundary.events] == [
        ("right", "off", 1.42)]
    assert not given.boundary.start.qdd.any() and not given.boundary.end.qdd.any()


def test_inputs_from_a_coordinates_file(inputs, tmp_path):
    """A .mot of some of the model's coordinates: the others are held at 0 and named in
    the warnings; no events, plates or loads."""
    model = inputs.model
    times, q = inputs.reference
    keep = [i for i, c in enumerate(model.coordinates) if not c.name.startswith("arm")]
    assert 0 < len(keep) < model.n_coordinates
    path = tmp_path / "ik.mot"
    rotational = tuple(model.coordinates[i].kind == "rotational" for i in keep)
    write_storage(path, Table(times, tuple(model.coordinate_names[i] for i in keep),
                              q[:, keep], angular=rotational), in_degrees=True)
    read = load_synthesis_inputs(path, T_FROM, T_TO, model=model)
    assert read.events_origin == "none (no events, plates or loads)"
    assert len(read.warnings) == 1 and "held at 0" in read.warnings[0]
    assert all(model.coordinates[i].name in read.warnings[0]
               for i in range(model.n_coordinates) if i not in keep)
    # the postures of the IK they came from (filtered at 6 Hz once more), 0 elsewhere
    for state, fitted in ((read.boundary.start, inputs.boundary.start),
                          (read.boundary.end, inputs.boundary.end)):
        np.testing.assert_allclose(state.q[keep], fitted.q[keep], atol=np.deg2rad(0.5))
        assert not state.q[[i for i in range(model.n_coordinates) if i not in keep]].any()


def test_input_errors_name_the_file(tmp_path):
    with pytest.raises(InputFileError, match="no such file"):
        load_synthesis_inputs(tmp_path / "none.c3d", 1.0, 1.2)
    with pytest.raises(DataMismatchError, match=r"not a range within the capture \(0 to 3.5"):
        load_synthesis_inputs(sample_capture_path(), 1.0, 9.0)
    with pytest.raises(InputFileError, match="ExternalLoads file goes with a TRC"):
        load_synthesis_inputs(sample_capture_path(), 1.0, 1.2,
                              external_loads=tmp_path / "loads.xml")
    mot = tmp_path / "q.mot"
    mot.write_text("x\nendheader\ntime\tpelvis_tx\n0\t0\n1\t0\n")
    with pytest.raises(InputFileError, match="not a coordinates file"):
        load_synthesis_inputs(mot, 0.2, 0.8, grf=tmp_path / "grf.mot")


def test_write_synthesis(result, inputs, tmp_path):
    """Every file, OpenSim's layout of synthesized.mot (degrees, every coordinate), times
    on the capture's clock, the summary with the extra entries, no temporary files left."""
    out = tmp_path / "deep" / "out"
    clock = 10.0
    written = write_synthesis(result, out, clock,
                              {"trial": "t", "value": np.float64(2.5), "array": np.arange(2)})
    names = [p.name for p in written]
    assert set(SYNTHESIS_FILES) <= set(names) and names[-1] == "summary.json"
    assert sorted(p.name for p in out.iterdir()) == sorted(names)  # nothing half-written
    motion = read_storage(out / "synthesized.mot")
    assert motion.in_degrees
    assert motion.labels == inputs.model.coordinate_names
    np.testing.assert_allclose(motion.time, inputs.frames + clock, atol=1e-8)
    np.testing.assert_allclose(motion.data, result.motion.q, atol=1e-6)
    zmp = read_storage(out / "zmp.sto")
    assert zmp.labels[:4] == ("zmp_x", "zmp_y", "zmp_z", "inside_support")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["time_offset_s"] == clock and summary["criterion"] == "torque"
    assert summary["value"] == 2.5 and summary["array"] == [0, 1] and summary["trial"] == "t"

    before = (out / "summary.json").read_text()
    with pytest.raises(TypeError):  # a failure while writing leaves the previous file
        write_synthesis(result, out, clock, {"bad": {1j: 2}})
    assert (out / "summary.json").read_text() == before
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_write_synthesis_removes_muscle_files_of_an_earlier_motion(result, tmp_path):
    """A motion without muscle forces written over one with them leaves no muscle files
    (they would describe the earlier motion)."""
    import dataclasses

    from musclemotion.io.synthesis_results import MUSCLE_FILES

    assert result.motion.muscles is not None  # the sample's model has muscles
    out = tmp_path / "out"
    first = {p.name for p in write_synthesis(result, out)}
    assert set(MUSCLE_FILES) <= first
    bare = dataclasses.replace(result, motion=dataclasses.replace(result.motion, muscles=None))
    second = {p.name for p in write_synthesis(bare, out)}
    assert second == set(SYNTHESIS_FILES)
    assert sorted(p.name for p in out.iterdir()) == sorted(second)


def test_acceleration_choices() -> None:
    """free: the capture's accelerations as the start, left to the optimiser; capture and
    zero: held; anything else: a clear error."""
    from musclemotion.core.errors import DataMismatchError
    from musclemotion.core.synthesis.boundary import acceleration_choice

    assert acceleration_choice("free") == ("capture", "free")
    assert acceleration_choice("capture") == ("capture", "given")
    assert acceleration_choice("zero") == ("zero", "given")
    with pytest.raises(DataMismatchError, match="free, capture, zero"):
        acceleration_choice("given")


def test_a_given_event_outside_the_range_is_reported(tmp_path) -> None:
    """An event typed outside the two times is left out, and the inputs say so."""
    from musclemotion.io.synthesis_inputs import load_synthesis_inputs
    from musclemotion.sample_data import sample_capture_path

    inputs = load_synthesis_inputs(sample_capture_path(), 1.35, 1.6,
                                   events=["right:off@1.2", "right:off@1.405"])
    assert [e.time for e in inputs.boundary.events] == [pytest.approx(1.405)]
    assert any("right:off@1.2 is not between 1.35 and 1.6 s" in w for w in inputs.warnings)


def test_inputs_from_an_analysis_by_event_source() -> None:
    """From an analysed capture: the plates' contacts or the capture's events as asked,
    the plates' surface as the floor, and a source the capture lacks is a clear error."""
    from musclemotion.core.builtin_model import default_model
    from musclemotion.core.errors import DataMismatchError
    from musclemotion.core.pipeline import AnalysisSettings, analyze
    from musclemotion.io.capture_reader import read_capture
    from musclemotion.io.synthesis_inputs import synthesis_inputs_from_analysis

    capture = read_capture(sample_capture_path())
    analysis = analyze(default_model(), capture,
                       AnalysisSettings(start_s=1.2, end_s=1.8, muscles=False))
    plates = synthesis_inputs_from_analysis(analysis, capture, 1.35, 1.6,
                                            event_source="plates")
    events = synthesis_inputs_from_analysis(analysis, capture, 1.35, 1.6,
                                            event_source="capture")
    assert "force-plate contacts" in plates.boundary.notes[0]
    assert "the capture's events" in events.boundary.notes[0]
    assert [e.foot for e in events.boundary.events] == ["right"]
    assert plates.boundary.floor == pytest.approx(analysis.balance.ground_height)
    with pytest.raises(DataMismatchError, match="no external loads"):
        synthesis_inputs_from_analysis(analysis, capture, 1.35, 1.6, event_source="loads")


def _same_boundary(a, b) -> None:
    for end in ("start", "end"):
        sa, sb = getattr(a, end), getattr(b, end)
        assert sa.time == sb.time
        for name in ("q", "qd", "qdd"):
            assert np.array_equal(getattr(sa, name), getattr(sb, name)), (end, name)
    assert a.events == b.events and a.floor == b.floor and a.notes == b.notes
    assert a.initial_contact == b.initial_contact


@pytest.mark.parametrize("event_source", ["plates", "capture"])
def test_a_saved_source_gives_the_analysis_own_inputs(tmp_path, event_source) -> None:
    """A trial's motion written by io.synthesis_source and read back gives the boundary
    conditions of the analysis itself, bit for bit (plates, events and floor of the
    sample's C3D)."""
    from musclemotion.core.builtin_model import default_model
    from musclemotion.core.pipeline import AnalysisSettings, analyze
    from musclemotion.io.capture_reader import read_capture
    from musclemotion.io.synthesis_inputs import analysis_source, synthesis_inputs_from_source
    from musclemotion.io.synthesis_source import read_synthesis_source, write_synthesis_source

    capture = read_capture(sample_capture_path())
    analysis = analyze(default_model(), capture,
                       AnalysisSettings(start_s=1.2, end_s=1.8, muscles=False))
    source = analysis_source(analysis, capture)
    assert source.contacts and source.events and source.floor is not None
    write_synthesis_source(source, tmp_path)
    back = read_synthesis_source(tmp_path)
    assert back.contacts == source.contacts and back.events == source.events
    assert back.model.coordinate_names == source.model.coordinate_names
    made = synthesis_inputs_from_source(source, T_FROM, T_TO, event_source=event_source)
    again = synthesis_inputs_from_source(back, T_FROM, T_TO, event_source=event_source)
    _same_boundary(made.boundary, again.boundary)
    assert np.array_equal(made.frames, again.frames)


def test_a_saved_source_keeps_external_loads(reference, tmp_path) -> None:
    """A TRC trial's ExternalLoads survive the round trip (arrays exact), and the events
    taken from them are the same."""
    from musclemotion.core.pipeline import AnalysisSettings, analyze
    from musclemotion.io.capture_reader import read_capture
    from musclemotion.io.models import load_model
    from musclemotion.io.synthesis_inputs import analysis_source, synthesis_inputs_from_source
    from musclemotion.io.synthesis_source import read_synthesis_source, write_synthesis_source

    walk = reference / "gait2354_walk"
    capture = read_capture(walk / "subject01_walk1.trc", grf=walk / "subject01_walk1_grf.mot",
                           external_loads=walk / "subject01_walk1_grf.xml")
    analysis = analyze(load_model(walk / "subject01_simbody.osim"), capture,
                       AnalysisSettings(start_s=0.4, end_s=1.5, muscles=False))
    source = analysis_source(analysis, capture)
    assert source.loads
    write_synthesis_source(source, tmp_path)
    back = read_synthesis_source(tmp_path)
    for a, b in zip(source.loads, back.loads, strict=True):
        assert (a.name, a.body, a.force_expressed_in) == (b.name, b.body, b.force_expressed_in)
        for name in ("times", "force", "point", "torque"):
            x, y = getattr(a, name), getattr(b, name)
            assert (x is None and y is None) or np.array_equal(x, y), name
    made = synthesis_inputs_from_source(source, 0.5, 1.3, event_source="loads")
    again = synthesis_inputs_from_source(back, 0.5, 1.3, event_source="loads")
    assert len(made.boundary.events) == 3  # right strike, left off, left strike
    _same_boundary(made.boundary, again.boundary)


def test_an_unusable_saved_source_is_one_error_naming_the_file(tmp_path) -> None:
    from musclemotion.io.synthesis_source import read_synthesis_source

    with pytest.raises(InputFileError, match="source.json: not found"):
        read_synthesis_source(tmp_path)
    folder = tmp_path / "synthesis_source"
    folder.mkdir()
    (folder / "source.json").write_text('{"format": "musclemotion-synthesis-source", '
                                        '"format_version": 99}')
    with pytest.raises(InputFileError, match="not a musclemotion-synthesis-source file of "
                       "version 1"):
        read_synthesis_source(tmp_path)


def test_criterion_names_are_one_list_that_loads_nothing() -> None:
    """The synthesis' criteria are core.synthesis_names' (one list), and the command line's
    synthesis options import neither numpy nor the synthesis package."""
    import subprocess
    import sys

    from musclemotion.core import synthesis_names
    from musclemotion.core.synthesis import criteria
    from musclemotion.io import study

    assert criteria.CRITERIA is synthesis_names.CRITERIA
    assert criteria.DEFAULT_CRITERION is synthesis_names.DEFAULT_CRITERION
    assert study.SYNTHESIS_CRITERIA is synthesis_names.CRITERIA
    code = ("import sys, musclemotion.cli.synthesis_options, musclemotion.cli.cmd_batch; "
            "print(sorted(m for m in ('numpy', 'musclemotion.core.synthesis') "
            "if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True).stdout.strip()
    assert loaded == "[]"
