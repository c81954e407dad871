"""The session panel: the model and setup files, the analysis options, and Analyse.

Every field edits the session's :class:`~..inputs.SessionInputs`; the panel shows the
inputs back when they change elsewhere (the Model menu, a session file). Whenever the
model or the capture changes, the chosen model is loaded on a worker thread and the
capture's markers are checked against it (:mod:`..model_check`), so the panel says
what is missing before the analysis runs.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (
    QComboBox,
    QDoubleSpinBox,
    QFileDialog,
    QFormLayout,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QScrollArea,
    QSizePolicy,
    QToolButton,
    QVBoxLayout,
    QWidget,
)

from ..inputs import BUILTIN_MODELS, CRITERIA, SessionInputs
from ..model_cache import ModelCache
from ..session import Session
from . import style
from .form_widgets import check_box

MODEL_FILTER = "Models (*.osim *.json);;OpenSim models (*.osim);;All files (*)"
XML_FILTER = "OpenSim setup files (*.xml);;All files (*)"
CAPTURE_FILTER = "Motion captures (*.c3d *.C3D *.trc *.TRC);;All files (*)"


def check_markers(cache: ModelCache, capture, inputs: SessionInputs, progress, cancel):
    """Worker task: load the chosen model and compare its markers with the capture's."""
    from ..analysis_task import load_session_model
    from ..model_check import marker_match

    progress(0, 0, "loading the model")
    model = load_session_model(inputs, capture, cache)
    weights = None
    if inputs.ik_setup is not None:
        from musclemotion.io.opensim_setup import read_ik_setup

        weights = read_ik_setup(inputs.ik_setup).marker_weights
    cancel.check()
    return model, marker_match(model, capture, weights)


class FileField(QWidget):
    """A file name with Choose... and clear buttons."""

    changed = Signal(object)      # Path or None

    def __init__(self, name: str, title: str, file_filter: str,
                 parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.title = title
        self.file_filter = file_filter
        self.path: Path | None = None
        row = QHBoxLayout(self)
        row.setContentsMargins(0, 0, 0, 0)
        row.setSpacing(4)
        self.label = QLabel()
        self.label.setObjectName(f"{name}_label")
        self.label.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        self.choose = QToolButton()
        self.choose.setObjectName(f"{name}_choose")
        self.choose.setText("Choose...")
        self.choose.clicked.connect(self._on_choose)
        self.clear = QToolButton()
        self.clear.setObjectName(f"{name}_clear")
        self.clear.setText("\u2715")
        self.clear.setToolTip("Do not use a file")
        self.clear.clicked.connect(lambda: self.changed.emit(None))
        row.addWidget(self.label, 1)
        row.addWidget(self.choose)
        row.addWidget(self.clear)
        self.set_path(None)

    def set_path(self, path: Path | None) -> None:
        self.path = path
        self.label.setText(path.name if path else "none")
        self.label.setToolTip(str(path) if path else "")
        self.clear.setEnabled(path is not None)

    def _on_choose(self) -> None:
        start = str(self.path.parent) if self.path else ""
        name, _ = QFileDialog.getOpenFileName(self, self.title, start, self.file_filter)
        if name:
            self.changed.emit(Path(name))


class SessionPanel(QWidget):
    """Model, setup files and options of the analysis (scrolling), and below them, always
    in sight, the marker check and the Analyse button.

    Signals
    -------
    analyse_requested()
    add_ground_reactions_requested()
    """

    analyse_requested = Signal()
    add_ground_reactions_requested = Signal()

    def __init__(self, session: Session, runner, cache: ModelCache,
                 parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.runner = runner
        self.cache = cache
        self.match = None
        self._check_generation = 0
        self._checked = None          # (capture, key, (model, match)) of the last check
        self._updating = False
        self.setObjectName("session_panel")
        outer = QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        outer.setSpacing(0)
        self.scroll = QScrollArea()
        self.scroll.setWidgetResizable(True)
        self.scroll.setFrameShape(QScrollArea.Shape.NoFrame)
        self.scroll.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        outer.addWidget(self.scroll, 1)
        body = QWidget()
        column = QVBoxLayout(body)
        column.setContentsMargins(style.MARGIN, style.MARGIN, style.MARGIN, style.MARGIN)
        column.setSpacing(style.SPACING)
        form = QFormLayout()
        form.setLabelAlignment(Qt.AlignmentFlag.AlignRight)
        form.setFieldGrowthPolicy(QFormLayout.FieldGrowthPolicy.AllNonFixedFieldsGrow)
        self.capture_label = QLabel()
        self.capture_label.setObjectName("session_capture")
        self.capture_label.setWordWrap(True)
        self.capture_label.setSizePolicy(QSizePolicy.Policy.Ignored,
                                         QSizePolicy.Policy.Preferred)
        form.addRow("Capture:", self.capture_label)
        grf_row = QHBoxLayout()
        self.grf_label = QLabel()
        self.grf_label.setWordWrap(True)
        self.grf_label.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        self.grf_button = QToolButton()
        self.grf_button.setText("Add...")
        self.grf_button.setToolTip("Add a GRF .mot and its ExternalLoads .xml to a TRC "
                                   "capture")
        self.grf_button.clicked.connect(self.add_ground_reactions_requested)
        grf_row.addWidget(self.grf_label, 1)
        grf_row.addWidget(self.grf_button)
        form.addRow("Ground reactions:", grf_row)
        self.model_box = QComboBox()
        self.model_box.setObjectName("model_box")
        for key, text in (("default", "Built-in body"), ("child", "Built-in child body"),
                          ("file", "Model file...")):
            self.model_box.addItem(text, key)
            if key in BUILTIN_MODELS:
                self.model_box.setItemData(self.model_box.count() - 1, BUILTIN_MODELS[key],
                                           Qt.ItemDataRole.ToolTipRole)
        self.model_box.setToolTip("The musculoskeletal model to fit: the built-in body of "
                                  "the paper, scaled to the subject, or an OpenSim model")
        self.model_box.activated.connect(self._on_model_chosen)
        form.addRow("Model:", self.model_box)
        self.model_label = QLabel()
        self.model_label.setObjectName("model_label")
        self.model_label.setWordWrap(True)
        self.model_label.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        form.addRow("", self.model_label)
        self.height_box = self._spin("height_box", 0.0, 2.5, 0.01, " m", "from the capture")
        form.addRow("Height:", self.height_box)
        self.mass_box = self._spin("mass_box", 0.0, 300.0, 0.5, " kg", "from the capture")
        form.addRow("Mass:", self.mass_box)
        self.static_field = FileField("static", "Static trial", CAPTURE_FILTER)
        self.static_field.setToolTip("Scale the model to a static trial")
        form.addRow("Static trial:", self.static_field)
        self.scale_field = FileField("scale_setup", "Scale setup (measurements)", XML_FILTER)
        self.scale_field.setToolTip("An OpenSim Scale setup: the measurements that scale the "
                                    "model to the static trial")
        form.addRow("Scale setup:", self.scale_field)
        self.ik_field = FileField("ik_setup", "IK setup (marker weights)", XML_FILTER)
        self.ik_field.setToolTip("An OpenSim IK setup: its IKTaskSet gives the marker "
                                 "weights and coordinate tasks")
        form.addRow("IK setup:", self.ik_field)
        self.actuators_field = FileField("actuators", "Actuators (residuals, reserves)",
                                         XML_FILTER)
        self.actuators_field.setToolTip("An OpenSim actuator force set: residual and reserve "
                                        "actuators for the muscle forces")
        form.addRow("Actuators:", self.actuators_field)
        self.start_box = self._spin("start_box", -0.001, 1e5, 0.01, " s", "first frame", 3)
        form.addRow("From:", self.start_box)
        self.end_box = self._spin("end_box", -0.001, 1e5, 0.01, " s", "last frame", 3)
        form.addRow("To:", self.end_box)
        self.lowpass_box = self._spin("lowpass_box", 0.0, 100.0, 0.5, " Hz", "no filter", 1)
        self.lowpass_box.setToolTip("Low-pass cut-off of the joint angles before "
                                    "differentiation (OpenSim's setups use 6 Hz)")
        form.addRow("Low-pass:", self.lowpass_box)
        self.hold_box = check_box("hold_box", "Hold unmarked joints still",
                                  "Coordinates that no marker of the capture can determine "
                                  "(such as the toes of a Plug-in Gait capture) are held at "
                                  "their default values instead of stopping the analysis")
        form.addRow("", self.hold_box)
        self.muscles_box = check_box("muscles_box", "Muscle forces",
                                     "Muscle forces and activations by static optimisation")
        form.addRow("", self.muscles_box)
        self.criterion_box = QComboBox()
        self.criterion_box.setObjectName("criterion_box")
        for key, text in CRITERIA.items():
            self.criterion_box.addItem(text, key)
        for box in (self.model_box, self.criterion_box):     # never wider than the dock
            box.setSizeAdjustPolicy(QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon)
            box.setMinimumContentsLength(10)
        form.addRow("Criterion:", self.criterion_box)
        self.exponent_box = self._spin("exponent_box", 1.0, 10.0, 0.5, "", "", 1)
        form.addRow("Exponent n:", self.exponent_box)
        column.addLayout(form)
        column.addStretch(1)
        self.scroll.setWidget(body)
        footer = QVBoxLayout()
        footer.setContentsMargins(style.MARGIN, 4, style.MARGIN, style.MARGIN)
        footer.setSpacing(4)
        outer.addLayout(footer)
        self.check_label = QLabel()
        self.check_label.setObjectName("marker_check")
        self.check_label.setWordWrap(True)
        self.check_label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.check_label.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        footer.addWidget(self.check_label)
        self.analyse_button = QPushButton("Analyse")
        self.analyse_button.setObjectName("analyse_button")
        self.analyse_button.setToolTip("Inverse kinematics, inverse dynamics, ZMP and muscle "
                                       "forces of the capture (Ctrl+R)")
        self.analyse_button.clicked.connect(self.analyse_requested)
        footer.addWidget(self.analyse_button)
        self._connect_fields()
        session.capture_changed.connect(self._on_capture_changed)
        session.inputs_changed.connect(self._on_inputs_changed)
        self._on_capture_changed(session.capture)

    def _spin(self, name: str, low: float, high: float, step: float, suffix: str,
              special: str, decimals: int = 2) -> QDoubleSpinBox:
        box = QDoubleSpinBox()
        box.setObjectName(name)
        box.setRange(low, high)
        box.setSingleStep(step)
        box.setDecimals(decimals)
        box.setSuffix(suffix)
        box.setKeyboardTracking(False)
        if special:
            box.setSpecialValueText(special)
        return box

    def _connect_fields(self) -> None:
        def edit(field_name: str, convert):
            def slot(value) -> None:
                if not self._updating:
                    self.session.set_inputs(
                        self.session.inputs.replace(**{field_name: convert(value)}))
            return slot

        def optional(value: float):
            return None if value <= 0 else float(value)

        def optional_time(value: float):
            return None if value < 0 else float(value)

        self.height_box.valueChanged.connect(edit("height_m", optional))
        self.mass_box.valueChanged.connect(edit("mass_kg", optional))
        self.start_box.valueChanged.connect(edit("start_s", optional_time))
        self.end_box.valueChanged.connect(edit("end_s", optional_time))
        self.lowpass_box.valueChanged.connect(edit("lowpass_hz", optional))
        self.exponent_box.valueChanged.connect(edit("exponent", float))
        self.hold_box.toggled.connect(edit("hold_unmarked", bool))
        self.muscles_box.toggled.connect(edit("muscles", bool))
        self.criterion_box.currentIndexChanged.connect(
            lambda i: edit("criterion", str)(self.criterion_box.itemData(i)))
        for field, name in ((self.static_field, "static_trial"),
                            (self.scale_field, "scale_setup"), (self.ik_field, "ik_setup"),
                            (self.actuators_field, "actuators")):
            field.changed.connect(edit(name, lambda p: p))

    # --- the session's signals ---------------------------------------------------------
    def _on_capture_changed(self, capture) -> None:
        if capture is None:
            self.capture_label.setText("none: File > Open (Ctrl+O) or Help > Open sample")
            self.grf_label.setText("")
        else:
            name = self.session.path.name if self.session.path else "(made in memory)"
            self.capture_label.setText(f"{name}: {capture.n_frames} frames at "
                                       f"{capture.rate_hz:g} Hz, {capture.n_markers} markers")
            plates = len(capture.force_plates)
            companions = ", ".join(p.name for p in self.session.companions)
            self.grf_label.setText(f"{plates} force plate{'s' if plates != 1 else ''}"
                                   + (f" ({companions})" if companions else "")
                                   if plates else "none (the feet share the body's load)")
        self.grf_button.setEnabled(capture is not None and capture.format.lower() == "trc")
        self.analyse_button.setEnabled(capture is not None)
        self._on_inputs_changed(self.session.inputs)

    def _on_inputs_changed(self, inputs: SessionInputs) -> None:
        self._updating = True
        try:
            index = self.model_box.findData(inputs.model if inputs.builtin else "file")
            self.model_box.setCurrentIndex(index)
            self.model_label.setText(inputs.model_label(self.session.capture)
                                     if inputs.builtin else inputs.model)
            self.model_label.setToolTip(inputs.model)
            for box, value in ((self.height_box, inputs.height_m),
                               (self.mass_box, inputs.mass_kg)):
                box.setValue(value or 0.0)
                box.setEnabled(inputs.builtin)
            self.start_box.setValue(-0.001 if inputs.start_s is None else inputs.start_s)
            self.end_box.setValue(-0.001 if inputs.end_s is None else inputs.end_s)
            self.lowpass_box.setValue(inputs.lowpass_hz or 0.0)
            self.hold_box.setChecked(inputs.hold_unmarked)
            self.muscles_box.setChecked(inputs.muscles)
            self.criterion_box.setCurrentIndex(self.criterion_box.findData(inputs.criterion))
            self.exponent_box.setValue(inputs.exponent)
            self.static_field.set_path(inputs.static_trial)
            self.scale_field.set_path(inputs.scale_setup)
            self.ik_field.set_path(inputs.ik_setup)
            self.actuators_field.set_path(inputs.actuators)
        finally:
            self._updating = False
        self._start_check()

    def _on_model_chosen(self, index: int) -> None:
        key = self.model_box.itemData(index)
        if key == "file":
            self.choose_model_file()
        else:
            self.session.set_inputs(self.session.inputs.replace(model=key))

    def choose_model_file(self) -> None:
        """Ask for an OpenSim (.osim) or musclemotion (.json) model file."""
        start = str(Path(self.session.inputs.model).parent) \
            if not self.session.inputs.builtin else ""
        name, _ = QFileDialog.getOpenFileName(self, "Choose a model", start, MODEL_FILTER)
        if name:
            self.session.set_inputs(self.session.inputs.replace(model=name))
        else:
            self._on_inputs_changed(self.session.inputs)     # show the old choice

    # --- the marker check --------------------------------------------------------------
    def _start_check(self) -> None:
        capture, inputs = self.session.capture, self.session.inputs
        self._check_generation += 1
        self.match = None
        if capture is None:
            self.check_label.setText("")
            return
        generation = self._check_generation
        key = (inputs.model, inputs.subject(capture), inputs.ik_setup)
        if self._checked is not None and self._checked[0] is capture and \
                self._checked[1] == key:
            self._show_check(*self._checked[2])
            return
        self.check_label.setText("Checking the capture's markers against the model...")
        self.runner.start(partial(check_markers, self.cache, capture, inputs),
                          description="Checking markers",
                          on_result=lambda out: self._on_checked(generation, capture, key,
                                                                 out),
                          on_error=lambda error: self._on_check_failed(generation, error))

    def _on_checked(self, generation: int, capture, key, out) -> None:
        if generation != self._check_generation:
            return
        self._checked = (capture, key, out)
        self._show_check(*out)

    def _show_check(self, model, match) -> None:
        self.match = match
        inputs = self.session.inputs
        colour = style.PLATE_COLOR if match.fits else (
            style.GAP_COLOR if match.tracked and inputs.hold_unmarked else style.RIGHT_COLOR)
        text = match.summary()
        if match.unmarked_coordinates:
            text += (" They will be held at their default values." if inputs.hold_unmarked
                     else " Tick 'Hold unmarked joints still' or choose another model.")
        if match.missing and match.tracked:
            text += (f" {len(match.missing)} other model markers are not in the capture "
                     "(hover for the list).")
        self.check_label.setText(f"<span style='color:{colour}'>\u25cf</span> "
                                 f"{model.name}: {text}")
        self.check_label.setToolTip(
            ("Missing: " + ", ".join(match.missing) + "\n" if match.missing else "")
            + ("Not in the model: " + ", ".join(match.unused) if match.unused else ""))

    def _on_check_failed(self, generation: int, error: BaseException) -> None:
        if generation == self._check_generation:
            self._checked = None
            self.check_label.setText(f"<span style='color:{style.RIGHT_COLOR}'>\u25cf</span> "
                                     f"The model cannot be used: {error}")
