"""The synthesis from the window, offscreen: choose two frames on the timeline, run with
small settings, see the synthesised motion beside the real one, export both as USD,
keep it in the session file, and cancel a running synthesis.

Skips where the synthesis (``musclemotion.core.synthesis``) is not part of the checkout.
The synthesised motion starts and ends at the boundary postures: the fitted coordinates
low-pass filtered as the analysis does (6 Hz), compared at 1e-6 rad (the quintics match
the boundary states exactly; the tolerance covers the closed-chain solve of the legs).
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from PySide6.QtCore import QSettings, QStandardPaths, Qt
from PySide6.QtWidgets import QMessageBox

from musclemotion.core.progress import CancelToken
from musclemotion.gui import loading
from musclemotion.gui.analysis_task import run_analysis
from musclemotion.gui.inputs import SessionInputs
from musclemotion.gui.main_window import MainWindow
from musclemotion.gui.synthesis_task import available

ok, why = available()
pytestmark = pytest.mark.skipif(not ok, reason=why)

SMALL = dict(criterion="torque", harmonics=1, samples=10, iterations=5)


@pytest.fixture(autouse=True)
def private_settings(tmp_path):
    QStandardPaths.setTestModeEnabled(True)
    for fmt in (QSettings.Format.IniFormat, QSettings.Format.NativeFormat):
        QSettings.setPath(fmt, QSettings.Scope.UserScope, str(tmp_path / "user"))
    settings = QSettings(str(tmp_path / "settings" / "s.ini"), QSettings.Format.IniFormat)
    settings.setValue("started_before", True)
    return settings


@pytest.fixture(scope="module")
def sample():
    from musclemotion.io.capture_reader import read_capture

    capture = read_capture(loading.sample_path())
    return capture, run_analysis(capture, SessionInputs(muscles=False), lambda *a: None,
                                 CancelToken())


@pytest.fixture
def window(qtbot, private_settings, sample):
    window = MainWindow(settings=private_settings)
    qtbot.addWidget(window)
    window.show()
    qtbot.waitExposed(window)
    capture, outcome = sample
    window.session.set_capture(capture, capture.source)
    window.session.set_inputs(outcome.inputs)
    window.session.set_analysis(outcome)
    yield window
    window.runner.cancel_all()
    window.runner.wait(30_000)


def small_settings(panel, stabilise: bool = False) -> None:
    panel.criterion_box.setCurrentIndex(panel.criterion_box.findData(SMALL["criterion"]))
    panel.harmonics_box.setValue(SMALL["harmonics"])
    panel.samples_box.setValue(SMALL["samples"])
    panel.iterations_box.setValue(SMALL["iterations"])
    panel.stabilise_box.setChecked(stabilise)


def choose_on_timeline(window, start: float, end: float) -> None:
    region = window.timeline.strip.region
    region.setRegion((start, end))
    region.sigRegionChangeFinished.emit(region)


def test_synthesise_between_two_frames_and_compare(qtbot, window, sample, tmp_path) -> None:
    from musclemotion.core.kinematic_derivatives import coordinate_kinematics

    capture, outcome = sample
    choose_on_timeline(window, 1.302, 1.598)          # snapped to the frames 1.30, 1.60 s
    assert window.session.synthesis_range == (1.3, 1.6)
    panel = window.synthesis_panel
    assert panel.from_box.value() == 1.3 and panel.to_box.value() == 1.6
    small_settings(panel)
    with qtbot.waitSignal(window.analysis_actions.synthesis_finished, timeout=300_000):
        qtbot.mouseClick(panel.run_button, Qt.MouseButton.LeftButton)
    assert [b for b in window.findChildren(QMessageBox) if b.isVisible()] == []
    motion = window.session.comparison
    assert motion.name == "synthesised" and motion.source == "synthesis, torque"
    frames = outcome.result.ik.times
    np.testing.assert_allclose(motion.times, frames[(frames >= 1.3 - 1e-9)
                                                    & (frames <= 1.6 + 1e-9)], atol=1e-12)
    kin = coordinate_kinematics(frames, outcome.result.ik.q, 6.0)
    for row, t in ((0, 1.3), (-1, 1.6)):
        np.testing.assert_allclose(motion.q[row], kin.q[int(np.argmin(abs(kin.times - t)))],
                                   atol=1e-6)
    # the criterion as the Compare view prices it (on the frames) and as the optimiser did
    on_frames = motion.criteria["torque on the frames"]
    assert on_frames == motion.info["comparison"]["synthesised"]["torque"]
    samples = motion.info["comparison"]["optimiser_samples"]
    assert np.isfinite(motion.criteria[f"torque on the optimiser's {samples} samples"])
    # the comparison shows it beside the real motion, with its criterion value
    view = window.compare_view
    assert window.workspace.currentWidget() is view
    times, _ = view.pelvis_curves[0][1].getData()
    np.testing.assert_allclose(times, motion.times, atol=1e-12)
    check_value_table(view, motion, outcome.result)
    assert "synthesised" in window.scene.legend_label.text()
    assert "Synthesised" in panel.result_label.text()
    # USD with both motions, and the session file keeps the synthesised one
    usd = tmp_path / "both.usdc"
    with qtbot.waitSignal(window.export_actions.exported, timeout=60_000):
        window.export_actions.export_usd(usd, choice="both_variants")
    from pxr import Usd

    stage = Usd.Stage.Open(str(usd))
    assert stage.GetPrimAtPath("/MuscleMotion/Body").GetVariantSets().HasVariantSet("motion")
    path = tmp_path / "synth.mmsession"
    with qtbot.waitSignal(window.session_actions.saved, timeout=30_000):
        window.session_actions.save_to(path)
    from musclemotion.gui.session_file import read_session

    back = read_session(path)
    np.testing.assert_array_equal(back.comparison.q, motion.q)
    assert back.comparison.criteria == motion.criteria
    assert back.comparison.info["options"]["criterion"] == "torque"
    assert back.comparison.info["comparison"] == motion.info["comparison"]
    # reopened, the table shows the stored values (nothing is recomputed)
    shown = table_texts(view)
    window.session.set_comparison(None)
    assert view.criteria.isHidden()
    with qtbot.waitSignal(window.capture_opened, timeout=30_000):
        window.session_actions.open_session(path)
    assert table_texts(view) == shown


def table_texts(view) -> list[list[str]]:
    """The table's texts, one list per column: its header, then real, other, ratio."""
    table = view.criteria
    return [[table.horizontalHeaderItem(c).text()]
            + [table.item(r, c).text() for r in range(table.rowCount())]
            for c in range(table.columnCount())]


def check_value_table(view, motion, result) -> None:
    """The table prices both motions alike on the analysed frames between the two: the
    criterion optimised first, the other three, S and the ZMP-inside fraction, and the
    ratio. The real column is the analysis' kinematics priced by motion_criteria with the
    feet down from the synthesis' events; the synthesised motion's torque on those 31
    frames is within 10 % of the optimiser's value on its 10 samples (measured 2 %)."""
    from musclemotion.core.synthesis.motion_criteria import (
        contact_from_events,
        motion_criteria,
        stability_summary,
    )
    from musclemotion.core.synthesis.phases import GaitEvent
    from musclemotion.core.zmp import default_feet

    compared = motion.info["comparison"]
    assert compared["criterion"] == "torque" and compared["frames"] == motion.n_frames
    kin, model = result.kinematics, result.model
    inside = (kin.times >= 1.3 - 1e-9) & (kin.times <= 1.6 + 1e-9)
    times = kin.times[inside]
    assert motion.info["events"] == ["right:off@1.405"]      # the sample's Foot Off
    contact = contact_from_events(times, ("right", "left"), (True, True),
                                  (GaitEvent(1.405, "right", "off"),))
    # the floor: the force plates' surface, as the synthesis takes it
    args = (model, times, kin.q[inside], kin.qd[inside], kin.qdd[inside], contact)
    floor = result.balance.ground_height
    real = motion_criteria(*args, feet=default_feet(model), floor=floor)
    S, fraction = stability_summary(*args, feet=default_feet(model), floor=floor)
    for key, value in {**real, "S": S, "zmp_inside_fraction": fraction}.items():
        np.testing.assert_allclose(compared["real"][key], value, rtol=1e-9, atol=1e-12)
    synthesised = compared["synthesised"]
    assert synthesised["torque"] == pytest.approx(compared["optimiser_value"], rel=0.1)
    assert synthesised["S"] == pytest.approx(motion.info["S_after"], rel=0.5, abs=1.0)
    columns = table_texts(view)
    assert not view.criteria.isHidden() and len(columns) == 6
    assert [c[0] for c in columns] == ["joint torques\n(optimised)", "muscle action",
                                       "torque change", "muscle work", "stability S",
                                       "ZMP inside"]
    assert view.criteria.item(0, 0).font().bold() and not view.criteria.item(0, 1).font().bold()
    assert columns[0][1:] == [f"{compared['real']['torque']:.4g}",
                              f"{synthesised['torque']:.4g}",
                              f"{synthesised['torque'] / compared['real']['torque']:.2f}"]
    assert columns[5][1] == f"{100 * compared['real']['zmp_inside_fraction']:.0f} %"
    assert view.criteria.verticalHeaderItem(1).text() == "synthesised"
    assert "10 samples" in view.criteria.item(0, 0).toolTip()
    assert "31 analysed frames 1.30-1.60 s" in view.criteria_note.text()


def test_a_motion_without_priced_values_shows_its_own_criteria(qtbot, window) -> None:
    """A synthesised motion from a session file of before the comparison values: its own
    criteria, no real values, no ratio."""
    from musclemotion.gui.motion import Motion

    result = window.session.result
    motion = Motion(name="synthesised", times=result.ik.times[:5], q=result.ik.q[:5],
                    criteria={"torque": 12.5, "stability S, N m s": 0.0},
                    source="synthesis, torque", info={})
    window.session.set_comparison(motion)
    view = window.compare_view
    assert table_texts(view) == [["torque", "\u2013", "12.5", "\u2013"],
                                 ["stability S, N m s", "\u2013", "0", "\u2013"]]
    window.session.set_comparison(None)
    assert view.criteria.isHidden()
    assert view.criteria_note.isHidden()


def test_cancel_a_synthesis_keeps_the_comparison(qtbot, window, monkeypatch) -> None:
    from musclemotion.gui import synthesis_task

    choose_on_timeline(window, 1.3, 1.6)
    small_settings(window.synthesis_panel)
    reached, release = threading.Event(), threading.Event()
    real = synthesis_task.run_synthesis

    def paused(result, capture, options, progress, cancel):
        def hold(done, total, stage):
            progress(done, total, stage)
            if not reached.is_set():
                reached.set()
                release.wait(10)
        return real(result, capture, options, hold, cancel)

    monkeypatch.setattr(synthesis_task, "run_synthesis", paused)
    before = window.session.comparison
    worker = window.analysis_actions.synthesise()
    qtbot.waitUntil(reached.is_set, timeout=30_000)
    qtbot.mouseClick(window.task_progress.cancel_button, Qt.MouseButton.LeftButton)
    release.set()
    qtbot.waitUntil(lambda: worker.done, timeout=60_000)
    assert window.session.comparison is before
    assert [b for b in window.findChildren(QMessageBox) if b.isVisible()] == []


def test_typed_events_that_cannot_be_read_are_a_dialog(qtbot, window) -> None:
    panel = window.synthesis_panel
    small_settings(panel)
    panel.events_box.setCurrentIndex(panel.events_box.findData("typed"))
    panel.events_edit.setText("right:jump@1.4")
    worker = window.analysis_actions.synthesise()
    qtbot.waitUntil(lambda: worker.done, timeout=60_000)
    qtbot.waitUntil(lambda: bool([b for b in window.findChildren(QMessageBox)
                                  if b.isVisible()]), timeout=5000)
    (box,) = [b for b in window.findChildren(QMessageBox) if b.isVisible()]
    assert "right:jump@1.4" in box.informativeText()
    assert window.session.comparison is None
    box.close()


def test_the_floors_limits_reach_the_options_and_the_note(qtbot, window) -> None:
    """The panel's "Floor limits" box reaches the synthesis' options (on by default, as
    the synthesis' own default), and the comparison's note says how both motions' double
    support was priced."""
    from musclemotion.core.synthesis import SynthesisSettings
    from musclemotion.gui.views.compare_view import value_note

    panel = window.synthesis_panel
    assert panel.options().floor_limits is True is SynthesisSettings().floor_limits
    panel.floor_box.setChecked(False)
    assert panel.options().floor_limits is False
    panel.floor_box.setChecked(True)
    assert "each sole point pushing" in value_note({"floor_limits": True, "frames": 3})
    assert "internal wrench" in value_note({"frames": 3})
