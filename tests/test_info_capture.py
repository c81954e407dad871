"""``musclemotion info FILE --json`` on captures and tables, through the real console script.

Reference values: ezc3d's numbers for C3D files, the header lines of TRC and .mot files,
the generator's parameters for the synthetic sample.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import ezc3d
import pytest

from musclemotion.cli.info_capture import describe_capture
from musclemotion.sample_data import sample_capture_path

SCRIPT = shutil.which("musclemotion", path=str(Path(sys.executable).parent))


def _info(path, *extra):
    assert SCRIPT, "the musclemotion console script is not installed beside this Python"
    result = subprocess.run([SCRIPT, "info", str(path), *extra], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return result


def test_sample_json():
    info = json.loads(_info(sample_capture_path(), "--json").stdout)
    assert info["kind"] == "capture" and info["format"] == "c3d"
    assert (info["frames"], info["rate_hz"], info["duration_s"]) == (350, 100.0, 3.5)
    assert info["markers"] == len(info["marker_labels"]) == 39
    assert info["model_outputs"] == 0
    assert info["force_plates"] == 8  # one under every stance (make_sample.plate_steps)
    assert info["gaps"] == {"RFIN": 6, "LBHD": 14}  # put there by make_sample
    assert info["subject"]["mass_kg"] == 70.0 and info["subject"]["height_m"] == pytest.approx(1.75)
    assert info["axes"] == {"up": "Z", "forward": "X"}
    assert info["units"] == "mm"
    first = info["events"][0]
    assert set(first) >= {"label", "context", "time_s"}
    assert (first["label"], first["context"], first["time_s"]) == ("Foot Strike", "Left", 0.25)
    assert len(info["events"]) == 13


def test_reference_c3d_json(reference):
    path = reference / "c3d" / "PiG_Motion3_FF.c3d"
    info = json.loads(_info(path, "--json").stdout)
    c3d = ezc3d.c3d(str(path))
    assert info["frames"] == c3d["data"]["points"].shape[2] == 293
    assert info["rate_hz"] == c3d["parameters"]["POINT"]["RATE"]["value"][0] == 100.0
    assert info["markers"] == 52  # README of the reference folder
    assert info["model_outputs"] == 36  # 12 angles, 10 forces, 8 moments, 6 powers
    assert info["unlabelled"] == 9
    assert info["force_plates"] == 3
    assert info["subject"] == {"mass_kg": 74.0, "height_m": 1.76, "name": "flatFoot"}
    assert len(info["events"]) == 12
    # Vicon's event times count from the recording's start; here they are on the capture's
    # clock, and their frame is the file's frame number: 7.85 s -> frame 786.
    strike = next(e for e in info["events"] if e["label"] == "Foot Strike"
                  and e["context"] == "Left")
    assert strike["frame"] == 786 and strike["time_s"] == pytest.approx(7.85 - 7.24)


def test_trc_and_table(reference):
    folder = reference / "gait2354_walk"
    info = json.loads(_info(folder / "subject01_walk1.trc", "--json").stdout)
    assert (info["format"], info["frames"], info["markers"], info["rate_hz"]) == (
        "trc", 151, 41, 60.0)
    assert info["units"] == "mm" and info["axes"] == {"up": "Y", "forward": "X"}
    assert info["subject"] is None and info["gaps"] == {} and info["force_plates"] == 0
    table = json.loads(_info(folder / "subject01_walk1_grf.mot", "--json").stdout)
    assert table["kind"] == "table"
    assert (table["columns"], table["rows"], table["in_degrees"]) == (19, 1501, True)
    assert table["rate_hz"] == pytest.approx(600.0)
    text = _info(folder / "subject01_walk1.trc").stdout
    assert "markers: 41" in text


@pytest.mark.parametrize("relative", [
    "c3d/walking2.c3d", "c3d/PiG_Calibration3_FF.c3d", "c3d/HC002D06.c3d", "c3d/HC002D02.c3d",
    "gait2354_walk/subject01_static.trc", "gait2392_walk/subject01_walk1.trc",
    "squat_subject4/squats1.trc", "squat_subject4/static1.trc",
    "squat_subject4/squats1_grf.mot", "squat_subject4/static1_grf.mot",
    "gait2392_walk/subject01_walk1_grf.mot",
])
def test_every_reference_file_is_described(reference, relative):
    path = reference / relative
    info = describe_capture(path)
    json.dumps(info, allow_nan=False)  # what --json prints: no NaN anywhere
    if path.suffix == ".c3d":
        c3d = ezc3d.c3d(str(path))
        assert info["frames"] == c3d["data"]["points"].shape[2]
        assert info["rate_hz"] == c3d["parameters"]["POINT"]["RATE"]["value"][0]
        assert info["force_plates"] == c3d["parameters"]["FORCE_PLATFORM"]["USED"]["value"][0]
    elif path.suffix == ".trc":
        keys, values = path.read_text().splitlines()[1:3]
        header = dict(zip(keys.split("\t"), values.split("\t"), strict=False))
        assert info["frames"] == int(header["NumFrames"])
        assert info["markers"] == int(header["NumMarkers"])
        assert info["units"] == header["Units"]
    else:
        lines = path.read_text().splitlines()
        header = dict(line.split("=", 1) for line in lines[:6] if "=" in line)
        assert info["rows"] == int(header["nRows"]) and info["columns"] == int(header["nColumns"])
