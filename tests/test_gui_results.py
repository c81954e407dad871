"""The app's result pieces on their own: codec and session files, inputs, the marker
check, quality grades, 3D geometry helpers, motions, tables, file sniffing, video frames.

Values are built so that the expected numbers are exact (comparisons at 1e-12) unless a
file format rounds them (stated where it does).
"""

from __future__ import annotations

import dataclasses
import json
import types
import zipfile
from pathlib import Path

import numpy as np
import pytest

from musclemotion.core import kinematics
from musclemotion.core.capture import Event, Subject
from musclemotion.core.errors import DataMismatchError, InputFileError
from musclemotion.core.model import Actuator
from musclemotion.core.progress import CancelToken
from musclemotion.gui import loading
from musclemotion.gui.codec import Decoder, Encoder
from musclemotion.gui.inputs import SessionInputs
from musclemotion.gui.quality import (
    AMBER,
    GREEN,
    RED,
    grade,
    graded_frames,
    quality_checks,
    reserve_checks,
    residual_about_root,
)
from musclemotion.gui.testing import synthetic_capture
from musclemotion.gui.views.analysis_geometry import frame_lookup, polygon_segments
from musclemotion.gui.views.scene_layers import MUSCLE_ACTIVE, MUSCLE_REST, activation_colors


def roundtrip(value):
    encoder = Encoder()
    text = json.dumps(encoder(value), allow_nan=False)
    return Decoder(encoder.arrays)(json.loads(text))


# --- codec and session files -----------------------------------------------------------
def test_codec_round_trips_results_types() -> None:
    capture = synthetic_capture(n_frames=20, n_markers=5)
    back = roundtrip(capture)
    np.testing.assert_array_equal(back.markers, capture.markers)      # NaN gaps kept
    assert back.marker_labels == capture.marker_labels
    assert back.force_plates[1].name == "FP2" and back.subject == capture.subject
    value = {"a": (1, 2.5, float("nan"), float("-inf")), 3: [Path("/x/y"), None, True],
             "e": Event("Foot Strike", "Left", 0.25), "s": Subject(mass_kg=70.0)}
    out = roundtrip(value)
    assert out["a"][:2] == (1, 2.5) and np.isnan(out["a"][2]) and out["a"][3] == -np.inf
    assert out[3] == [Path("/x/y"), None, True] and out["e"] == value["e"]
    assert out["s"] == value["s"]
    actuator = Actuator("FX", "PointActuator", point=np.array([0.0, 0.1, 0.0]))
    assert roundtrip(actuator).min_control == -np.inf


@dataclasses.dataclass(frozen=True)
class Foreign:
    value: int = 1


def test_codec_refuses_what_is_not_a_musclemotion_type() -> None:
    with pytest.raises(TypeError, match="not a musclemotion type"):
        Encoder()(Foreign())
    with pytest.raises(TypeError, match="cannot store a SimpleNamespace"):
        Encoder()(types.SimpleNamespace(a=1))
    with pytest.raises(TypeError):
        Encoder()(np.array([object()]))
    decode = Decoder({}, Path("s.mmsession"))
    for bad in ({"__dataclass__": "os:system", "fields": {}},
                {"__dataclass__": "subprocess:Popen", "fields": {}},
                {"__dataclass__": "musclemotion.core.capture:np", "fields": {}},
                {"__array__": "missing"}, {"__float__": "1e999"}):
        with pytest.raises(InputFileError, match="s.mmsession"):
            decode(bad)
    with pytest.raises(InputFileError, match="no field 'color'"):
        decode({"__dataclass__": "musclemotion.core.capture:Subject",
                "fields": {"color": "red"}})


def test_session_file_errors_name_the_file(tmp_path) -> None:
    from musclemotion.gui.session_file import FORMAT, read_session

    with pytest.raises(InputFileError, match="no such session file"):
        read_session(tmp_path / "none.mmsession")
    text = tmp_path / "text.mmsession"
    text.write_text("hello")
    with pytest.raises(InputFileError, match="not a musclemotion session file"):
        read_session(text)
    newer = tmp_path / "newer.mmsession"
    with zipfile.ZipFile(newer, "w") as archive:
        archive.writestr("manifest.json", json.dumps({"format": FORMAT, "format_version": 99}))
    with pytest.raises(InputFileError, match="newer than this musclemotion reads"):
        read_session(newer)
    broken = tmp_path / "broken.mmsession"
    with zipfile.ZipFile(broken, "w") as archive:
        archive.writestr("manifest.json", json.dumps({"format": FORMAT, "format_version": 1}))
    with pytest.raises(InputFileError, match="capture.json: is incomplete"):
        read_session(broken)


def test_session_file_without_results_and_atomic_write(tmp_path) -> None:
    from musclemotion.gui.session_file import SessionState, read_session, write_session

    capture = synthetic_capture(n_frames=30, n_markers=4)
    path = tmp_path / "s.mmsession"
    write_session(path, SessionState(capture=capture, frame=3))
    before = path.read_bytes()
    with pytest.raises(TypeError):           # a value that cannot be stored: nothing lost
        write_session(path, SessionState(capture=capture, view={"x": object()}))
    assert path.read_bytes() == before
    back = read_session(path)
    assert back.result is None and back.frame == 3 and back.comparison is None
    assert [p.name for p in tmp_path.iterdir()] == ["s.mmsession"]


# --- inputs ----------------------------------------------------------------------------
def test_inputs_to_and_from_json() -> None:
    inputs = SessionInputs(model="/m/model.osim", height_m=1.8, ik_setup=Path("/s/ik.xml"),
                           lowpass_hz=None, criterion="activation", exponent=3.0)
    assert SessionInputs.from_dict(json.loads(json.dumps(inputs.to_dict()))) == inputs
    assert SessionInputs.from_dict({"new_option": 1}) == SessionInputs()
    for bad in ({"muscles": "yes"}, {"criterion": "fun"}, {"exponent": "2"},
                {"max_gap_frames": 2.5}, {"static_trial": 3}):
        with pytest.raises(InputFileError):
            SessionInputs.from_dict(bad)


def test_built_in_model_is_scaled_to_the_user_else_the_capture() -> None:
    capture = synthetic_capture(n_frames=5)               # says 1.75 m, 70 kg
    assert SessionInputs().subject(capture) == (1.75, 70.0)
    assert SessionInputs(height_m=1.6).subject(capture) == (1.6, 70.0)
    assert "1.60 m, 70 kg" in SessionInputs(height_m=1.6).model_label(capture)


# --- the marker check ------------------------------------------------------------------
@pytest.fixture(scope="module")
def builtin():
    from musclemotion.io.models import load_model

    return load_model("default", height_m=1.75, mass_kg=70.0)


def test_marker_check_finds_segments_no_marker_determines(builtin) -> None:
    from musclemotion.gui.model_check import hold_tasks, marker_match

    labels = [m.name for m in builtin.markers                         # Plug-in Gait set
              if m.name.isupper() and "." not in m.name]
    made = synthetic_capture(n_frames=10, n_markers=len(labels))
    markers = made.markers.copy()
    markers[:, -1] = np.nan                                     # never seen
    capture = dataclasses.replace(made, marker_labels=tuple(labels), markers=markers)
    match = marker_match(builtin, capture)
    toes = {builtin.body_names[m.body] for m in builtin.markers if m.name in labels}
    assert "toes_r" not in toes                 # no Plug-in Gait marker is on the toes
    assert set(match.unmarked_bodies) == {"toes_r", "toes_l"}
    assert set(match.unmarked_coordinates) == {"mtp_angle_r", "mtp_angle_l"}
    assert set(match.tracked) == set(labels) - {labels[-1]}
    assert labels[-1] in match.missing and "R.Heel" in match.missing   # never seen, not given
    tasks = hold_tasks(builtin, match)
    assert [(t.name, t.value_type) for t in tasks] == [("mtp_angle_r", "default_value"),
                                                       ("mtp_angle_l", "default_value")]
    assert hold_tasks(builtin, match, tasks[:1]) == tasks[1:]
    # weights leave out every right foot marker: the right foot and toes are unmarked
    weights = {n: (0.0 if n in ("RHEE", "RTOE") else 1.0) for n in labels}
    foot = marker_match(builtin, capture, weights)
    assert foot.unmarked_bodies == ("calcn_r", "toes_r", "toes_l")
    assert "ankle_angle_r" in foot.unmarked_coordinates
    assert not {"RHEE", "RTOE"} & set(foot.tracked)


def test_marker_check_of_a_capture_with_other_names(builtin) -> None:
    from musclemotion.gui.model_check import marker_match

    capture = dataclasses.replace(synthetic_capture(n_frames=10, n_markers=3),
                                  marker_labels=("A", "B", "C"))
    match = marker_match(builtin, capture)
    assert match.tracked == () and match.unused == ("A", "B", "C")
    assert "do not match" in match.summary() and not match.fits


# --- quality ---------------------------------------------------------------------------
def test_grades_at_their_boundaries() -> None:
    assert grade(0.0199, 0.02) == GREEN
    assert grade(0.02, 0.02) == AMBER and grade(0.0399, 0.02) == AMBER
    assert grade(0.04, 0.02) == RED
    assert grade(float("nan"), 0.02) == "info"


@pytest.fixture(scope="module")
def sample_result():
    from musclemotion.gui.analysis_task import run_analysis
    from musclemotion.io.capture_reader import read_capture

    capture = read_capture(loading.sample_path())
    return run_analysis(capture, SessionInputs(muscles=False), lambda *a: None,
                        CancelToken()).result


def test_marker_and_residual_checks_use_the_results_numbers(sample_result) -> None:
    checks = {c.name: c for c in quality_checks(sample_result)}
    worst_rms = float(np.nanmax(sample_result.ik.rms_error))
    assert checks["Marker RMS"].value.startswith(f"{100 * worst_rms:.1f} cm")
    assert checks["Marker RMS"].grade == grade(worst_rms, 0.02)
    # graded away from the filter's ends (1/6 s of the 6 Hz cut-off), the moment about
    # the pelvis origin
    keep = graded_frames(sample_result)
    t = sample_result.times
    np.testing.assert_array_equal(keep, (t >= t[0] + 1 / 6) & (t <= t[-1] - 1 / 6))
    residual = residual_about_root(sample_result)
    peak = float(np.max(np.linalg.norm(residual[keep, 3:], axis=1)))
    assert checks["Residual force"].value.startswith(f"{peak:.0f} N")
    external = float(np.max(np.linalg.norm(sample_result.ground.measured[:, 3:], axis=1)))
    assert checks["Residual force"].grade == grade(peak, 0.05 * external)
    pelvis = kinematics.body_transforms(sample_result.model, sample_result.kinematics.q)[
        :, sample_result.model.body_index("pelvis"), :3, 3]
    np.testing.assert_allclose(residual[:, :3], sample_result.residual[:, :3]
                               - np.cross(pelvis, sample_result.residual[:, 3:]))
    # the sample has a plate under every stance: green (25 N of 44; 6 N m of 9, measured);
    # all frames would be red (352 N at 0 s, the filter's end)
    assert checks["Residual force"].grade == checks["Residual moment"].grade == GREEN
    assert "peak force there 352 N" in checks["Residual force"].note


def test_graded_frames_leave_the_filter_ends_out_unless_too_short() -> None:
    def fake(seconds, lowpass):
        t = np.arange(int(seconds * 100)) / 100
        return types.SimpleNamespace(times=t, kinematics=types.SimpleNamespace(lowpass_hz=lowpass))

    long = graded_frames(fake(2.0, 5.0))        # 0.2 s left out at each end
    assert np.count_nonzero(~long) == 2 * 20 and long[20] and not long[19]
    assert graded_frames(fake(0.6, 5.0)).all()  # would leave fewer than half
    assert graded_frames(fake(2.0, None)).all()  # not filtered


def test_reserve_check_compares_each_reserve_with_its_joint(sample_result) -> None:
    model = sample_result.model
    knee = model.coordinate_index("knee_angle_r")
    peak_tau = float(np.max(np.abs(sample_result.tau[:, knee])))
    frames = sample_result.times.size
    reserve = np.zeros((frames, 2))
    reserve[frames // 2, 0] = 0.15 * peak_tau           # knee reserve: 15 % of the peak
    reserve[3, 1] = 0.01                                # a residual, not a reserve
    muscles = types.SimpleNamespace(actuator_names=("reserve_knee", "FX"),
                                    actuator_force=reserve)
    result = dataclasses.replace(
        sample_result, muscles=muscles,
        settings=dataclasses.replace(sample_result.settings, actuators=(
            Actuator("reserve_knee", "CoordinateActuator", coordinate="knee_angle_r"),
            Actuator("FX", "PointActuator", body="pelvis"))))
    (check,) = reserve_checks(result)
    assert check.value == "15 % (reserve_knee)" and check.grade == AMBER


# --- 3D geometry helpers ---------------------------------------------------------------
def test_frame_lookup_maps_capture_frames_to_rows() -> None:
    rows = frame_lookup(np.array([0.2, 0.3, 0.4]), n_frames=8, rate_hz=10.0)
    assert rows.tolist() == [-1, -1, 0, 1, 2, -1, -1, -1]
    coarse = frame_lookup(np.array([0.0, 0.2]), n_frames=4, rate_hz=10.0)
    assert coarse.tolist() == [0, 0, 1, -1]               # 0.1 s: the nearer (left) row


def test_support_polygon_outline_closes_and_skips_empty_frames() -> None:
    nan = np.nan
    polygon = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0], [nan, nan, nan]],
                        [[nan] * 3] * 4])
    segments, valid = polygon_segments(polygon)
    assert valid[0].tolist() == [True] * 6 + [False] * 2 and not valid[1].any()
    edges = segments[0][valid[0]].reshape(3, 2, 3)
    np.testing.assert_array_equal(edges[2], [[0, 1, 0], [0, 0, 0]])    # back to the first
    assert np.isfinite(segments).all()


def test_activation_colours_run_from_rest_to_active() -> None:
    colors = activation_colors(np.array([0.0, 1.0, 0.5, np.nan, 2.0]))
    np.testing.assert_allclose(colors[0], MUSCLE_REST)
    np.testing.assert_allclose(colors[1], MUSCLE_ACTIVE)
    np.testing.assert_allclose(colors[2], (MUSCLE_REST + MUSCLE_ACTIVE) / 2, atol=1e-7)
    np.testing.assert_allclose(colors[3], MUSCLE_REST)
    np.testing.assert_allclose(colors[4], MUSCLE_ACTIVE)


# --- motions and tables ----------------------------------------------------------------
def test_motion_file_in_degrees_on_the_file_clock(builtin, tmp_path) -> None:
    from musclemotion.gui.motion import motion_from_file
    from musclemotion.io.storage import Table, write_storage

    names = builtin.coordinate_names
    q = np.tile([c.default for c in builtin.coordinates], (4, 1))
    knee = names.index("knee_angle_r")
    q[:, knee] = [0.1, 0.2, 0.3, 0.4]
    angular = tuple(c.kind == "rotational" for c in builtin.coordinates)
    path = tmp_path / "m.mot"
    write_storage(path, Table(np.array([1.0, 1.01, 1.02, 1.03]), names, q, angular=angular),
                  in_degrees=True)
    motion = motion_from_file(builtin, path, start_time_s=1.0)
    np.testing.assert_allclose(motion.times, [0.0, 0.01, 0.02, 0.03], atol=1e-12)
    # .mot files hold 8 significant digits of degrees
    np.testing.assert_allclose(motion.q[:, knee], q[:, knee], atol=1e-7)
    keep = [i for i, n in enumerate(names) if n != "hip_flexion_l"]
    write_storage(path, Table(np.arange(4) * 0.01, tuple(names[i] for i in keep), q[:, keep]))
    with pytest.raises(DataMismatchError, match="hip_flexion_l"):
        motion_from_file(builtin, path)


def test_result_tables_name_every_column_with_its_unit(sample_result) -> None:
    from musclemotion.gui.export import result_tables

    tables = result_tables(sample_result)
    times, labels, values = tables["kinematics"]
    assert labels[sample_result.model.coordinate_index("pelvis_tx")] == "pelvis_tx (m)"
    assert labels[sample_result.model.coordinate_index("knee_angle_r")] == \
        "knee_angle_r (deg)"
    assert values.shape == (times.size, len(labels))
    _, labels, values = tables["inverse_dynamics"]
    assert "knee_angle_r_moment (N m)" in labels and "pelvis_tx_force (N)" in labels
    np.testing.assert_array_equal(values, sample_result.tau)


def test_usd_of_the_other_motion_needs_one(sample_result) -> None:
    from musclemotion.gui.export import write_usd_motions

    capture = synthetic_capture(n_frames=5)
    with pytest.raises(DataMismatchError, match="no other motion"):
        write_usd_motions(Path("x.usda"), capture, sample_result, None, "both_variants")


# --- opening ---------------------------------------------------------------------------
def test_xml_files_are_told_apart_by_their_first_element(tmp_path) -> None:
    def xml(name: str, body: str) -> Path:
        path = tmp_path / name
        path.write_text(f'<?xml version="1.0"?>\n<OpenSimDocument Version="40000">{body}'
                        "</OpenSimDocument>")
        return path

    assert loading.kind(xml("a.xml", "<ExternalLoads name='x'/>")) == "loads"
    assert loading.kind(xml("b.xml", "<InverseKinematicsTool/>")) == "ik_setup"
    assert loading.kind(xml("c.xml", "<ForceSet name='act'/>")) == "actuators"
    assert loading.kind(xml("d.xml", "<ScaleTool/>")) == "other_setup"
    request = loading.plan_open([tmp_path / "b.xml", tmp_path / "c.xml"])
    assert request.capture is None and not request.reads_ground_reactions
    assert request.inputs == {"ik_setup": tmp_path / "b.xml", "actuators": tmp_path / "c.xml"}
    with pytest.raises(InputFileError, match="not one the app reads"):
        loading.plan_open([tmp_path / "d.xml"])
    session = tmp_path / "s.mmsession"
    session.write_bytes(b"")
    with pytest.raises(InputFileError, match="opens on its own"):
        loading.plan_open([session, tmp_path / "a.xml"])
    assert loading.plan_open([session]).session == session


# --- video -----------------------------------------------------------------------------
def test_video_frames_play_in_real_time_at_most_60_per_second() -> None:
    from musclemotion.gui.video import frame_step, video_size

    assert [frame_step(r) for r in (30, 60, 100, 120, 250)] == [1, 1, 2, 2, 5]
    assert video_size(854, 274) == (1280, 410) and video_size(300, 600) == (640, 1280)


def test_remembered_inputs_drop_files_that_are_gone(tmp_path) -> None:
    from PySide6.QtCore import QSettings

    from musclemotion.gui.settings import AppSettings

    settings = AppSettings(QSettings(str(tmp_path / "s.ini"), QSettings.Format.IniFormat))
    model = tmp_path / "m.osim"
    model.write_text("<OpenSimDocument/>")
    settings.remember_inputs(SessionInputs(model=str(model), ik_setup=tmp_path / "gone.xml",
                                           static_trial=tmp_path / "static.c3d",
                                           lowpass_hz=4.0))
    back = settings.remembered_inputs()
    assert back.model == str(model) and back.ik_setup is None and back.lowpass_hz == 4.0
    assert back.static_trial is None                  # belongs to one capture, not kept
    model.unlink()
    assert settings.remembered_inputs().model == "default"
    assert settings.autosave_path == tmp_path / "autosave.mmsession"
