"""Read OpenSim tool setup files: IK, Scale, ID and Static Optimization.

Each reader returns a frozen description of the settings OpenSim's tool would use, with
file names resolved against the setup file's folder (``"Unassigned"`` and empty values
become ``None``) and the defaults OpenSim applies where an element is absent
(``InverseKinematicsTool``, ``ScaleTool``, ``ModelScaler``, ``MarkerPlacer``,
``InverseDynamicsTool``, ``AnalyzeTool`` and ``StaticOptimization`` in opensim-core).
Both OpenSim 3 (document version 20302, 30000) and OpenSim 4 (40000) layouts are read;
a set given as ``<IKTaskSet file="...">`` (or MeasurementSet, ScaleSet, MarkerSet) is
read from that file.

Errors name the file and the XML element (:class:`~musclemotion.core.errors.InputFileError`).
Parsing uses :mod:`defusedxml` (no entity expansion from untrusted files).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import defusedxml
import defusedxml.ElementTree as DET
import numpy as np

from musclemotion.core.errors import InputFileError
from musclemotion.core.ik import CoordinateTask
from musclemotion.core.kinematic_derivatives import natural_spline
from musclemotion.core.scaling import ManualScale, MarkerDefinition, Measurement

_TOOLS = {
    "InverseKinematicsTool": "ik",
    "ScaleTool": "scale",
    "InverseDynamicsTool": "id",
    "AnalyzeTool": "analyze",
}


# ----------------------------------------------------------------------------------
# Setup descriptions
# ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class IKSetup:
    """An ``InverseKinematicsTool`` setup.

    ``marker_weights`` holds the applied IKMarkerTasks (name -> weight, in file order);
    ``coordinate_tasks`` the applied IKCoordinateTasks. ``time_range`` in s (``None``
    where the file gives none), ``constraint_weight`` may be ``inf``.
    """

    path: Path
    name: str
    model_file: Path | None
    marker_file: Path | None
    coordinate_file: Path | None
    time_range: tuple[float, float] | None
    marker_weights: dict[str, float]
    coordinate_tasks: tuple[CoordinateTask, ...]
    constraint_weight: float = math.inf
    accuracy: float = 1e-5
    output_motion_file: Path | None = None
    results_directory: Path | None = None
    report_errors: bool = True
    report_marker_locations: bool = False


@dataclass(frozen=True)
class ModelScalerSetup:
    """The ``ModelScaler`` part of a Scale setup."""

    apply: bool
    scaling_order: tuple[str, ...]
    measurements: tuple[Measurement, ...]
    manual_scales: tuple[ManualScale, ...]
    marker_file: Path | None
    time_range: tuple[float, float] | None
    preserve_mass_distribution: bool
    output_model_file: Path | None = None
    output_scale_file: Path | None = None


@dataclass(frozen=True)
class MarkerPlacerSetup:
    """The ``MarkerPlacer`` part of a Scale setup."""

    apply: bool
    marker_weights: dict[str, float]
    coordinate_tasks: tuple[CoordinateTask, ...]
    marker_file: Path | None
    coordinate_file: Path | None
    time_range: tuple[float, float] | None
    max_marker_movement: float = -1.0
    move_model_markers: bool = True
    output_motion_file: Path | None = None
    output_model_file: Path | None = None
    output_marker_file: Path | None = None


@dataclass(frozen=True)
class ScaleSetup:
    """A ``ScaleTool`` setup: subject data, generic model, scaler and marker placer.

    ``mass`` in kg (``None`` or <= 0: keep the model's); ``height`` as the file gives
    it (OpenSim: mm, informational only); ``marker_set`` the markers of the
    GenericModelMaker's ``marker_set_file``, read with the setup.
    """

    path: Path
    name: str
    mass: float | None
    height: float | None
    age: float | None
    model_file: Path | None
    marker_set_file: Path | None
    scaler: ModelScalerSetup | None
    placer: MarkerPlacerSetup | None
    marker_set: tuple[MarkerDefinition, ...] = ()


@dataclass(frozen=True)
class IDSetup:
    """An ``InverseDynamicsTool`` setup. ``lowpass_cutoff_frequency`` in Hz, negative
    for no filtering (OpenSim's default -1)."""

    path: Path
    name: str
    model_file: Path | None
    coordinates_file: Path | None
    external_loads_file: Path | None
    time_range: tuple[float, float] | None
    lowpass_cutoff_frequency: float = -1.0
    forces_to_exclude: tuple[str, ...] = ()
    output_gen_force_file: str | None = None
    results_directory: Path | None = None
    joints_to_report_body_forces: tuple[str, ...] = ()
    output_body_forces_file: str | None = None


@dataclass(frozen=True)
class SOSetup:
    """An ``AnalyzeTool`` setup whose AnalysisSet holds a ``StaticOptimization``."""

    path: Path
    name: str
    model_file: Path | None
    coordinates_file: Path | None
    states_file: Path | None
    speeds_file: Path | None
    external_loads_file: Path | None
    force_set_files: tuple[Path, ...]
    replace_force_set: bool
    time_range: tuple[float, float] | None
    lowpass_cutoff_frequency: float = -1.0
    activation_exponent: float = 2.0
    use_muscle_physiology: bool = True
    use_model_force_set: bool = True
    step_interval: int = 1
    in_degrees: bool = True
    convergence_criterion: float = 1e-4
    max_iterations: int = 100
    results_directory: Path | None = None
    extra: dict = field(default_factory=dict)


# ----------------------------------------------------------------------------------
# XML helpers
# ----------------------------------------------------------------------------------


class _Reader:
    """Typed access to one setup file's elements, with errors naming file and element."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.folder = self.path.parent

    def parse(self, path: Path | None = None) -> ET.Element:
        path = self.path if path is None else path
        try:
            return DET.parse(str(path)).getroot()
        except FileNotFoundError:
            raise InputFileError("file not found", path=path) from None
        except (ET.ParseError, defusedxml.DefusedXmlException, ValueError) as exc:
            raise InputFileError(
                f"not a readable XML file ({exc})",
                path=path,
                hint="Open it in a text editor and check that it is an OpenSim setup file.",
            ) from None
        except OSError as exc:
            raise InputFileError(f"cannot be read ({exc.strerror})", path=path) from None

    def error(self, elem_name: str, message: str, hint: str | None = None) -> InputFileError:
        return InputFileError(message, path=self.path, item=f"<{elem_name}>", hint=hint)

    @staticmethod
    def text(elem: ET.Element, tag: str) -> str | None:
        child = elem.find(tag)
        if child is None or child.text is None:
            return None
        value = child.text.strip()
        return value if value else None

    def number(self, elem: ET.Element, tag: str, default: float | None) -> float | None:
        value = self.text(elem, tag)
        if value is None:
            return default
        try:
            return float(_fix_number(value))
        except ValueError:
            raise self.error(tag, f"is not a number: {value!r}") from None

    def numbers(self, elem: ET.Element, tag: str, count: int | None = None) -> list[float] | None:
        value = self.text(elem, tag)
        if value is None:
            return None
        try:
            out = [float(_fix_number(v)) for v in value.split()]
        except ValueError:
            raise self.error(tag, f"is not a list of numbers: {value!r}") from None
        if count is not None and len(out) != count:
            raise self.error(tag, f"should hold {count} numbers, holds {len(out)}")
        return out

    def flag(self, elem: ET.Element, tag: str, default: bool) -> bool:
        value = self.text(elem, tag)
        if value is None:
            return default
        low = value.lower()
        if low in ("true", "1", "yes"):
            return True
        if low in ("false", "0", "no"):
            return False
        raise self.error(tag, f"should be true or false, is {value!r}")

    def file(self, elem: ET.Element, tag: str) -> Path | None:
        value = self.text(elem, tag)
        if value is None or value == "Unassigned":
            return None
        p = Path(value)
        return p if p.is_absolute() else self.folder / p

    def files(self, elem: ET.Element, tag: str) -> tuple[Path, ...]:
        value = self.text(elem, tag)
        if value is None or value == "Unassigned":
            return ()
        out = []
        for name in value.split():
            p = Path(name)
            out.append(p if p.is_absolute() else self.folder / p)
        return tuple(out)

    def time_range(self, elem: ET.Element, tag: str = "time_range"):
        values = self.numbers(elem, tag)
        if values is None:
            return None
        if len(values) != 2:
            raise self.error(tag, f"should hold a start and an end time, holds {len(values)}")
        if values[1] < values[0]:
            raise self.error(tag, f"ends ({values[1]}) before it starts ({values[0]})")
        return (values[0], values[1])

    def set_objects(self, elem: ET.Element | None, set_tag: str) -> list[ET.Element]:
        """The members of an OpenSim Set (``<objects>``), following ``file=``."""
        if elem is None:
            return []
        ref = elem.get("file")
        if ref and ref != "Unassigned":
            p = Path(ref)
            p = p if p.is_absolute() else self.folder / p
            root = self.parse(p)
            inner = root if root.tag == set_tag else root.find(set_tag)
            if inner is None:
                inner = root.find(f".//{set_tag}")
            if inner is None:
                raise InputFileError(f"has no <{set_tag}>", path=p, item=f"<{set_tag}>")
            elem = inner
        objects = elem.find("objects")
        return list(objects) if objects is not None else []


def _fix_number(text: str) -> str:
    """OpenSim writes infinity as ``inf``/``Inf``/``Infinity`` and NaN as ``NaN``."""
    low = text.lower()
    if low in ("inf", "+inf", "infinity", "+infinity"):
        return "inf"
    if low in ("-inf", "-infinity"):
        return "-inf"
    return text


def _open_tool(path: str | Path, tag: str) -> tuple[_Reader, ET.Element]:
    """A reader of the setup file ``path`` and its tool element ``tag``."""
    reader = _Reader(Path(path))
    return reader, _tool_element(reader, reader.parse(), (tag,))


def _common_fields(reader: _Reader, tool: ET.Element) -> dict:
    """What every tool's description but the Scale setup's reads alike: the setup file,
    the tool's name and its model file."""
    return {"path": reader.path, "name": tool.get("name", ""),
            "model_file": reader.file(tool, "model_file")}


def _tool_element(reader: _Reader, root: ET.Element, tags: tuple[str, ...]) -> ET.Element:
    if root.tag in tags:
        return root
    for tag in tags:
        found = root.find(tag)
        if found is not None:
            return found
    present = ", ".join(child.tag for child in root) or root.tag
    raise InputFileError(
        f"is not a {' or '.join(tags)} setup (it holds {present})",
        path=reader.path,
        item=f"<{tags[0]}>",
    )


def _ik_tasks(reader: _Reader, elem: ET.Element | None) -> tuple[dict, tuple]:
    """Applied marker weights (name -> weight) and coordinate tasks of an IKTaskSet."""
    weights: dict[str, float] = {}
    tasks: list[CoordinateTask] = []
    for task in reader.set_objects(elem, "IKTaskSet"):
        name = task.get("name", "")
        if task.tag not in ("IKMarkerTask", "IKCoordinateTask"):
            continue
        if not reader.flag(task, "apply", True):
            continue
        weight = reader.number(task, "weight", 1.0)
        if task.tag == "IKMarkerTask":
            weights[name] = weight
            continue
        value_type = reader.text(task, "value_type") or "default_value"
        if value_type not in ("default_value", "manual_value", "from_file"):
            raise reader.error(
                "value_type",
                f"of IKCoordinateTask {name!r} is {value_type!r}",
                hint="Use default_value, manual_value or from_file.",
            )
        tasks.append(
            CoordinateTask(
                name=name,
                weight=weight,
                value_type=value_type,
                value=reader.number(task, "value", 0.0),
            )
        )
    return weights, tuple(tasks)


# ----------------------------------------------------------------------------------
# Readers
# ----------------------------------------------------------------------------------


def read_ik_setup(path: str | Path) -> IKSetup:
    """Read an OpenSim ``InverseKinematicsTool`` setup file."""
    reader, tool = _open_tool(path, "InverseKinematicsTool")
    weights, tasks = _ik_tasks(reader, tool.find("IKTaskSet"))
    return IKSetup(
        **_common_fields(reader, tool),
        marker_file=reader.file(tool, "marker_file"),
        coordinate_file=reader.file(tool, "coordinate_file"),
        time_range=reader.time_range(tool),
        marker_weights=weights,
        coordinate_tasks=tasks,
        constraint_weight=reader.number(tool, "constraint_weight", math.inf),
        accuracy=reader.number(tool, "accuracy", 1e-5),
        output_motion_file=reader.file(tool, "output_motion_file"),
        results_directory=reader.file(tool, "results_directory"),
        report_errors=reader.flag(tool, "report_errors", True),
        report_marker_locations=reader.flag(tool, "report_marker_locations", False),
    )


def _measurements(reader: _Reader, elem: ET.Element | None) -> tuple[Measurement, ...]:
    out = []
    for m in reader.set_objects(elem, "MeasurementSet"):
        if m.tag != "Measurement":
            continue
        name = m.get("name", "")
        pairs = []
        for pair in reader.set_objects(m.find("MarkerPairSet"), "MarkerPairSet"):
            names = (reader.text(pair, "markers") or "").split()
            if len(names) != 2:
                raise reader.error(
                    "markers",
                    f"of a MarkerPair in measurement {name!r} should name two markers, "
                    f"names {len(names)}",
                )
            pairs.append((names[0], names[1]))
        bodies = []
        for bs in reader.set_objects(m.find("BodyScaleSet"), "BodyScaleSet"):
            axes = "".join((reader.text(bs, "axes") or "X Y Z").split()).upper()
            if not axes or set(axes) - set("XYZ"):
                raise reader.error(
                    "axes",
                    f"of BodyScale {bs.get('name')!r} in measurement {name!r} is {axes!r}",
                    hint="Use X, Y and/or Z.",
                )
            bodies.append((bs.get("name", ""), axes))
        out.append(
            Measurement(
                name=name,
                marker_pairs=tuple(pairs),
                body_scales=tuple(bodies),
                apply=reader.flag(m, "apply", True),
            )
        )
    return tuple(out)


def _manual_scales(reader: _Reader, elem: ET.Element | None) -> tuple[ManualScale, ...]:
    out = []
    for s in reader.set_objects(elem, "ScaleSet"):
        if s.tag != "Scale":
            continue
        segment = reader.text(s, "segment")
        if segment is None:
            raise reader.error("segment", "a Scale of the ScaleSet names no segment")
        factors = reader.numbers(s, "scales", 3) or [1.0, 1.0, 1.0]
        out.append(
            ManualScale(
                segment=segment, factors=np.array(factors), apply=reader.flag(s, "apply", True)
            )
        )
    return tuple(out)


def read_scale_setup(path: str | Path) -> ScaleSetup:
    """Read an OpenSim ``ScaleTool`` setup file."""
    reader, tool = _open_tool(path, "ScaleTool")
    maker = tool.find("GenericModelMaker")
    scaler_el = tool.find("ModelScaler")
    placer_el = tool.find("MarkerPlacer")
    scaler = None
    if scaler_el is not None:
        order = tuple((reader.text(scaler_el, "scaling_order") or "").split())
        for item in order:
            if item not in ("measurements", "manualScale"):
                raise reader.error(
                    "scaling_order",
                    f"has {item!r}",
                    hint="Valid options are 'measurements' and 'manualScale'.",
                )
        scaler = ModelScalerSetup(
            apply=reader.flag(scaler_el, "apply", True),
            scaling_order=order,
            measurements=_measurements(reader, scaler_el.find("MeasurementSet")),
            manual_scales=_manual_scales(reader, scaler_el.find("ScaleSet")),
            marker_file=reader.file(scaler_el, "marker_file"),
            time_range=reader.time_range(scaler_el),
            preserve_mass_distribution=reader.flag(
                scaler_el, "preserve_mass_distribution", False
            ),
            output_model_file=reader.file(scaler_el, "output_model_file"),
            output_scale_file=reader.file(scaler_el, "output_scale_file"),
        )
    placer = None
    if placer_el is not None:
        weights, tasks = _ik_tasks(reader, placer_el.find("IKTaskSet"))
        placer = MarkerPlacerSetup(
            apply=reader.flag(placer_el, "apply", True),
            marker_weights=weights,
            coordinate_tasks=tasks,
            marker_file=reader.file(placer_el, "marker_file"),
            coordinate_file=reader.file(placer_el, "coordinate_file"),
            time_range=reader.time_range(placer_el),
            max_marker_movement=reader.number(placer_el, "max_marker_movement", -1.0),
            move_model_markers=reader.flag(placer_el, "move_model_markers", True),
            output_motion_file=reader.file(placer_el, "output_motion_file"),
            output_model_file=reader.file(placer_el, "output_model_file"),
            output_marker_file=reader.file(placer_el, "output_marker_file"),
        )
    mass = reader.number(tool, "mass", None)
    marker_set_file = None if maker is None else reader.file(maker, "marker_set_file")
    return ScaleSetup(
        path=reader.path,
        name=tool.get("name", ""),
        mass=mass if mass is not None and mass > 0 else None,
        height=reader.number(tool, "height", None),
        age=reader.number(tool, "age", None),
        model_file=None if maker is None else reader.file(maker, "model_file"),
        marker_set_file=marker_set_file,
        scaler=scaler,
        placer=placer,
        marker_set=() if marker_set_file is None else read_marker_set(marker_set_file),
    )


def read_marker_set(path: str | Path) -> tuple[MarkerDefinition, ...]:
    """Read an OpenSim MarkerSet file (a GenericModelMaker's ``marker_set_file``).

    OpenSim 3 markers name their ``<body>``; OpenSim 4 ones their
    ``<socket_parent_frame>`` (``/bodyset/<body>``).
    """
    reader = _Reader(Path(path))
    root = reader.parse()
    elem = root if root.tag == "MarkerSet" else root.find(".//MarkerSet")
    if elem is None:
        raise InputFileError("has no <MarkerSet>", path=reader.path, item="<MarkerSet>")
    out = []
    for m in reader.set_objects(elem, "MarkerSet"):
        if m.tag != "Marker":
            continue
        name = m.get("name", "")
        body = reader.text(m, "body") or reader.text(m, "socket_parent_frame")
        if body is None:
            raise reader.error("body", f"marker {name!r} names no body")
        body = body.rstrip("/").split("/")[-1]
        loc = reader.numbers(m, "location", 3) or [0.0, 0.0, 0.0]
        out.append(
            MarkerDefinition(
                name=name, body=body, offset=np.array(loc), fixed=reader.flag(m, "fixed", False)
            )
        )
    return tuple(out)


def read_id_setup(path: str | Path) -> IDSetup:
    """Read an OpenSim ``InverseDynamicsTool`` setup file."""
    reader, tool = _open_tool(path, "InverseDynamicsTool")
    return IDSetup(
        **_common_fields(reader, tool),
        coordinates_file=reader.file(tool, "coordinates_file"),
        external_loads_file=reader.file(tool, "external_loads_file"),
        time_range=reader.time_range(tool),
        lowpass_cutoff_frequency=reader.number(
            tool, "lowpass_cutoff_frequency_for_coordinates", -1.0
        ),
        forces_to_exclude=tuple((reader.text(tool, "forces_to_exclude") or "").split()),
        output_gen_force_file=reader.text(tool, "output_gen_force_file"),
        results_directory=reader.file(tool, "results_directory"),
        joints_to_report_body_forces=tuple(
            (reader.text(tool, "joints_to_report_body_forces") or "").split()
        ),
        output_body_forces_file=reader.text(tool, "output_body_forces_file"),
    )


def read_so_setup(path: str | Path) -> SOSetup:
    """Read an OpenSim ``AnalyzeTool`` setup that runs a ``StaticOptimization``."""
    reader, tool = _open_tool(path, "AnalyzeTool")
    so = None
    for analysis in reader.set_objects(tool.find("AnalysisSet"), "AnalysisSet"):
        if analysis.tag == "StaticOptimization":
            so = analysis
            break
    if so is None:
        raise InputFileError(
            "has no StaticOptimization in its AnalysisSet",
            path=reader.path,
            item="<StaticOptimization>",
            hint="This reader takes the setup of OpenSim's Static Optimization.",
        )
    t0 = reader.number(tool, "initial_time", None)
    t1 = reader.number(tool, "final_time", None)
    s0 = reader.number(so, "start_time", t0)
    s1 = reader.number(so, "end_time", t1)
    if s0 is not None and t0 is not None:
        s0 = max(s0, t0)
    if s1 is not None and t1 is not None:
        s1 = min(s1, t1)
    if s0 is not None and s1 is not None and s1 < s0:
        raise reader.error("end_time", f"ends ({s1}) before it starts ({s0})")
    return SOSetup(
        **_common_fields(reader, tool),
        coordinates_file=reader.file(tool, "coordinates_file"),
        states_file=reader.file(tool, "states_file"),
        speeds_file=reader.file(tool, "speeds_file"),
        external_loads_file=reader.file(tool, "external_loads_file"),
        force_set_files=reader.files(tool, "force_set_files"),
        replace_force_set=reader.flag(tool, "replace_force_set", False),
        time_range=None if s0 is None or s1 is None else (s0, s1),
        lowpass_cutoff_frequency=reader.number(
            tool, "lowpass_cutoff_frequency_for_coordinates", -1.0
        ),
        activation_exponent=reader.number(so, "activation_exponent", 2.0),
        use_muscle_physiology=reader.flag(so, "use_muscle_physiology", True),
        use_model_force_set=reader.flag(so, "use_model_force_set", True),
        step_interval=int(reader.number(so, "step_interval", 1)),
        in_degrees=reader.flag(so, "in_degrees", True),
        convergence_criterion=reader.number(so, "optimizer_convergence_criterion", 1e-4),
        max_iterations=int(reader.number(so, "optimizer_max_iterations", 100)),
        results_directory=reader.file(tool, "results_directory"),
    )


def coordinate_task_values(
    tasks: tuple[CoordinateTask, ...], coordinate_file: Path | None, times: np.ndarray,
) -> tuple[CoordinateTask, ...]:
    """Fill the ``from_file`` coordinate tasks with values at ``times`` (s), as OpenSim's
    IK and MarkerPlacer do: a natural quintic spline (``GCVSplineSet(5, ...)``) through
    each column of the coordinate file, angles converted from degrees.

    Raises
    ------
    InputFileError
        A ``from_file`` task without a coordinate file, or whose coordinate the file
        lacks.
    """
    wanted = [t for t in tasks if t.value_type == "from_file"]
    if not wanted:
        return tuple(tasks)
    if coordinate_file is None:
        raise InputFileError(
            "takes coordinate values from a file, but the setup names no coordinate_file",
            item=f"IKCoordinateTask {wanted[0].name!r}",
            hint="Set <coordinate_file> or use default_value / manual_value.",
        )
    from musclemotion.io.storage import read_storage  # noqa: PLC0415 (only when needed)

    table = read_storage(coordinate_file)
    t = np.asarray(times, dtype=float)
    out = []
    for task in tasks:
        if task.value_type != "from_file":
            out.append(task)
            continue
        if task.name not in table.labels:
            raise InputFileError(
                f"has no column for coordinate {task.name!r}",
                path=coordinate_file,
                item=task.name,
                hint="The IKCoordinateTask takes its values from this file.",
            )
        spline = natural_spline(table.time, table.column(task.name))
        out.append(CoordinateTask(task.name, task.weight, "from_file", task.value,
                                  np.asarray(spline(t), dtype=float)))
    return tuple(out)


def read_setup(path: str | Path) -> IKSetup | ScaleSetup | IDSetup | SOSetup:
    """Read any of the setups above, chosen by the tool element the file holds."""
    reader = _Reader(Path(path))
    root = reader.parse()
    candidates = [root] + list(root)
    for elem in candidates:
        kind = _TOOLS.get(elem.tag)
        if kind == "ik":
            return read_ik_setup(path)
        if kind == "scale":
            return read_scale_setup(path)
        if kind == "id":
            return read_id_setup(path)
        if kind == "analyze":
            return read_so_setup(path)
    present = ", ".join(child.tag for child in root) or root.tag
    raise InputFileError(
        f"is not an OpenSim IK, Scale, ID or Static Optimization setup (it holds {present})",
        path=reader.path,
    )
