"""``musclemotion batch``: studies as folders and tables, failures, re-runs, parallel runs.

Studies are built in ``tmp_path`` from copies of the reference walking trials
(``gait2354_walk``, ``gait2392_walk``: OpenSim's subject01, 151 frames at 60 Hz, with GRF,
ExternalLoads, scaled model and IK setup) and of the project's own sample capture.

Expected values of the study table: OpenSim 4.6's results on the same trials
(``opensim_4.6/ik_marker_errors.sto``, ``opensim_4.6/id.sto``). Tolerances: mean marker
RMS within 1 mm (as the IK reference test); peak sagittal hip/knee/ankle moments within
2 % (this project's ID of this project's IK; the largest difference seen is 0.5 %, the
left knee of gait2392).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from musclemotion.cli.main import main
from musclemotion.core.errors import InputFileError, MuscleMotionError
from musclemotion.core.progress import CancelToken
from musclemotion.io.batch import (
    HASH_FILE,
    PEAK_MOMENTS,
    read_study_summary,
    run_trial,
    trial_hash,
)
from musclemotion.io.batch_parallel import run_study
from musclemotion.io.study import (
    Trial,
    TrialSettings,
    folder_name,
    folder_trial,
    parse_settings,
    read_study,
)
from musclemotion.sample_data import sample_capture_path

RMS_ATOL = 1e-3  # m
MOMENT_RTOL = 0.02
WALK_FILES = ("subject01_walk1.trc", "subject01_walk1_grf.mot", "subject01_walk1_grf.xml",
              "subject01_simbody.osim", "setup_IK.xml")


def _walk_folder(reference, name: str, target):
    """A trial folder with copies of a reference walking trial's files."""
    target.mkdir(parents=True)
    for f in WALK_FILES:
        shutil.copy(reference / name / f, target / f)
    return target


def _opensim(reference, name: str) -> dict:
    from musclemotion.io.storage import read_storage

    folder = reference / name / "opensim_4.6"
    errors = read_storage(folder / "ik_marker_errors.sto")
    moments = read_storage(folder / "id.sto")
    return {"rms": float(np.mean(errors.column("marker_error_RMS"))),
            "peaks": {m: float(np.abs(moments.column(m)).max()) for m in PEAK_MOMENTS}}


def _rows(out) -> dict:
    return {r["trial"]: r for r in read_study_summary(out / "study_summary.csv")}


@pytest.fixture()
def walk_study(reference, tmp_path):
    """A study folder: the two walking trials and a trial whose model file is cut short."""
    study = tmp_path / "study"
    _walk_folder(reference, "gait2354_walk", study / "s01_gait2354")
    _walk_folder(reference, "gait2392_walk", study / "s01_gait2392")
    broken = _walk_folder(reference, "gait2354_walk", study / "s02_broken")
    text = (broken / "subject01_simbody.osim").read_text(encoding="utf-8")
    (broken / "subject01_simbody.osim").write_text(text[: len(text) // 3], encoding="utf-8")
    return study


def test_folder_study_two_workers(walk_study, reference, tmp_path, capsys):
    """Two local worker processes; the broken trial fails with its message, the rest run
    and match OpenSim."""
    out = tmp_path / "out"
    status = main(["batch", str(walk_study), "--out", str(out), "--workers", "2",
                   "--no-muscles", "--quiet"])
    assert status == 1  # one trial failed
    rows = _rows(out)
    assert list(rows) == ["s01_gait2354", "s01_gait2392", "s02_broken"]
    broken = rows["s02_broken"]
    assert broken["status"] == "failed"
    assert "subject01_simbody.osim" in broken["message"] and "XML" in broken["message"]
    assert (out / "s02_broken" / "error.txt").is_file()
    assert "s02_broken: failed" in capsys.readouterr().err
    for trial, name in (("s01_gait2354", "gait2354_walk"), ("s01_gait2392", "gait2392_walk")):
        row, expected = rows[trial], _opensim(reference, name)
        assert row["status"] == "ok", row["message"]
        assert int(row["frames"]) == 151
        assert row["ground_reactions"] == "external_loads"
        assert abs(float(row["marker_rms_mean_m"]) - expected["rms"]) < RMS_ATOL
        for moment, peak in expected["peaks"].items():
            np.testing.assert_allclose(float(row[f"peak_{moment}_nm"]), peak,
                                       rtol=MOMENT_RTOL, err_msg=f"{trial} {moment}")
        assert float(row["run_time_s"]) > 0
        folder = out / trial
        for f in ("kinematics.mot", "inverse_dynamics.sto", "summary.json", HASH_FILE):
            assert (folder / f).is_file(), f
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["trial"] == trial and summary["settings"]["muscles"] is False


def test_rerun_skips_unchanged_trials(walk_study, tmp_path):
    """A re-run skips trials whose inputs and settings did not change (a touched or
    renamed file is unchanged), runs a trial whose settings or file contents changed, and
    tries the failed one again."""
    out = tmp_path / "out"
    args = ["batch", str(walk_study), "--out", str(out), "--workers", "1", "--no-muscles",
            "--quiet"]
    assert main(args) == 1
    first = _rows(out)
    stamp = (out / "s01_gait2354" / "kinematics.mot").stat().st_mtime_ns

    trc = walk_study / "s01_gait2354" / "subject01_walk1.trc"
    trc.rename(trc.with_name("walk.trc"))  # same bytes, another name
    (walk_study / "s01_gait2392" / "settings.txt").write_text("end = 1.5\n")
    assert main(args) == 1
    second = _rows(out)
    assert second["s01_gait2354"]["status"] == "unchanged"
    assert second["s01_gait2354"]["marker_rms_mean_m"] == first["s01_gait2354"][
        "marker_rms_mean_m"]
    assert (out / "s01_gait2354" / "kinematics.mot").stat().st_mtime_ns == stamp
    assert second["s01_gait2392"]["status"] == "ok"
    assert int(second["s01_gait2392"]["frames"]) == 91  # 0-1.5 s at 60 Hz
    assert second["s02_broken"]["status"] == "failed"

    mot = walk_study / "s01_gait2354" / "subject01_walk1_grf.mot"
    mot.write_text(mot.read_text().replace("\n", "\r\n"))  # other bytes: runs again
    assert main(args + ["--force"]) == 1
    third = _rows(out)
    assert third["s01_gait2354"]["status"] == "ok"
    assert third["s01_gait2392"]["status"] == "ok"  # --force


def test_static_trial_scales_the_generic_model(reference, tmp_path):
    """A trial folder with the generic gait2354 model, the static trial and its Scale
    setup: the model is scaled first (mass 72.6 kg, as the setup's subject), and the walk
    fits within 2 mm of OpenSim's IK on OpenSim's own scaled model (scaled here, not by
    OpenSim; measured 0.6 mm apart)."""
    walk = reference / "gait2354_walk"
    trial = tmp_path / "study" / "scaled"
    trial.mkdir(parents=True)
    for f in ("subject01_walk1.trc", "subject01_static.trc", "subject01_walk1_grf.mot",
              "subject01_walk1_grf.xml", "gait2354_simbody.osim", "subject01_Setup_Scale.xml",
              "gait2354_Scale_MarkerSet.xml", "setup_IK.xml"):
        shutil.copy(walk / f, trial / f)
    found = folder_trial(trial, TrialSettings())
    assert (found.static.name, found.scale_setup.name) == (
        "subject01_static.trc", "subject01_Setup_Scale.xml")
    out = tmp_path / "out"
    assert main(["batch", str(tmp_path / "study"), "--out", str(out), "--workers", "1",
                 "--no-muscles", "--quiet"]) == 0
    row = _rows(out)["scaled"]
    assert row["status"] == "ok", row["message"]
    assert abs(float(row["marker_rms_mean_m"]) - _opensim(reference, "gait2354_walk")["rms"]
               ) < 2e-3
    scaling = json.loads((out / "scaled" / "summary.json").read_text())["scaling"]
    assert scaling["mass_kg"] == pytest.approx(72.6, abs=1e-9)


def test_study_table(reference, tmp_path):
    """A CSV study table: relative paths, per-trial settings, the built-in model for the
    sample capture, and two bad rows that fail with their message."""
    walk = reference / "gait2354_walk"
    data = tmp_path / "data"
    data.mkdir()
    for f in WALK_FILES:
        shutil.copy(walk / f, data / f)
    shutil.copy(sample_capture_path(), data / "sample_walk.c3d")
    table = tmp_path / "study.csv"
    table.write_text(
        "Trial,Capture,Model,GRF,External Loads,IK setup,Settings\n"
        "# a comment line\n"
        "walk,data/subject01_walk1.trc,data/subject01_simbody.osim,data/subject01_walk1_grf.mot,"
        "data/subject01_walk1_grf.xml,data/setup_IK.xml,start=0.5; end=1.5\n"
        "sample,data/sample_walk.c3d,default,,,,start=1.4; end=1.7; muscles=no\n"
        "missing,data/nowhere.trc,,,,,\n"
        "typo,data/sample_walk.c3d,,,,,strat=1\n",
        encoding="utf-8")
    out = tmp_path / "out"
    assert main(["batch", str(table), "--out", str(out), "--workers", "1", "--no-muscles",
                 "--quiet"]) == 1
    rows = _rows(out)
    assert [r["status"] for r in rows.values()] == ["ok", "ok", "failed", "failed"]
    assert int(rows["walk"]["frames"]) == 61  # 0.5-1.5 s at 60 Hz
    assert rows["sample"]["model"] == "default" and int(rows["sample"]["frames"]) == 31
    assert rows["sample"]["ground_reactions"] == "force_plates"
    assert "nowhere.trc" in rows["missing"]["message"]
    assert "unknown setting 'strat'" in rows["typo"]["message"]


def test_local_dask_cluster(walk_study, tmp_path):
    """The same study on a Dask cluster (loopback only; threads, for speed)."""
    distributed = pytest.importorskip("dask.distributed")
    out = tmp_path / "out"
    with distributed.LocalCluster(processes=False, n_workers=2, threads_per_worker=1,
                                  host="127.0.0.1", protocol="tcp://",
                                  dashboard_address=None) as cluster:
        status = main(["batch", str(walk_study), "--out", str(out), "--scheduler",
                       cluster.scheduler_address, "--no-muscles", "--quiet"])
    assert status == 1
    rows = _rows(out)
    assert [rows[t]["status"] for t in sorted(rows)] == ["ok", "ok", "failed"]
    assert int(rows["s01_gait2392"]["frames"]) == 151


def test_cancel_stops_the_remaining_trials(tmp_path):
    """A cancel after the first trial: the others are recorded as cancelled."""
    capture = tmp_path / "sample_walk.c3d"
    shutil.copy(sample_capture_path(), capture)
    settings = TrialSettings(start_s=1.0, end_s=1.2, muscles=False)
    trials = [Trial(name=f"t{i}", capture=capture, settings=settings) for i in range(3)]
    token = CancelToken()
    seen = []

    def progress(done, total, stage):
        seen.append(stage)
        if done:  # after the first trial (done=0 announces the start)
            token.cancel()

    run = run_study(trials, tmp_path / "out", workers=1, progress=progress, cancel=token)
    assert run.cancelled
    assert [r["status"] for r in run.rows] == ["ok", "cancelled", "cancelled"]
    assert seen == ["starting", "t0: ok"]
    assert not (tmp_path / "out" / "t1").exists()


def test_trial_hash_follows_contents_and_settings(tmp_path):
    capture = tmp_path / "a.c3d"
    shutil.copy(sample_capture_path(), capture)
    trial = Trial(name="a", capture=capture)
    base = trial_hash(trial)
    copy = tmp_path / "b.c3d"
    shutil.copy(capture, copy)
    assert trial_hash(Trial(name="b", capture=copy)) == base
    assert trial_hash(Trial(name="a", capture=capture, model="child")) != base
    assert trial_hash(Trial(name="a", capture=capture,
                            settings=TrialSettings(lowpass_hz=None))) != base
    data = bytearray(capture.read_bytes())
    data[-1] ^= 1
    capture.write_bytes(bytes(data))
    assert trial_hash(trial) != base
    with pytest.raises(InputFileError, match="file not found"):
        trial_hash(Trial(name="x", capture=tmp_path / "none.c3d"))


def test_run_trial_reports_a_problem_of_the_study(tmp_path):
    row = run_trial(Trial(name="odd/name", capture=None, problem="no capture here"), tmp_path)
    assert row["status"] == "failed" and row["message"] == "no capture here"
    assert row["output"] == "odd_name" == folder_name("odd/name")
    assert (tmp_path / "odd_name" / "error.txt").read_text().startswith("odd/name: no capture")


def test_parse_settings():
    s = parse_settings("start=0.5; end=2 ; lowpass=0; muscles=no; criterion=activation; "
                       "exponent=3; max_gap=4", TrialSettings())
    assert s == TrialSettings(start_s=0.5, end_s=2.0, lowpass_hz=None, criterion="activation",
                              exponent=3.0, muscles=False, max_gap_frames=4)
    assert parse_settings("", TrialSettings(exponent=3)).exponent == 3
    for bad, message in (("start", "not key=value"), ("speed=2", "unknown setting"),
                         ("lowpass=-1", "not valid"), ("muscles=maybe", "not valid"),
                         ("start=2; end=1", "not after")):
        with pytest.raises(MuscleMotionError, match=message):
            parse_settings(bad, TrialSettings())


def test_folder_discovery(tmp_path):
    """Files found by extension and XML root element; ambiguities become the trial's
    problem; the output folder inside the study is not a trial."""
    trial = tmp_path / "study" / "t1"
    trial.mkdir(parents=True)
    for name in ("walk.trc", "static_pose.trc", "walk_grf.mot", "static_pose_grf.mot",
                 "model.osim", "notes.txt"):
        (trial / name).write_text("x")
    (trial / "loads.xml").write_text("<OpenSimDocument><ExternalLoads/></OpenSimDocument>")
    (trial / "ik.xml").write_text("<OpenSimDocument><InverseKinematicsTool/>"
                                  "</OpenSimDocument>")
    (trial / "id.xml").write_text("<OpenSimDocument><InverseDynamicsTool/></OpenSimDocument>")
    (trial / "settings.txt").write_text("start = 0.2\nmuscles = no\n")
    found = folder_trial(trial, TrialSettings())
    assert found.problem is None
    assert (found.capture.name, found.static.name, found.grf.name) == (
        "walk.trc", "static_pose.trc", "walk_grf.mot")
    assert Path(found.model).name == "model.osim"
    assert found.external_loads.name == "loads.xml" and found.ik_setup.name == "ik.xml"
    assert found.settings.start_s == 0.2 and found.settings.muscles is False

    (trial / "run2.trc").write_text("x")
    assert "2 capture files (run2.trc, walk.trc)" in folder_trial(trial, TrialSettings()).problem
    (tmp_path / "study" / "out").mkdir()
    (tmp_path / "study" / ".hidden").mkdir()
    trials = read_study(tmp_path / "study", exclude=tmp_path / "study" / "out")
    assert [t.name for t in trials] == ["t1"]


def test_bad_studies_are_one_line_errors(tmp_path, capsys):
    table = tmp_path / "study.csv"
    table.write_text("trial,capture,speed\na,a.c3d,1\n")
    assert main(["batch", str(table), "--out", str(tmp_path / "out")]) == 2
    assert "unknown column 'speed'" in capsys.readouterr().err
    table.write_text("trial,capture\na,a.c3d\nA,b.c3d\n")
    assert main(["batch", str(table), "--out", str(tmp_path / "out")]) == 2
    assert "share the result folder" in capsys.readouterr().err
    assert main(["batch", str(tmp_path / "none"), "--out", str(tmp_path / "out")]) == 2
    assert "no such study" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["batch", str(tmp_path / "empty"), "--out", str(tmp_path / "out")]) == 2
    assert "holds no trials" in capsys.readouterr().err
    assert main(["batch", str(table), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert main(["batch", str(table), "--out", str(tmp_path / "o"), "--synthesize",
                 "2:1"]) == 2
    assert "does not end after it starts" in capsys.readouterr().err



SYNTH = ["--synthesis-criterion", "torque", "--harmonics", "1", "--samples", "7",
         "--max-iterations", "5", "--no-stabilise"]


def test_batch_synthesize(tmp_path, capsys):
    """``--synthesize`` on a table of the sample capture: the synthesis files and columns
    of the trial without pairs of its own; a row whose pair ends after the capture (3.5 s)
    is recorded as a failed synthesis while its analysis stays; a re-run (on two worker
    processes) skips the first trial and tries the second again."""
    from musclemotion.io.models import load_model
    from musclemotion.io.storage import read_storage

    shutil.copy(sample_capture_path(), tmp_path / "sample_walk.c3d")
    table = tmp_path / "study.csv"
    table.write_text(
        "trial,capture,settings,synthesize_from,synthesize_to\n"
        "walk,sample_walk.c3d,start=1.3; end=1.7; muscles=no,,\n"
        "late,sample_walk.c3d,start=1.3; end=1.7; muscles=no,3.0,9\n", encoding="utf-8")
    out = tmp_path / "out"
    args = ["batch", str(table), "--out", str(out), "--synthesize", "1.35:1.6", *SYNTH,
            "--quiet"]
    assert main([*args, "--workers", "1"]) == 1
    assert "late: 1 synthesis(es) failed" in capsys.readouterr().err
    rows = _rows(out)
    walk, late = rows["walk"], rows["late"]
    assert walk["status"] == "ok" and walk["synthesis_status"] == "ok", walk
    assert (walk["synthesis"], walk["synthesis_criterion"]) == ("1.35:1.6", "torque")
    assert float(walk["synthesis_criterion_value"]) > 0
    assert float(walk["synthesis_seconds"]) > 0
    assert 0 <= float(walk["synthesis_zmp_inside_fraction"]) <= 1
    folder = out / "walk" / "synthesis_1.35_1.6"
    for f in ("synthesized.mot", "inverse_dynamics.sto", "zmp.sto", "summary.json"):
        assert (folder / f).is_file(), f
    motion = read_storage(folder / "synthesized.mot")
    assert motion.labels == load_model("default").coordinate_names
    assert motion.time[0] == pytest.approx(1.35) and motion.time[-1] == pytest.approx(1.6)
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["trial"] == "walk" and summary["settings"]["harmonics"] == 1

    assert late["status"] == "ok" and late["synthesis_status"] == "failed"
    # the pair is checked against the trial's analysed range (the analysis is reused)
    assert "not both within the motion (1.3 to 1.7 s)" in late["synthesis_message"]
    assert int(late["frames"]) == 41
    assert (out / "late" / "kinematics.mot").is_file()
    assert "not both within" in (out / "late" / "synthesis_3_9" / "error.txt").read_text()
    # the analysis is recorded as done, the pair as failed (tried again next time)
    record = json.loads((out / "late" / HASH_FILE).read_text())
    assert record["syntheses"]["synthesis_3_9"]["outcome"]["status"] == "failed"

    stamp = (folder / "synthesized.mot").stat().st_mtime_ns
    assert main([*args, "--workers", "2"]) == 1
    again = _rows(out)
    assert again["walk"]["status"] == "unchanged"
    assert again["walk"]["synthesis_criterion_value"] == walk["synthesis_criterion_value"]
    assert (folder / "synthesized.mot").stat().st_mtime_ns == stamp
    assert (again["late"]["status"], again["late"]["synthesis_status"]) == ("unchanged",
                                                                            "failed")
    assert "synthesised 3:9 from the saved analysis" in again["late"]["message"]


def test_study_table_synthesis_columns(tmp_path):
    """Pairs as ';' lists, the row's criterion and harmonics over the command's, the
    command's pairs for rows without; bad cells are the row's problem."""
    from musclemotion.io.study import SynthesisRequest

    table = tmp_path / "study.csv"
    table.write_text(
        "trial,capture,synthesize_from,synthesize_to,criterion,harmonics\n"
        "two,a.c3d,0.5; 1.4,1.2;2.0,torque,2\n"
        "default,a.c3d,,,,\n"
        "uneven,a.c3d,0.5;1.4,1.2,,\n"
        "backwards,a.c3d,1.2,0.5,,\n"
        "pcsa,a.c3d,0.5,1.2,pcsa,\n"
        "words,a.c3d,soon,later,,\n", encoding="utf-8")
    given = SynthesisRequest(pairs=((1.0, 1.5),), samples=9)
    trials = {t.name: t for t in read_study(table, synthesis=given)}
    two = trials["two"].synthesis
    assert two == SynthesisRequest(pairs=((0.5, 1.2), (1.4, 2.0)), criterion="torque",
                                   harmonics=2, samples=9)
    assert trials["default"].synthesis == given and trials["default"].problem is None
    assert "synthesize_from has 2 time(s), synthesize_to 1" in trials["uneven"].problem
    assert "does not end after it starts" in trials["backwards"].problem
    assert "criterion=pcsa" in trials["pcsa"].problem  # the hint: that is the analysis'
    assert "are not times in s" in trials["words"].problem
    (tmp_path / "folder" / "t1").mkdir(parents=True)
    (tmp_path / "folder" / "t1" / "walk.c3d").write_text("x")
    assert [t.synthesis for t in read_study(tmp_path / "folder", synthesis=given)] == [given]


def test_hashes_of_the_analysis_and_of_each_pair(tmp_path):
    """The trial's hash is its analysis' alone (pairs and their settings leave it the
    same); each pair's follows the trial's, its two times and the synthesis settings, not
    the other pairs."""
    from musclemotion.io.batch_record import pair_hash
    from musclemotion.io.study import SynthesisRequest

    capture = tmp_path / "a.c3d"
    shutil.copy(sample_capture_path(), capture)
    plain = trial_hash(Trial(name="a", capture=capture))
    one = SynthesisRequest(pairs=((1.0, 1.5),))
    assert trial_hash(Trial(name="a", capture=capture, synthesis=one)) == plain
    two = SynthesisRequest(pairs=((1.0, 1.5), (2.0, 2.5)))
    assert pair_hash(plain, one, (1.0, 1.5)) == pair_hash(plain, two, (1.0, 1.5))
    hashes = {pair_hash(plain, one, (1.0, 1.5)), pair_hash(plain, one, (1.0, 1.6)),
              pair_hash(plain, SynthesisRequest(harmonics=1), (1.0, 1.5)),
              pair_hash(plain, SynthesisRequest(criterion="torque"), (1.0, 1.5)),
              pair_hash("0" * 64, one, (1.0, 1.5))}
    assert len(hashes) == 5


def test_a_failing_pair_reruns_only_itself(tmp_path, monkeypatch):
    """A pair whose synthesis always raises: across two batches the trial is read and
    analysed once; the second runs only that pair again, from the analysis saved in the
    trial's folder (the other pair and the analysis' files are kept), and still exits 1
    with the pair's error.txt and its cells in the study table. Without the saved
    analysis the trial is analysed once more (no muscles, no files rewritten); a pair no
    longer asked for loses its folder, and nothing runs."""
    import musclemotion.core.pipeline as pipeline
    import musclemotion.core.synthesis as synthesis
    from musclemotion.io import batch

    analysed, read, synthesised = [], [], []
    real_analyze, real_synthesize, real_load = (pipeline.analyze, synthesis.synthesize,
                                                batch.load_inputs)

    def analyze(model, capture, settings, **kwargs):
        analysed.append(settings.muscles)
        return real_analyze(model, capture, settings, **kwargs)

    def synthesize(model, boundary, settings, **kwargs):
        synthesised.append(round(boundary.start.time, 3))
        if boundary.start.time > 1.45:
            raise RuntimeError("this pair always fails")
        return real_synthesize(model, boundary, settings, **kwargs)

    def load_inputs(trial):
        read.append(trial.name)
        return real_load(trial)

    monkeypatch.setattr(pipeline, "analyze", analyze)
    monkeypatch.setattr(synthesis, "synthesize", synthesize)
    monkeypatch.setattr(batch, "load_inputs", load_inputs)
    shutil.copy(sample_capture_path(), tmp_path / "sample_walk.c3d")
    table = tmp_path / "study.csv"
    table.write_text("trial,capture,settings\nwalk,sample_walk.c3d,start=1.3; end=1.7\n",
                     encoding="utf-8")
    out = tmp_path / "out"
    good = ["--synthesize", "1.35:1.6"]
    args = ["batch", str(table), "--out", str(out), "--workers", "1", *SYNTH, "--quiet",
            *good, "--synthesize", "1.5:1.65"]
    folder = out / "walk"
    failed_error = folder / "synthesis_1.5_1.65" / "error.txt"

    assert main(args) == 1
    assert (analysed, read, synthesised) == ([True], ["walk"], [1.35, 1.5])
    row = _rows(out)["walk"]
    assert (row["status"], row["synthesis_status"]) == ("ok", "ok;failed")
    assert "1.5:1.65 failed: internal error RuntimeError: this pair always fails" in row[
        "synthesis_message"]
    assert "this pair always fails" in failed_error.read_text()
    stamps = {f: (folder / f).stat().st_mtime_ns
              for f in ("kinematics.mot", "synthesis_1.35_1.6/synthesized.mot")}

    assert main(args) == 1  # the failure still fails the batch
    assert (analysed, read, synthesised) == ([True], ["walk"], [1.35, 1.5, 1.5])
    row = _rows(out)["walk"]
    assert (row["status"], row["synthesis_status"]) == ("unchanged", "ok;failed")
    assert "synthesised 1.5:1.65 from the saved analysis" in row["message"]
    assert "this pair always fails" in row["synthesis_message"]
    assert "this pair always fails" in failed_error.read_text()
    assert {f: (folder / f).stat().st_mtime_ns for f in stamps} == stamps

    shutil.rmtree(folder / "synthesis_source")
    assert main(args) == 1
    assert (analysed, read, synthesised) == ([True, False], ["walk", "walk"],
                                             [1.35, 1.5, 1.5, 1.5])
    assert "after analysing again" in _rows(out)["walk"]["message"]
    assert {f: (folder / f).stat().st_mtime_ns for f in stamps} == stamps
    assert (folder / "synthesis_source" / "motion.npz").is_file()  # saved for next time

    assert main(["batch", str(table), "--out", str(out), "--workers", "1", *SYNTH,
                 "--quiet", *good]) == 0
    assert len(analysed) == 2 and len(synthesised) == 4
    row = _rows(out)["walk"]
    assert (row["status"], row["synthesis"], row["synthesis_status"]) == (
        "unchanged", "1.35:1.6", "ok")
    assert not failed_error.parent.exists()


def test_dask_cluster_synthesises(tmp_path):
    """The same trial function on a Dask cluster (loopback, threads) runs the synthesis."""
    from musclemotion.io.study import SynthesisRequest

    distributed = pytest.importorskip("dask.distributed")
    capture = tmp_path / "sample_walk.c3d"
    shutil.copy(sample_capture_path(), capture)
    request = SynthesisRequest(pairs=((1.35, 1.6),), criterion="torque", harmonics=1,
                               samples=7, max_iterations=5, stabilise=False)
    trial = Trial(name="walk", capture=capture, synthesis=request,
                  settings=TrialSettings(start_s=1.3, end_s=1.7, muscles=False))
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=1,
                                  host="127.0.0.1", protocol="tcp://",
                                  dashboard_address=None) as cluster:
        run = run_study([trial], tmp_path / "out", scheduler=cluster.scheduler_address)
    row = run.rows[0]
    assert (row["status"], row["synthesis_status"]) == ("ok", "ok"), row
    assert (tmp_path / "out" / "walk" / "synthesis_1.35_1.6" / "synthesized.mot").is_file()


def test_repeated_synthesis_pairs_are_refused() -> None:
    """Two pairs that would write into one folder are an error naming it, not a silent
    overwrite."""
    from musclemotion.core.errors import MuscleMotionError
    from musclemotion.io.study import SynthesisRequest

    with pytest.raises(MuscleMotionError, match="synthesis_1_1.5"):
        SynthesisRequest(pairs=((1.0, 1.5), (1.0, 1.5)))
    assert len(SynthesisRequest(pairs=((1.0, 1.5), (1.0, 1.6))).pairs) == 2
