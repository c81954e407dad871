"""C3D reading and writing, against ezc3d and the files' own parameters.

Reference values come from ezc3d (``ezc3d.c3d(path, extract_forceplat_data=True)`` for the
force platforms, raw points and parameters otherwise) and from the README of
``../shared/reference`` (marker counts, rates, subjects).
"""

from __future__ import annotations

import dataclasses

import ezc3d
import numpy as np
import pytest

from musclemotion.core.capture import AxisConvention
from musclemotion.core.errors import InputFileError
from musclemotion.io.c3d import MODEL_OUTPUT_GROUPS, read_c3d, write_c3d
from musclemotion.sample_data import make_sample, sample_capture_path

REFERENCE_C3D = [
    "walking2.c3d",
    "PiG_Motion3_FF.c3d",
    "PiG_Calibration3_FF.c3d",
    "HC002D06.c3d",
    "HC002D02.c3d",
]


def _labels(params, group="POINT"):
    labels, i = [], 1
    while True:
        key = "LABELS" if i == 1 else f"LABELS{i}"
        if key not in params[group]:
            return labels
        labels += [s.strip() for s in params[group][key]["value"]]
        i += 1


@pytest.fixture(scope="module", params=REFERENCE_C3D)
def reference_c3d(request, reference):
    path = reference / "c3d" / request.param
    return path, read_c3d(path), ezc3d.c3d(str(path), extract_forceplat_data=True)


def test_counts_rates_units_agree_with_ezc3d(reference_c3d):
    path, capture, c3d = reference_c3d
    params = c3d["parameters"]
    points = c3d["data"]["points"]
    header = c3d["header"]["points"]
    assert capture.n_frames == points.shape[2] == header["last_frame"] - header["first_frame"] + 1
    assert capture.rate_hz == params["POINT"]["RATE"]["value"][0]
    assert capture.first_frame == header["first_frame"] + 1
    labels = _labels(params)
    outputs = {s.strip() for g in MODEL_OUTPUT_GROUPS if g in params["POINT"]
               for s in params["POINT"][g]["value"]}
    unlabelled = [x for x in labels if x.startswith("*")]
    assert capture.n_markers == len(labels) - len(outputs & set(labels)) - len(unlabelled)
    assert len(capture.model_outputs) == len(outputs & set(labels))
    assert capture.original_units == params["POINT"]["UNITS"]["value"][0] == "mm"
    # metres from mm, exactly ezc3d's numbers / 1000; NaN where ezc3d says invalid
    index = [labels.index(x) for x in capture.marker_labels]
    expected = np.transpose(points[:3, index, :], (2, 1, 0)) / 1000.0
    np.testing.assert_allclose(capture.markers, expected, rtol=1e-12, equal_nan=True)
    residual = c3d["data"]["meta_points"]["residuals"][0][index].T
    assert np.isnan(capture.markers[residual < 0]).all()
    assert capture.axes.up == "Z"


def test_facts_from_the_reference_readme(reference):
    # README of ../shared/reference: walking2 44 markers 250 Hz 2 plates; PiG_Motion3_FF
    # 52 markers 100 Hz 3 plates (74 kg, 1.76 m); HC002D06 100 Hz 2 plates (32.1 kg, 1.45 m)
    walking = read_c3d(reference / "c3d" / "walking2.c3d")
    assert (walking.n_markers, walking.rate_hz, len(walking.force_plates)) == (44, 250.0, 2)
    assert walking.force_plates[0].rate_hz == 2000.0
    pig = read_c3d(reference / "c3d" / "PiG_Motion3_FF.c3d")
    assert (pig.n_markers, pig.rate_hz, len(pig.force_plates)) == (52, 100.0, 3)
    assert pig.subject.mass_kg == pytest.approx(74.0)
    assert pig.subject.height_m == pytest.approx(1.76)
    assert pig.model_output_units["ANGLES"] == "deg"
    assert sum(k == "ANGLES" for k in pig.model_output_kinds.values()) == 12
    static = read_c3d(reference / "c3d" / "PiG_Calibration3_FF.c3d")
    assert static.n_markers == 52 and static.force_plates == ()
    child = read_c3d(reference / "c3d" / "HC002D06.c3d")
    assert (child.rate_hz, len(child.force_plates)) == (100.0, 2)
    assert child.subject.mass_kg == pytest.approx(32.1, abs=1e-4)
    assert child.subject.height_m == pytest.approx(1.45)
    assert walking.subject.mass_kg is None and walking.subject.height_m is None


def test_force_plates_agree_with_ezc3d(reference_c3d):
    # ezc3d gives force and moment in the lab at the plate's surface centre, COP and Tz;
    # we give the ground reaction's moment about the lab origin: M = M_c + c x F.
    path, capture, c3d = reference_c3d
    platforms = c3d["data"]["platform"]
    assert len(capture.force_plates) == len(platforms)
    for plate, ez in zip(capture.force_plates, platforms, strict=True):
        assert ez["unit_force"] == "N" and ez["unit_moment"] == "Nmm"
        force = ez["force"].T
        centre = ez["corners"].T.mean(axis=0) / 1000.0
        moment = ez["moment"].T / 1000.0 + np.cross(centre, force)
        np.testing.assert_allclose(plate.force, force, atol=1e-9)
        np.testing.assert_allclose(plate.moment, moment, atol=1e-9)
        np.testing.assert_allclose(plate.corners, ez["corners"].T / 1000.0, atol=1e-12)
        loaded = plate.force[:, 2] >= 20.0
        np.testing.assert_allclose(plate.cop[loaded], ez["center_of_pressure"].T[loaded] / 1000,
                                   atol=1e-9)
        np.testing.assert_allclose(plate.free_torque[loaded], ez["Tz"].T[loaded] / 1000,
                                   atol=1e-9)
        assert np.isnan(plate.cop[~loaded]).all() and np.all(plate.free_torque[~loaded] == 0)
        assert plate.rate_hz == c3d["header"]["analogs"]["frame_rate"]


def test_cop_lies_on_the_plate(reference_c3d):
    # Where the plate carries more than 300 N the COP is on its surface and inside its
    # corners to within 2 mm (measured: 0 mm outside on every plate; walking2's second
    # plate, a treadmill belt, goes 17 mm outside at 200 N and 40 mm at 100 N).
    _, capture, _ = reference_c3d
    for plate in capture.force_plates:
        loaded = plate.force[:, 2] > 300.0
        if not loaded.any():
            continue
        cop = plate.cop[loaded]
        low, high = plate.corners.min(axis=0), plate.corners.max(axis=0)
        assert np.all(cop[:, :2] > low[:2] - 0.002) and np.all(cop[:, :2] < high[:2] + 0.002)
        np.testing.assert_allclose(cop[:, 2], plate.corners[:, 2].mean(), atol=1e-9)
        # the ground reaction is upward: vertical force positive when loaded
        assert np.nanmax(plate.force[:, 2]) > 200


def test_events_are_on_the_capture_clock(reference):
    path = reference / "c3d" / "PiG_Motion3_FF.c3d"
    capture = read_c3d(path)
    params = ezc3d.c3d(str(path))["parameters"]["EVENT"]
    assert len(capture.events) == params["USED"]["value"][0] == 12
    assert {e.label for e in capture.events} == {"Foot Strike", "Foot Off"}
    assert {e.context for e in capture.events} == {"Left", "Right"}
    file_times = sorted(60 * params["TIMES"]["value"][0] + params["TIMES"]["value"][1])
    shifted = sorted(e.time_s + capture.start_time_s for e in capture.events)
    np.testing.assert_allclose(shifted, file_times, atol=1e-6)  # float32 in the file
    assert capture.start_time_s == pytest.approx((725 - 1) / 100.0)
    assert all(0 <= e.time_s < capture.duration_s for e in capture.events)


def test_sample_reads_back_what_the_generator_made():
    # make_sample builds the capture (truth); the file stores float32 mm / N / N mm.
    truth = make_sample.build_capture()
    capture = read_c3d(sample_capture_path())
    assert capture.marker_labels == truth.marker_labels
    np.testing.assert_allclose(capture.markers, truth.markers, atol=1e-6, equal_nan=True)
    assert [(e.label, e.context) for e in capture.events] == [
        (e.label, e.context) for e in truth.events
    ]
    np.testing.assert_allclose([e.time_s for e in capture.events],
                               [e.time_s for e in truth.events], atol=1e-6)  # float32 s
    assert capture.subject.mass_kg == 70.0 and capture.subject.height_m == pytest.approx(1.75)
    assert capture.axes == AxisConvention("Z", "X")
    for got, want in zip(capture.force_plates, truth.force_plates, strict=True):
        np.testing.assert_allclose(got.force, want.force, atol=1e-3)  # N
        np.testing.assert_allclose(got.moment, want.moment, atol=5e-3)  # N m
        np.testing.assert_allclose(got.cop, want.cop, atol=1e-5, equal_nan=True)  # m
        np.testing.assert_allclose(got.free_torque, want.free_torque, atol=1e-3)
        np.testing.assert_allclose(got.corners, want.corners, atol=1e-6)
    # Newton: the plates (one under every stance) carry m (g + a_com) at every sample
    total = sum(plate.force for plate in capture.force_plates)
    t = capture.force_plates[0].times
    p = make_sample.GaitParameters()
    expected = p.mass_kg * (make_sample.com_acceleration(t, p)[:, 2] + make_sample.GRAVITY)
    np.testing.assert_allclose(total[:, 2], expected, rtol=1e-6)


def test_write_then_read_keeps_everything(reference, tmp_path):
    source = read_c3d(reference / "c3d" / "PiG_Motion3_FF.c3d")
    out = tmp_path / "copy.c3d"
    write_c3d(out, source)
    copy = read_c3d(out)
    assert copy.marker_labels == source.marker_labels
    np.testing.assert_array_equal(copy.markers, source.markers)
    assert copy.model_output_kinds == source.model_output_kinds
    assert copy.model_output_units == source.model_output_units
    assert set(copy.unlabelled_points) == set(source.unlabelled_points)
    assert copy.first_frame == source.first_frame
    assert [(e.label, e.context) for e in copy.events] == [
        (e.label, e.context) for e in source.events
    ]
    np.testing.assert_allclose([e.time_s for e in copy.events],
                               [e.time_s for e in source.events], atol=1e-6)
    assert copy.subject == source.subject
    for a, b in zip(copy.force_plates, source.force_plates, strict=True):
        np.testing.assert_allclose(a.force, b.force, atol=1e-3)
        np.testing.assert_allclose(a.moment, b.moment, atol=1e-2)
        np.testing.assert_allclose(a.cop, b.cop, atol=1e-6, equal_nan=True)


def test_more_than_65535_frames(tmp_path):
    # POINT:FRAMES and the header's last frame are 16-bit; write 70,000 frames with ezc3d
    # (through write_c3d, which adds TRIAL:ACTUAL_*_FIELD and POINT:LONG_FRAMES) and read
    # them all back.
    n = 70_000
    rng = np.random.default_rng(5)
    markers = rng.uniform(-1, 1, size=(n, 2, 3))
    markers[66_000:66_010, 1] = np.nan
    capture = dataclasses.replace(
        make_sample.build_capture(), markers=markers, marker_labels=("A", "B"),
        force_plates=(), events=(),
    )
    out = tmp_path / "long.c3d"
    write_c3d(out, capture)
    raw = ezc3d.c3d(str(out))
    assert raw["parameters"]["POINT"]["FRAMES"]["value"][0] == 0xFFFF  # saturated
    again = read_c3d(out)
    assert again.n_frames == n
    np.testing.assert_allclose(again.markers, markers, atol=1e-6, equal_nan=True)  # float32
    assert np.isnan(again.markers[66_000:66_010, 1]).all()


def _file_with_plate(path, plate_type, channels, origin, cal=None, point_units="mm",
                     poly=None):
    """A C3D written with ezc3d directly: one plate of any type, 2 frames per 10 samples."""
    n_sub, n_frames = 10, 20
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ["M1"]
    c3d["parameters"]["POINT"]["UNITS"]["value"] = [point_units]
    pts = np.ones((4, 1, n_frames))
    pts[:3] = 100.0
    c3d["data"]["points"] = pts
    k = channels.shape[1]
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = [100.0 * n_sub]
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = [f"ch{i}" for i in range(k)]
    units = {1: ["N", "N", "N", "mm", "mm", "Nmm"], 2: ["N"] * 3 + ["Nmm"] * 3,
             3: ["N"] * 8, 4: ["N"] * 3 + ["Nmm"] * 3}[plate_type]
    c3d["parameters"]["ANALOG"]["UNITS"]["value"] = units
    c3d["data"]["analogs"] = channels[: n_sub * n_frames].T[None]
    from musclemotion.io.c3d import _int_parameter

    _int_parameter(c3d, "FORCE_PLATFORM", "USED", [1])
    _int_parameter(c3d, "FORCE_PLATFORM", "TYPE", [plate_type])
    _int_parameter(c3d, "FORCE_PLATFORM", "CHANNEL", np.arange(1, k + 1).reshape(k, 1))
    corners = np.array([[500.0, 0, 0], [0, 0, 0], [0, 400, 0], [500, 400, 0]]).T  # z up
    c3d.add_parameter("FORCE_PLATFORM", "CORNERS", corners[:, :, None])
    c3d.add_parameter("FORCE_PLATFORM", "ORIGIN", np.asarray(origin, float).reshape(3, 1))
    if cal is not None:
        c3d.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", cal[:, :, None])
    if poly is not None:
        c3d.add_parameter("FORCE_PLATFORM", "FPCOPPOLY", np.asarray(poly, float))
    c3d.write(str(path))


@pytest.mark.parametrize("plate_type", [1, 2, 3, 4])
def test_plate_types_1_to_4_match_ezc3d(plate_type, tmp_path):
    # Plates whose z axis points up (corners listed counter-clockwise), random channels
    # with a strong vertical load; our reaction must be ezc3d's with the moment moved to the
    # lab origin, whatever the type.
    rng = np.random.default_rng(plate_type)
    n = 200
    if plate_type == 1:
        channels = np.column_stack([rng.normal(0, 20, n), rng.normal(0, 20, n),
                                    rng.uniform(300, 800, n), rng.uniform(-100, 100, n),
                                    rng.uniform(-100, 100, n), rng.normal(0, 500, n)])
        origin, cal = [0.0, 0.0, -40.0], None
    elif plate_type == 3:
        channels = np.column_stack([rng.normal(0, 10, (n, 4)), rng.uniform(50, 200, (n, 4))])
        origin, cal = [120.0, 200.0, -45.0], None
    else:
        channels = np.column_stack([rng.normal(0, 20, n), rng.normal(0, 20, n),
                                    rng.uniform(300, 800, n), rng.normal(0, 2e4, (n, 3))])
        origin = [1.0, -2.0, 40.0]
        cal = np.eye(6) + 0.05 * rng.normal(size=(6, 6)) if plate_type == 4 else None
    path = tmp_path / f"type{plate_type}.c3d"
    _file_with_plate(path, plate_type, channels, origin, cal)
    ours = read_c3d(path).force_plates[0]
    ez = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"][0]
    sign = 1.0 if np.sum(ez["force"][2]) >= 0 else -1.0
    force = sign * ez["force"].T
    centre = ez["corners"].T.mean(axis=0) / 1000.0
    moment = sign * (ez["moment"].T / 1000.0 + np.cross(centre, ez["force"].T))
    np.testing.assert_allclose(ours.force, force, rtol=1e-6, atol=1e-6)
    loaded = ours.force[:, 2] >= 20
    assert loaded.any()
    np.testing.assert_allclose(ours.cop[loaded], ez["center_of_pressure"].T[loaded] / 1000,
                               atol=1e-7)
    # our moment is that of the reaction, consistent with its COP and free torque
    np.testing.assert_allclose(
        ours.moment[loaded], np.cross(ours.cop[loaded], ours.force[loaded])
        + ours.free_torque[loaded], rtol=1e-9, atol=1e-9,
    )
    if plate_type != 1:
        # ezc3d's type-1 moment is F x r - Tz, the opposite of the wrench's moment
        # (r x F + Tz) that it gives for the other types; types 2-4 must match it.
        np.testing.assert_allclose(ours.moment, moment, rtol=1e-6, atol=1e-6)
    assert ours.plate_type == plate_type


def test_kistler_cop_correction_matches_ezc3d(tmp_path):
    # Type 3 with FORCE_PLATFORM:FPCOPPOLY (Kistler's COP correction polynomial): the COP
    # and the free torque about the vertical agree with ezc3d's.
    rng = np.random.default_rng(7)
    channels = np.column_stack([rng.normal(0, 10, (200, 4)), rng.uniform(50, 200, (200, 4))])
    # coefficients for mm, of the size that moves the COP by a few mm
    poly = [1e-15, -2e-11, 1e-7, 2e-11, -1e-7, 0.02, -1e-15, 1e-11, -2e-7, 1e-11, 1e-7, -0.01]
    path = tmp_path / "kistler.c3d"
    _file_with_plate(path, 3, channels, [120.0, 200.0, -45.0], poly=poly)
    ours = read_c3d(path).force_plates[0]
    ez = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"][0]
    loaded = ours.force[:, 2] >= 20
    np.testing.assert_allclose(ours.cop[loaded], ez["center_of_pressure"].T[loaded] / 1000,
                               atol=1e-9)
    plain = tmp_path / "plain.c3d"
    _file_with_plate(plain, 3, channels, [120.0, 200.0, -45.0])
    assert np.max(np.abs(read_c3d(plain).force_plates[0].cop - ours.cop)) > 1e-4  # it acts
    sign = 1.0 if np.sum(ez["force"][2]) >= 0 else -1.0
    np.testing.assert_allclose(ours.free_torque[loaded, 2], sign * ez["Tz"][2, loaded] / 1000,
                               atol=1e-9)


@pytest.mark.parametrize("unit, factor", [("m", 1.0), ("cm", 0.01), ("mm", 0.001)])
def test_point_units(unit, factor, tmp_path):
    path = tmp_path / f"{unit}.c3d"
    _file_with_plate(path, 2, np.tile([0, 0, 500.0, 0, 0, 0], (200, 1)), [0, 0, 40.0],
                     point_units=unit)
    capture = read_c3d(path)
    assert capture.original_units == unit
    np.testing.assert_allclose(capture.markers[0, 0], [100 * factor] * 3, rtol=1e-7)


def test_zero_coordinates_are_missing(tmp_path):
    capture = make_sample.build_capture()
    markers = capture.markers.copy()
    markers[10:12, 0] = 0.0  # how masked points are stored
    out = tmp_path / "masked.c3d"
    write_c3d(out, dataclasses.replace(capture, markers=markers))
    again = read_c3d(out)
    assert np.isnan(again.markers[10:12, 0]).all()
    assert np.isfinite(again.markers[12, 0]).all()


def test_unreadable_files_raise_input_file_error(tmp_path):
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(2000))
    with pytest.raises(InputFileError, match="not a C3D file"):
        read_c3d(bad)
    short = tmp_path / "short.c3d"
    short.write_bytes(sample_capture_path().read_bytes()[:40_000])
    with pytest.raises(InputFileError, match="truncated"):
        read_c3d(short)
