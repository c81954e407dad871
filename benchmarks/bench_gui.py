"""Responsiveness of the desktop app, measured by driving the real main window.

    .venv/bin/python benchmarks/bench_gui.py [--seconds 12] [--rate 100] [--markers 78]
                                             [--file CAPTURE.c3d] [--play 5]
                                             [--analyse CAPTURE] [--model default]
                                             [--synthesis small|paper]

1. Opening: a 12 s, 100 Hz, 78-marker capture (written as a C3D in a temporary folder,
   with two force plates; or ``--file``) is opened with File > Open's code path. Prints
   the read time (worker thread) and the time from "file read" to the first marker plot
   drawn on screen; the budget is 1 s.
2. Playback at 1x with the 3D view on for ``--play`` seconds: distinct frames shown per
   second, 3D redraws per second and how far playback kept up with the capture's clock;
   the target is the capture rate (at least 60 frames a second).
3. Headroom: frames stepped as fast as the window can redraw them (3D and plots).
4. Analysis of the bundled sample (or ``--analyse FILE``) with the built-in model, run
   from Analysis > Analyse: wall time until the results are shown, and the longest the
   event loop went without running (a 10 ms timer's largest gap: the window's
   responsiveness while the work runs on a worker thread).
5. Playback at 1x with the analysis drawn (skeleton, model markers, muscles, ZMP, COP,
   support polygon): frames shown per second against the capture rate.
6. Saving the session and reopening it in a new window (nothing recomputed).
7. A synthesis between two frames of the sample (1.3-1.6 s) from the synthesis panel, at
   ``--synthesis`` settings (default small: torque criterion, 1 harmonic, 10 samples, 5
   iterations; ``paper`` for the panel's defaults): wall time and the event loop's
   longest pause while it runs.

Needs an X display for the 3D view: without one the script starts Xvfb (Mesa's llvmpipe
software renderer) and runs itself under it. Prints numbers and ratios, not pass/fail.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def write_c3d(capture, path: Path) -> None:
    """Write ``capture``'s markers (mm) and force plates (type 2, analog) with ezc3d."""
    import ezc3d

    c3d = ezc3d.c3d()
    points = np.ones((4, capture.n_markers, capture.n_frames))
    points[:3] = np.transpose(capture.markers * 1000.0, (2, 1, 0))
    points[:3][np.isnan(points[:3])] = 0.0
    c3d["parameters"]["POINT"]["RATE"]["value"] = [capture.rate_hz]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(capture.marker_labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["data"]["points"] = points
    residuals = np.where(np.isnan(capture.markers).any(axis=2).T, -1.0, 0.0)
    c3d["data"]["meta_points"]["residuals"] = residuals[None]
    c3d["data"]["meta_points"]["camera_masks"] = np.zeros((7,) + residuals.shape, bool)
    plates = capture.force_plates
    if plates:
        rate = plates[0].rate_hz
        per_frame = int(round(rate / capture.rate_hz))
        n = capture.n_frames * per_frame
        channels, labels = [], []
        for k, plate in enumerate(plates):
            centre = plate.corners.mean(axis=0)
            cop = np.nan_to_num(plate.cop[:n], nan=0.0)
            cop = np.where(np.isfinite(plate.cop[:n]), plate.cop[:n], centre)
            moment = np.cross(cop - centre, plate.force[:n])      # about the plate centre
            # analog channels are what the plate measures: the force ON the plate
            channels += [-plate.force[:n, i] for i in range(3)]
            channels += [-moment[:, i] for i in range(3)]
            labels += [f"{c}{k + 1}" for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
        c3d["parameters"]["ANALOG"]["RATE"]["value"] = [rate]
        c3d["parameters"]["ANALOG"]["LABELS"]["value"] = labels
        c3d["parameters"]["ANALOG"]["UNITS"]["value"] = ["N"] * 3 * 0 + (
            ["N", "N", "N", "Nmm", "Nmm", "Nmm"] * len(plates))
        analogs = np.array(channels)
        analogs[[i for i in range(len(labels)) if labels[i][0] == "M"]] *= 1000.0
        c3d["data"]["analogs"] = analogs[None]
        c3d.add_parameter("FORCE_PLATFORM", "USED", [len(plates)])
        c3d.add_parameter("FORCE_PLATFORM", "TYPE", [2] * len(plates))
        corners = np.stack([p.corners.T * 1000.0 for p in plates], axis=2)    # (3, 4, P)
        c3d.add_parameter("FORCE_PLATFORM", "CORNERS", corners.tolist())
        c3d.add_parameter("FORCE_PLATFORM", "ORIGIN", np.zeros((3, len(plates))).tolist())
        c3d.add_parameter("FORCE_PLATFORM", "CHANNEL",
                          (np.arange(6 * len(plates)).reshape(len(plates), 6).T + 1).tolist())
        c3d.add_parameter("FORCE_PLATFORM", "ZERO", [0, 0])
    c3d.write(str(path))


class FirstPaint:
    """Notes the wall time of the first paint of a widget after :meth:`arm`."""

    def __init__(self, widget) -> None:
        from PySide6.QtCore import QEvent, QObject

        self.when: float | None = None
        this = self

        class Filter(QObject):
            def eventFilter(self, watched, event):  # noqa: N802 - Qt's name
                if event.type() == QEvent.Type.Paint and this.when is None:
                    this.when = time.perf_counter()
                return False

        self._filter = Filter()
        widget.installEventFilter(self._filter)

    def arm(self) -> None:
        self.when = None


def pump_until(app, condition, timeout_s: float) -> float:
    """Process events until ``condition()``; returns the time it became true."""
    deadline = time.perf_counter() + timeout_s
    while not condition():
        if time.perf_counter() > deadline:
            raise TimeoutError("the window did not get there in time")
        app.processEvents()
    return time.perf_counter()


def run(args: argparse.Namespace) -> None:
    from PySide6.QtCore import QSettings

    from musclemotion.gui.app import make_application
    from musclemotion.gui.main_window import MainWindow
    from musclemotion.gui.testing import synthetic_capture

    app = make_application()
    scratch = Path(tempfile.mkdtemp(prefix="bench-gui-"))
    window = MainWindow(settings=QSettings(str(scratch / "s.ini"), QSettings.Format.IniFormat))
    window.resize(1280, 800)
    window.show()
    pump_until(app, window.isVisible, 10)
    for _ in range(20):
        app.processEvents()
    print(f"platform {app.platformName()}; 3D view "
          f"{'on' if window.scene.available else 'unavailable'}; "
          f"renderer {gl_renderer(window)}")

    if args.file:
        path = Path(args.file)
    else:
        n_frames = int(round(args.seconds * args.rate))
        capture = synthetic_capture(n_frames=n_frames, rate_hz=args.rate,
                                    n_markers=args.markers, plate_rate_hz=1000.0)
        path = scratch / "synthetic_walk.c3d"
        write_c3d(capture, path)

    # --- 1. opening -------------------------------------------------------------------
    plot_paint = FirstPaint(window.marker_plots.graphics.viewport())
    marks: dict[str, float] = {}
    original = window.session.set_capture

    def timed_set_capture(capture, *args, **kwargs):
        marks["read"] = time.perf_counter()
        plot_paint.arm()
        original(capture, *args, **kwargs)
        marks["views_updated"] = time.perf_counter()

    window.session.set_capture = timed_set_capture
    start = time.perf_counter()
    try:
        window.open_path(path)
        pump_until(app, lambda: "read" in marks or window.session.capture is not None
                   or not window.runner.running, 120)
    finally:
        window.session.set_capture = original
    capture = window.session.capture
    if capture is None:
        print(f"could not open {path} (is io/capture_reader.py there?); "
              "opening the same capture from memory instead")
        capture = synthetic_capture(n_frames=int(round(args.seconds * args.rate)),
                                    rate_hz=args.rate, n_markers=args.markers)
        for box in window.findChildren(type(window)):
            box.close()
        start = time.perf_counter()
        marks["read"] = start
        plot_paint.arm()
        window.session.set_capture(capture, path)
        marks["views_updated"] = time.perf_counter()
    painted = pump_until(app, lambda: plot_paint.when is not None, 30)
    first_plot = painted - marks["read"]
    print(f"capture: {capture.n_frames} frames at {capture.rate_hz:g} Hz, "
          f"{capture.n_markers} markers, {len(capture.force_plates)} force plates "
          f"({path.name})")
    print(f"open: read {marks['read'] - start:.3f} s (worker thread); views updated "
          f"{marks['views_updated'] - marks['read']:.3f} s; first plot on screen "
          f"{first_plot:.3f} s after the file was read (budget 1 s: "
          f"{first_plot / 1.0:.2f} of it)")

    # --- 2. playback at 1x ------------------------------------------------------------
    window.playback.set_speed(1.0)
    elapsed, frames_seen, redraws = play_for(app, window, args.play)
    shown = len(frames_seen) / elapsed
    view = window.scene.view
    advanced = sum(np.diff(frames_seen) % capture.n_frames) if len(frames_seen) > 1 else 0
    print(f"playback 1x for {elapsed:.2f} s: {shown:.1f} frames shown per second "
          f"(capture rate {capture.rate_hz:g} Hz: {shown / capture.rate_hz:.2f} of it; "
          f"target 60/s: {shown / 60:.2f}); 3D redraws {redraws:.1f}/s; clock kept "
          f"{advanced / (elapsed * capture.rate_hz):.2f} of real time")

    # --- 3. headroom ------------------------------------------------------------------
    n = min(300, capture.n_frames)
    t0 = time.perf_counter()
    for frame in range(n):
        window.session.set_frame(frame)
        if view is not None:     # a QOpenGLWindow: draw and swap now
            view.makeCurrent()
            view.paintGL()
            view.context().swapBuffers(view)
        window.marker_plots.graphics.viewport().repaint()
        window.timeline.strip.viewport().repaint()
    if view is not None:
        from OpenGL import GL

        GL.glFinish()
    elapsed = time.perf_counter() - t0
    print(f"stepping with forced redraws: {n / elapsed:.1f} frames per second "
          f"({n / elapsed / capture.rate_hz:.2f} x the capture rate)")
    analysis_stages(app, window, args, scratch)
    window.close()


def play_for(app, window, seconds: float) -> tuple[float, list[int], float]:
    """Play from frame 0 at the current speed for ``seconds`` (or until playback stops);
    returns (elapsed s, the frames shown in order, 3D redraws per second)."""
    frames_seen: list[int] = []
    window.session.frame_changed.connect(frames_seen.append)
    view = window.scene.view
    paints_before = view.paint_count if view is not None else 0
    window.session.set_frame(0)
    frames_seen.clear()
    window.playback.play()
    t0 = time.perf_counter()
    pump_until(app, lambda: time.perf_counter() - t0 >= seconds
               or not window.playback.playing, seconds + 5)
    elapsed = time.perf_counter() - t0
    window.playback.pause()
    redraws = ((view.paint_count - paints_before) / elapsed) if view is not None else 0.0
    return elapsed, frames_seen, redraws


class LoopGaps:
    """The longest time the event loop went without running a 10 ms timer, s."""

    def __init__(self) -> None:
        from PySide6.QtCore import QTimer

        self.longest = 0.0
        self._last = time.perf_counter()
        self.timer = QTimer()
        self.timer.setInterval(10)
        self.timer.timeout.connect(self._tick)
        self.timer.start()

    def _tick(self) -> None:
        now = time.perf_counter()
        self.longest = max(self.longest, now - self._last)
        self._last = now

    def stop(self) -> float:
        self.timer.stop()
        return self.longest


def analysis_stages(app, window, args, scratch: Path) -> None:
    """Stages 4-6: analyse through the window, play with the analysis drawn, save and
    reopen the session."""
    from PySide6.QtCore import QSettings

    from musclemotion.gui import loading
    from musclemotion.gui.main_window import MainWindow

    path = Path(args.analyse) if args.analyse else loading.sample_path()
    window.open_path(path)
    pump_until(app, lambda: window.session.path == path and window.session.capture
               is not None, 60)
    window.session.set_inputs(window.session.inputs.replace(model=args.model))
    pump_until(app, lambda: not window.runner.running, 60)     # the marker check
    finished = []
    window.analysis_actions.analysis_finished.connect(finished.append)
    gaps = LoopGaps()
    t0 = time.perf_counter()
    window.analysis_actions.analyse()
    pump_until(app, lambda: finished or not window.runner.running, 600)
    elapsed = time.perf_counter() - t0
    longest = gaps.stop()
    if not finished:
        print(f"analysis of {path.name} did not finish (see the dialog)")
        return
    result = window.session.result
    stages = ", ".join(f"{k} {v:.2f}" for k, v in result.seconds.items())
    print(f"analysis of {path.name} ({result.ik.n_frames} frames, model "
          f"{result.model.name}, {len(result.model.muscles)} muscles, muscle forces "
          f"{'on' if result.muscles is not None else 'off'}): results shown "
          f"{elapsed:.2f} s after Analyse (stages, s: {stages}); event loop's longest "
          f"pause {1000 * longest:.0f} ms")
    capture = window.session.capture
    window.workspace.setCurrentIndex(0)
    elapsed, frames_seen, redraws = play_for(app, window, args.play)
    shown = len(frames_seen) / elapsed
    layers = window.scene.layers
    drawn = f"{window.session.analysis.display.muscles.shape[1] // 2} muscle segments" \
        if layers is not None else "no 3D view"
    print(f"playback 1x with the analysis drawn ({drawn}): {shown:.1f} frames shown per "
          f"second (capture rate {capture.rate_hz:g} Hz: {shown / capture.rate_hz:.2f} of "
          f"it; target 60/s: {shown / 60:.2f}); 3D redraws {redraws:.1f}/s")
    session_file = scratch / "bench.mmsession"
    saved = []
    window.session_actions.saved.connect(saved.append)
    t0 = time.perf_counter()
    window.session_actions.save_to(session_file)
    pump_until(app, lambda: saved, 60)
    save_s = time.perf_counter() - t0
    again = MainWindow(settings=QSettings(str(scratch / "s2.ini"), QSettings.Format.IniFormat))
    again.show()
    opened = []
    again.capture_opened.connect(opened.append)
    t0 = time.perf_counter()
    again.open_path(session_file)
    pump_until(app, lambda: opened and again.session.analysis is not None, 60)
    reopen_s = time.perf_counter() - t0
    print(f"session: saved in {save_s:.2f} s ({session_file.stat().st_size / 1e6:.1f} MB), "
          f"reopened with its results in {reopen_s:.2f} s (the analysis took "
          f"{sum(result.seconds.values()):.2f} s)")
    again.close()
    synthesis_stage(app, window, args)


def synthesis_stage(app, window, args) -> None:
    """Stage 7: a synthesis from the panel, timed, with the event loop's longest pause."""
    from musclemotion.gui.synthesis_task import available

    ok, why = available()
    if not ok:
        print(f"synthesis: not measured ({why})")
        return
    panel = window.synthesis_panel
    if args.synthesis == "small":
        panel.criterion_box.setCurrentIndex(panel.criterion_box.findData("torque"))
        panel.harmonics_box.setValue(1)
        panel.samples_box.setValue(10)
        panel.iterations_box.setValue(5)
    window.session.set_synthesis_range(1.3, 1.6)
    finished = []
    window.analysis_actions.synthesis_finished.connect(finished.append)
    gaps = LoopGaps()
    t0 = time.perf_counter()
    worker = window.analysis_actions.synthesise()
    pump_until(app, lambda: finished or worker.done, 1800)
    elapsed = time.perf_counter() - t0
    longest = gaps.stop()
    if not finished:
        print("synthesis did not finish (see the dialog)")
        return
    motion = finished[0]
    options = panel.options()
    print(f"synthesis 1.3-1.6 s ({options.criterion}, {options.harmonics} harmonics, "
          f"{options.samples} samples, {options.max_iterations} iterations): shown "
          f"{elapsed:.2f} s after Synthesise ({motion.info.get('iterations')} iterations); "
          f"event loop's longest pause {1000 * longest:.0f} ms")


def gl_renderer(window) -> str:
    view = window.scene.view
    if view is None:
        return "none"
    try:
        from OpenGL import GL

        view.makeCurrent()
        return GL.glGetString(GL.GL_RENDERER).decode()
    except Exception as error:  # a report line, not a failure
        return f"unknown ({error})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=12.0)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--markers", type=int, default=78)
    parser.add_argument("--play", type=float, default=5.0, help="seconds of playback")
    parser.add_argument("--file", help="open this capture instead of a synthetic one")
    parser.add_argument("--analyse", help="analyse this capture (default: the sample)")
    parser.add_argument("--model", default="default",
                        help="model for --analyse: default, child or an .osim file")
    parser.add_argument("--synthesis", choices=("small", "paper"), default="small",
                        help="synthesis settings: small (fast) or the panel's defaults")
    args = parser.parse_args()
    headless = not os.environ.get("DISPLAY") or os.environ.get("QT_QPA_PLATFORM") == "offscreen"
    if headless and "BENCH_GUI_CHILD" not in os.environ:
        from musclemotion.gui.testing import display_environment, virtual_display

        try:
            with virtual_display() as display:
                env = display_environment(display)
                env["BENCH_GUI_CHILD"] = "1"
                print(f"(running under Xvfb on {display})", flush=True)
                sys.exit(subprocess.call([sys.executable, *sys.argv], env=env))
        except FileNotFoundError as error:
            print(f"{error}; measuring without the 3D view")
            os.environ["QT_QPA_PLATFORM"] = "offscreen"
    run(args)


if __name__ == "__main__":
    main()
