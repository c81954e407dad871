"""A study: the trials ``musclemotion batch`` runs, from a study table or a folder.

Two ways to describe a study:

- a **study table**, a CSV file with a header row and one trial a row. Columns (names are
  case-insensitive; spaces and hyphens count as underscores; only ``capture`` is required):

  ============== =========================================================================
  trial          the trial's name and the name of its result folder (default: the
                 capture's file name without its extension)
  capture        the markers, ``.c3d`` or ``.trc`` (aliases: ``markers``)
  static         a static trial to scale the model from (aliases: ``static_trial``)
  model          an ``.osim`` or ``.mmodel.json`` file, or ``default`` / ``child``
  grf            ground reactions ``.mot`` of a TRC trial (aliases: ``force_plates``)
  external_loads the OpenSim ExternalLoads ``.xml`` naming the bodies the GRF act on
  ik_setup       an OpenSim IK setup whose IKTaskSet gives the marker weights
  scale_setup    an OpenSim Scale setup for the static trial
  actuators      an OpenSim actuator force set (residuals, reserves)
  settings       ``key=value`` pairs separated by ``;`` (see :func:`parse_settings`)
  synthesize_from, synthesize_to
                 motions to synthesise, s on the capture's clock: one time or several
                 separated by ``;`` in each (pairs in order), e.g. ``0.5; 1.4`` and
                 ``1.2; 2.0``
  synthesis_criterion
                 what they minimise (``muscle-action``, ``torque``, ``torque-change``,
                 ``muscle-work``; alias ``criterion``)
  synthesis_harmonics
                 their Fourier harmonics (alias ``harmonics``)
  ============== =========================================================================

  Relative paths are relative to the table's folder; lines whose first cell starts with
  ``#`` are comments.
- a **study folder** with one subfolder per trial (the subfolder's name is the trial's),
  whose files are found by their extensions: the capture (``.c3d``/``.trc``; where two,
  the one whose name holds ``static`` or ``calib`` is the static trial), the GRF
  (``.mot``/``.sto``, for a TRC capture), the model (``.osim``/``.mmodel.json``), the
  OpenSim XML files by their root element (ExternalLoads, InverseKinematicsTool,
  ScaleTool, ForceSet; other setups are ignored) and, optionally, ``settings.txt`` with
  one ``key=value`` a line.

A problem with one trial (an ambiguous folder, a bad settings cell) does not stop the
study: it is kept on the trial (:attr:`Trial.problem`) and reported as its failure.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

from musclemotion.core.errors import InputFileError, MuscleMotionError
from musclemotion.core.synthesis_names import CRITERIA as SYNTHESIS_CRITERIA
from musclemotion.core.synthesis_names import DEFAULT_CRITERION

from .model_file import SUFFIX as MODEL_FILE_SUFFIX
from .models import is_builtin

CAPTURE_SUFFIXES = (".c3d", ".trc")
GRF_SUFFIXES = (".mot", ".sto")
SETTINGS_FILE = "settings.txt"
#: A capture whose file name holds one of these (case-insensitive) is a static trial.
STATIC_WORDS = ("static", "calib")

COLUMNS = ("trial", "capture", "static", "model", "grf", "external_loads", "ik_setup",
           "scale_setup", "actuators", "settings", "synthesize_from", "synthesize_to",
           "synthesis_criterion", "synthesis_harmonics")
ALIASES = {"markers": "capture", "static_trial": "static", "force_plates": "grf",
           "ground_reactions": "grf", "externalloads": "external_loads",
           "criterion": "synthesis_criterion", "harmonics": "synthesis_harmonics"}
FILE_ROLES = ("capture", "static", "grf", "external_loads", "ik_setup", "scale_setup",
              "actuators")
#: The root elements of the OpenSim XML files a trial folder may hold, by role.
XML_ROLES = {"ExternalLoads": "external_loads", "InverseKinematicsTool": "ik_setup",
             "ScaleTool": "scale_setup", "ForceSet": "actuators"}


@dataclass(frozen=True)
class TrialSettings:
    """How one trial is analysed: the options of ``musclemotion analyze``.

    Attributes
    ----------
    start_s, end_s : float or None
        Time range on the capture's clock, s; None for the whole capture.
    lowpass_hz : float or None
        Low-pass cut-off of the coordinates, Hz; None for no filtering.
    criterion : {"pcsa", "activation"}
    exponent : float
    muscles : bool
        Whether to compute muscle forces.
    max_gap_frames : int
        Longest marker gap filled before IK, frames.
    """

    start_s: float | None = None
    end_s: float | None = None
    lowpass_hz: float | None = 6.0
    criterion: str = "pcsa"
    exponent: float = 2.0
    muscles: bool = True
    max_gap_frames: int = 10


@dataclass(frozen=True)
class SynthesisRequest:
    """The motions to synthesise from one trial's capture (``musclemotion synthesize``).

    Attributes
    ----------
    pairs : tuple of (float, float)
        (from, to) times on the capture's clock, s; empty for no synthesis.
    criterion : str
        One of :data:`SYNTHESIS_CRITERIA`.
    harmonics : int
        Fourier harmonics of every trajectory, 0 or more.
    samples : int
        Time samples of the optimisation, 5 or more.
    max_iterations : int
        BFGS iterations of the criterion stage.
    stabilise : bool
        Whether the postures and the motion are stabilised.
    """

    pairs: tuple[tuple[float, float], ...] = ()
    criterion: str = DEFAULT_CRITERION
    harmonics: int = 3
    samples: int = 21
    max_iterations: int = 60
    stabilise: bool = True

    def __post_init__(self) -> None:
        if self.criterion not in SYNTHESIS_CRITERIA:
            raise MuscleMotionError(
                f"synthesis criterion {self.criterion!r} is not one of "
                f"{', '.join(SYNTHESIS_CRITERIA)}",
                hint="The muscle force criterion of the analysis (pcsa, activation) goes in "
                "the settings, e.g. 'criterion=pcsa'." if self.criterion in ("pcsa",
                                                                             "activation")
                else None)
        if self.harmonics < 0 or self.samples < 5 or self.max_iterations < 1:
            raise MuscleMotionError("synthesis harmonics must be 0 or more, samples at least "
                                    "5 and iterations at least 1")
        folders = [synthesis_folder(*pair) for pair in self.pairs]
        if len(set(folders)) < len(folders):
            repeated = next(f for f in folders if folders.count(f) > 1)
            raise MuscleMotionError(f"two synthesis pairs would share the folder {repeated}",
                                    hint="Give each pair once (times to the millisecond).")
        for t_from, t_to in self.pairs:
            if not t_to > t_from:
                raise MuscleMotionError(f"synthesis {t_from:g}:{t_to:g} does not end after "
                                        "it starts")


def synthesis_folder(t_from: float, t_to: float) -> str:
    """The folder, inside its trial's, of the motion synthesised between two times."""
    return f"synthesis_{t_from:g}_{t_to:g}"


def parse_pair(text: str, item: str = "--synthesize") -> tuple[float, float]:
    """``"FROM:TO"`` (s) as a pair of floats.

    Raises
    ------
    MuscleMotionError
        Not two numbers, or not ending after it starts.
    """
    start, sep, end = text.partition(":")
    try:
        if not sep:
            raise ValueError
        pair = (float(start), float(end))
    except ValueError:
        raise MuscleMotionError(f"{item} {text!r} is not FROM:TO (times in s)",
                                item=item, hint="E.g. --synthesize 0.5:1.2") from None
    if not pair[1] > pair[0]:
        raise MuscleMotionError(f"{item} {text!r} does not end after it starts", item=item)
    return pair


def _table_synthesis(cells: dict, base: SynthesisRequest) -> SynthesisRequest:
    """``base`` with a table row's own synthesis cells applied."""
    froms = [c.strip() for c in cells.get("synthesize_from", "").split(";") if c.strip()]
    tos = [c.strip() for c in cells.get("synthesize_to", "").split(";") if c.strip()]
    values: dict = {}
    if froms or tos:
        if len(froms) != len(tos):
            raise MuscleMotionError(f"synthesize_from has {len(froms)} time(s), synthesize_to "
                                    f"{len(tos)}", hint="Give one 'to' for every 'from'.")
        try:
            values["pairs"] = tuple((float(a), float(b)) for a, b in zip(froms, tos,
                                                                          strict=True))
        except ValueError:
            raise MuscleMotionError(f"synthesize_from/to {';'.join(froms)!r} / "
                                    f"{';'.join(tos)!r} are not times in s",
                                    hint="E.g. '0.5; 1.4' and '1.2; 2.0'.") from None
    if cells.get("synthesis_criterion"):
        values["criterion"] = cells["synthesis_criterion"].lower()
    if cells.get("synthesis_harmonics"):
        try:
            values["harmonics"] = int(cells["synthesis_harmonics"])
        except ValueError:
            raise MuscleMotionError(f"harmonics {cells['synthesis_harmonics']!r} is not a "
                                    "whole number") from None
    return replace(base, **values)


@dataclass(frozen=True)
class Trial:
    """One trial of a study: its files and settings (picklable, for worker processes).

    Attributes
    ----------
    name : str
        Unique within the study; also the name of its result folder.
    capture : Path or None
    model : str
        A model file's path, or ``"default"`` / ``"child"``.
    static, grf, external_loads, ik_setup, scale_setup, actuators : Path or None
    settings : TrialSettings
    synthesis : SynthesisRequest
        The motions to synthesise after the analysis (none by default).
    problem : str or None
        Why the trial cannot run, found while reading the study; None if it can.
    """

    name: str
    capture: Path | None
    model: str = "default"
    static: Path | None = None
    grf: Path | None = None
    external_loads: Path | None = None
    ik_setup: Path | None = None
    scale_setup: Path | None = None
    actuators: Path | None = None
    settings: TrialSettings = field(default_factory=TrialSettings)
    synthesis: SynthesisRequest = field(default_factory=SynthesisRequest)
    problem: str | None = None

    def inputs(self) -> dict[str, Path]:
        """The trial's input files by role (the model where it is a file)."""
        files = {role: getattr(self, role) for role in FILE_ROLES}
        if not is_builtin(self.model):
            files["model"] = Path(self.model)
        return {role: path for role, path in files.items() if path is not None}


# ----------------------------------------------------------------------------------
# settings
# ----------------------------------------------------------------------------------

_TRUE = ("yes", "true", "1", "on")
_FALSE = ("no", "false", "0", "off")
SETTING_KEYS = {"start": "start_s", "end": "end_s", "lowpass": "lowpass_hz",
                "criterion": "criterion", "exponent": "exponent", "muscles": "muscles",
                "max_gap": "max_gap_frames"}


def parse_settings(text: str, base: TrialSettings, separator: str = ";") -> TrialSettings:
    """``base`` with the ``key=value`` pairs of ``text`` applied.

    Keys: ``start``, ``end`` (s), ``lowpass`` (Hz, 0 or ``none`` for no filter),
    ``criterion`` (``pcsa``/``activation``), ``exponent``, ``muscles`` (yes/no),
    ``max_gap`` (frames). Example: ``start=0.5; end=2; muscles=no``.

    Raises
    ------
    MuscleMotionError
        An unknown key or a value that does not parse (its message names both).
    """
    values = {}
    for part in text.split(separator):
        part = part.strip()
        if not part or part.startswith("#"):
            continue
        key, sep, value = (s.strip() for s in part.partition("="))
        if not sep:
            raise MuscleMotionError(f"setting {part!r} is not key=value",
                                    hint=f"Use e.g. 'start=0.5{separator} muscles=no'.")
        name = SETTING_KEYS.get(key.lower())
        if name is None:
            raise MuscleMotionError(f"unknown setting {key!r}",
                                    hint=f"Known settings: {', '.join(SETTING_KEYS)}.")
        values[name] = _setting_value(name, key, value)
    settings = replace(base, **values)
    if (settings.start_s is not None and settings.end_s is not None
            and settings.end_s <= settings.start_s):
        raise MuscleMotionError(f"end={settings.end_s} is not after start={settings.start_s}")
    return settings


def _setting_value(name: str, key: str, value: str):
    low = value.lower()
    try:
        if name == "muscles":
            if low not in _TRUE + _FALSE:
                raise ValueError
            return low in _TRUE
        if name == "criterion":
            if low not in ("pcsa", "activation"):
                raise ValueError
            return low
        if name == "max_gap_frames":
            number = int(value)
            if number < 0:
                raise ValueError
            return number
        if name == "lowpass_hz" and low in ("none", "0", "0.0", "off"):
            return None
        number = float(value)
        if name in ("lowpass_hz", "exponent") and not number > 0:
            raise ValueError
        return number
    except ValueError:
        raise MuscleMotionError(f"setting {key}={value!r} is not valid",
                                hint=f"See the settings of 'musclemotion batch --help' "
                                f"({', '.join(SETTING_KEYS)}).") from None


# ----------------------------------------------------------------------------------
# the study
# ----------------------------------------------------------------------------------


def read_study(study: str | Path, settings: TrialSettings | None = None,
               model: str = "default", exclude: Path | None = None,
               synthesis: SynthesisRequest | None = None) -> list[Trial]:
    """The trials of a study table (``.csv``) or study folder.

    Parameters
    ----------
    study : str or Path
    settings : TrialSettings, optional
        Every trial's settings unless its own row or ``settings.txt`` says otherwise.
    model : str
        The model of trials that name none.
    exclude : Path, optional
        A folder inside a study folder that is not a trial (the output folder).
    synthesis : SynthesisRequest, optional
        Every trial's syntheses unless its own row names pairs (its criterion and
        harmonics cells override those of this).

    Raises
    ------
    InputFileError
        No such table or folder, an unreadable table, unknown or missing columns, two
        trials with one name, a study without trials.
    """
    path = Path(study)
    settings = settings or TrialSettings()
    synthesis = synthesis or SynthesisRequest()
    if path.is_dir():
        trials = [replace(t, synthesis=synthesis)
                  for t in _from_folder(path, settings, model, exclude)]
    elif path.is_file():
        if path.suffix.lower() != ".csv":
            raise InputFileError("a study is a .csv study table or a folder of trial folders",
                                 path=path, hint="See 'musclemotion batch --help'.")
        trials = _from_table(path, settings, model, synthesis)
    else:
        raise InputFileError("no such study table or folder", path=path,
                             hint="Check the path.")
    if not trials:
        raise InputFileError("the study holds no trials", path=path,
                             hint="A study folder needs one subfolder per trial; a study "
                             "table one row per trial.")
    _check_unique(trials, path)
    return trials


def folder_name(trial_name: str) -> str:
    """The result folder of a trial: its name with anything but letters, digits, ``.``,
    ``-`` and ``_`` replaced by ``_``."""
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", trial_name.strip()).strip("._")
    return name or "trial"


def _check_unique(trials: list[Trial], path: Path) -> None:
    seen: dict[str, str] = {}
    for trial in trials:
        key = folder_name(trial.name).lower()
        if key in seen:
            raise InputFileError(
                f"trials {seen[key]!r} and {trial.name!r} would share the result folder "
                f"{folder_name(trial.name)!r}", path=path, item="trial",
                hint="Give every trial its own name.")
        seen[key] = trial.name


def _from_table(path: Path, settings: TrialSettings, model: str,
                synthesis: SynthesisRequest) -> list[Trial]:
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            rows = list(csv.reader(handle))
    except UnicodeDecodeError:
        raise InputFileError("is not UTF-8 text", path=path,
                             hint="Save the study table as CSV (UTF-8).") from None
    except OSError as exc:
        raise InputFileError(f"cannot be read ({exc.strerror})", path=path) from None
    rows = [r for r in rows if any(c.strip() for c in r) and not r[0].strip().startswith("#")]
    if not rows:
        raise InputFileError("the study table is empty", path=path)
    columns = [_column(c, path) for c in rows[0]]
    if "capture" not in columns:
        raise InputFileError("the study table has no 'capture' column", path=path,
                             item="header", hint=f"Columns: {', '.join(COLUMNS)}.")
    trials = []
    for number, row in enumerate(rows[1:], start=2):
        if len(row) > len(columns) and any(c.strip() for c in row[len(columns):]):
            raise InputFileError(f"row {number} has {len(row)} cells, the header "
                                 f"{len(columns)}", path=path, item=f"row {number}")
        cells = {col: row[i].strip() if i < len(row) else "" for i, col in enumerate(columns)}
        trials.append(_table_trial(cells, path.parent, settings, model, synthesis, number))
    return trials


def _column(name: str, path: Path) -> str:
    key = re.sub(r"[\s-]+", "_", name.strip().lower())
    key = ALIASES.get(key, key)
    if key not in COLUMNS:
        raise InputFileError(f"unknown column {name!r}", path=path, item="header",
                             hint=f"Columns: {', '.join(COLUMNS)}.")
    return key


def _table_trial(cells: dict, folder: Path, settings: TrialSettings, model: str,
                 synthesis: SynthesisRequest, number: int) -> Trial:
    def file(key: str) -> Path | None:
        value = cells.get(key, "")
        if not value:
            return None
        p = Path(value).expanduser()
        return p if p.is_absolute() else folder / p

    capture = file("capture")
    name = cells.get("trial") or (capture.stem if capture else f"row {number}")
    model_cell = cells.get("model", "")
    trial_model = model if not model_cell else (
        model_cell if is_builtin(model_cell) else str(file("model")))
    problem = None if capture else f"row {number} names no capture"
    try:
        trial_settings = parse_settings(cells.get("settings", ""), settings)
    except MuscleMotionError as error:
        trial_settings, problem = settings, f"settings of row {number}: {error}"
    try:
        trial_synthesis = _table_synthesis(cells, synthesis)
    except MuscleMotionError as error:
        trial_synthesis = synthesis
        problem = problem or f"synthesis of row {number}: {error}"
    return Trial(name=name, capture=capture, model=trial_model,
                 **{role: file(role) for role in FILE_ROLES if role != "capture"},
                 settings=trial_settings, synthesis=trial_synthesis, problem=problem)


def _from_folder(folder: Path, settings: TrialSettings, model: str,
                 exclude: Path | None) -> list[Trial]:
    excluded = exclude.resolve() if exclude is not None else None
    trials = []
    for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
        if sub.name.startswith((".", "_")) or sub.resolve() == excluded:
            continue
        trials.append(folder_trial(sub, settings, model))
    return trials


def folder_trial(sub: Path, settings: TrialSettings, model: str = "default") -> Trial:
    """The trial held by one trial folder (see the module docstring)."""
    files = sorted(f for f in sub.iterdir() if f.is_file() and not f.name.startswith("."))
    found: dict[str, Path | str] = {}
    problems: list[str] = []

    def put(role: str, candidates: list[Path]) -> None:
        if len(candidates) == 1:
            found[role] = candidates[0]
        elif candidates:
            problems.append(f"{len(candidates)} {role.replace('_', ' ')} files "
                            f"({', '.join(c.name for c in candidates)}); keep one")

    captures = [f for f in files if f.suffix.lower() in CAPTURE_SUFFIXES]
    statics = [f for f in captures if any(w in f.stem.lower() for w in STATIC_WORDS)]
    moving = [f for f in captures if f not in statics]
    if not moving:
        problems.append("no capture (.c3d or .trc) in the folder" if not captures
                        else "every capture is named as a static trial")
    put("capture", moving)
    put("static", statics)
    trc = found.get("capture") is not None and Path(found["capture"]).suffix.lower() == ".trc"
    if trc:  # a C3D carries its own force plates: its folder's .mot/.xml loads are unused
        put("grf", [f for f in files if f.suffix.lower() in GRF_SUFFIXES
                    and not any(w in f.stem.lower() for w in STATIC_WORDS)])
    models = [f for f in files if f.suffix.lower() == ".osim"
              or f.name.lower().endswith(MODEL_FILE_SUFFIX)]
    put("model", models)
    by_role: dict[str, list[Path]] = {}
    for f in files:
        if f.suffix.lower() == ".xml":
            role = XML_ROLES.get(_xml_kind(f))
            if role is not None and (trc or role != "external_loads"):
                by_role.setdefault(role, []).append(f)
    for role, candidates in by_role.items():
        put(role, candidates)
    trial_settings = settings
    settings_file = sub / SETTINGS_FILE
    if settings_file.is_file():
        try:
            text = settings_file.read_text(encoding="utf-8")
            trial_settings = parse_settings(text, settings, separator="\n")
        except (OSError, UnicodeDecodeError) as exc:
            problems.append(f"{SETTINGS_FILE} cannot be read ({exc})")
        except MuscleMotionError as error:
            problems.append(f"{SETTINGS_FILE}: {error}")
    model_value = str(found.pop("model")) if "model" in found else model
    return Trial(name=sub.name, capture=found.pop("capture", None), model=model_value,
                 settings=trial_settings,
                 problem=f"{sub}: " + "; ".join(problems) if problems else None,
                 **found)


def _xml_kind(path: Path) -> str | None:
    """The tool or set element an OpenSim XML file holds (or None if unreadable)."""
    from .xml_safe import parse_xml

    try:
        root = parse_xml(path)
    except MuscleMotionError:
        return None
    for element in [root] + list(root):
        if element.tag in XML_ROLES:
            return element.tag
    return None
