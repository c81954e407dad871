"""musclemotion's own model file: readable JSON, versioned, each number's source beside it.

A file (``*.mmodel.json``) holds one :class:`~musclemotion.core.model.BodyModel`; see
``docs/model_file_format.md`` for the layout. :func:`write_model_file` writes it through
:mod:`.atomic`; :func:`read_model_file` reads and validates it, raising
:class:`~musclemotion.core.errors.InputFileError` that names the file and the element
(``muscles[12] (vas_int_r).path.points[3]``) for anything missing, mistyped or
inconsistent.

Functions (joint transform functions, moving path points, passive moments) are stored
as ``{"type": ..., <parameters>}`` objects; the mapping between the classes of
:mod:`musclemotion.core.functions` (and the built-in body's ``ExpSum``) and those objects
is kept here.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np

from musclemotion.core import functions as fn
from musclemotion.core.errors import InputFileError
from musclemotion.core.model import (
    Body,
    BodyModel,
    Coordinate,
    CoordinateCoupler,
    Joint,
    Marker,
    Muscle,
    MusclePath,
    PassiveJointMoment,
    PathPoint,
    PathWrap,
    TransformAxis,
    WrapObject,
)

from .atomic import atomic_open

FORMAT = "musclemotion-model"
FORMAT_VERSION = 1
SUFFIX = ".mmodel.json"
UNITS = {"length": "m", "mass": "kg", "angle": "rad", "force": "N", "time": "s",
         "inertia": "kg m^2 about the centre of mass, body frame", "pcsa": "m^2",
         "stiffness": "N/m (tendon), N/m^2 (parallel element)"}

# --------------------------------------------------------------------------- functions

def function_to_spec(function) -> dict | None:
    """The plain-data form of a function (:func:`musclemotion.core.functions.to_spec`);
    ``None`` for the identity."""
    return None if function is None else fn.to_spec(function)


def function_from_spec(spec):
    """Inverse of :func:`function_to_spec`; raises ``ValueError`` if malformed."""
    if spec is None:
        return None
    if not isinstance(spec, dict) or "type" not in spec:
        raise ValueError("a function must be an object with a 'type'")
    try:
        return fn.from_spec(spec)
    except KeyError as error:
        raise ValueError(f"function of type {spec['type']!r} lacks {error}") from None
    except TypeError as error:
        raise ValueError(f"function of type {spec['type']!r}: {error}") from None


# --------------------------------------------------------------------------- writing


def _num(x: float):
    x = float(x)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if math.isnan(x):
        raise ValueError("NaN cannot be written")
    return x


def _vec(a) -> list:
    return [_num(v) for v in np.asarray(a, dtype=float).ravel()]


def _mat(a) -> list:
    return [_vec(row) for row in np.asarray(a, dtype=float)]


def model_to_dict(model: BodyModel, sources: dict | None = None) -> dict:
    """The JSON-ready content of a model file.

    Parameters
    ----------
    model : BodyModel
    sources : dict, optional
        Citations ``{table: {element name: text}}`` (tables ``bodies``, ``joints``,
        ``coordinates``, ``markers``, ``muscles``, ``passive_moments``); for the built-in
        body they default to :func:`musclemotion.core.builtin_model.provenance.element_sources`.
    """
    if sources is None and model.name in ("default", "child"):
        from musclemotion.core.builtin_model.provenance import element_sources

        sources = element_sources(model)
    sources = sources or {}
    bn, cn = model.body_names, model.coordinate_names
    jn = tuple(j.name for j in model.joints)

    def src(table, name):
        return sources.get(table, {}).get(name, "")

    def point(p: PathPoint) -> dict:
        d = {"name": p.name, "body": bn[p.body], "kind": p.kind, "location": _vec(p.location)}
        if p.kind == "conditional":
            d["coordinate"] = cn[p.coordinate]
            d["active_range"] = _vec(p.active_range)
        if p.kind == "moving":
            coords = p.moving_coordinates or (p.coordinate,) * 3
            d["moving_functions"] = [function_to_spec(f) for f in p.moving_functions]
            d["moving_coordinates"] = [None if c is None else cn[c] for c in coords]
        return d

    def muscle(m: Muscle) -> dict:
        params = {k: (_num(v) if isinstance(v, (int, float, np.floating)) else v)
                  for k, v in m.parameters.items() if k != "source"}
        return {
            "name": m.name, "source": m.parameters.get("source", src("muscles", m.name)),
            "model": m.model, "max_isometric_force": _num(m.max_isometric_force),
            "optimal_fiber_length": _num(m.optimal_fiber_length),
            "tendon_slack_length": _num(m.tendon_slack_length),
            "pennation_angle": _num(m.pennation_angle),
            "max_contraction_velocity": _num(m.max_contraction_velocity),
            "pcsa": None if m.pcsa is None else _num(m.pcsa), "parameters": params,
            "path": {"points": [point(p) for p in m.path.points],
                     "wraps": [{"wrap_object": model.wrap_objects[w.wrap_object].name,
                                "method": w.method, "range": list(w.range)}
                               for w in m.path.wraps]},
        }

    return {
        "format": FORMAT, "format_version": FORMAT_VERSION, "name": model.name,
        "source": model.source, "units": UNITS, "up_axis": model.up_axis,
        "gravity": _vec(model.gravity), "warnings": list(model.warnings),
        "bodies": [{"name": b.name, "source": src("bodies", b.name), "mass": _num(b.mass),
                    "com": _vec(b.com), "inertia": _mat(b.inertia)} for b in model.bodies],
        "joints": [{"name": j.name, "source": src("joints", j.name), "kind": j.kind,
                    "parent": bn[j.parent], "child": bn[j.child], "X_parent": _mat(j.X_parent),
                    "X_child": _mat(j.X_child),
                    "axes": [{"kind": a.kind, "axis": _vec(a.axis),
                              "coordinates": [cn[c] for c in a.coordinates],
                              "function": function_to_spec(a.function)} for a in j.axes]}
                   for j in model.joints],
        "coordinates": [{"name": c.name, "source": src("coordinates", c.name),
                         "joint": jn[c.joint], "kind": c.kind, "default": _num(c.default),
                         "range": _vec(c.range), "locked": c.locked, "clamped": c.clamped}
                        for c in model.coordinates],
        "couplers": [{"name": k.name, "dependent": cn[k.dependent],
                      "independent": [cn[i] for i in k.independent],
                      "function": function_to_spec(k.function)} for k in model.couplers],
        "markers": [{"name": m.name, "source": src("markers", m.name), "body": bn[m.body],
                     "offset": _vec(m.offset), "fixed": m.fixed} for m in model.markers],
        "wrap_objects": [{"name": w.name, "body": bn[w.body], "kind": w.kind,
                          "X_body": _mat(w.X_body),
                          "dimensions": {k: (_vec(v) if np.ndim(v) else _num(v))
                                         for k, v in w.dimensions.items()},
                          "quadrant": w.quadrant, "active": w.active}
                         for w in model.wrap_objects],
        "muscles": [muscle(m) for m in model.muscles],
        "passive_moments": [{"name": p.name, "source": p.source or src("passive_moments",
                                                                         p.name),
                             "coordinate": cn[p.coordinate],
                             "depends_on": [cn[i] for i in p.depends_on],
                             "function": function_to_spec(p.function)}
                            for p in model.passive_moments],
    }


def write_model_file(path: str | os.PathLike, model: BodyModel,
                     sources: dict | None = None) -> Path:
    """Write ``model`` to ``path`` (atomically); returns the path."""
    path = Path(path)
    content = model_to_dict(model, sources)
    text = _NUMBER_LIST.sub(_one_line, json.dumps(content, indent=1, allow_nan=False))
    with atomic_open(path, "w") as handle:
        handle.write(text + "\n")
    return path


# lists of plain numbers (and the "inf" strings of unbounded ranges) go on one line
_ITEM = r'(?:-?[0-9.eE+-]+|"-?inf")'
_NUMBER_LIST = re.compile(r"\[(\s*" + _ITEM + r"(?:,\s*" + _ITEM + r")*)\s*\]")


def _one_line(match: re.Match) -> str:
    return "[" + " ".join(match.group(1).split()) + "]"


# --------------------------------------------------------------------------- reading


class _Reader:
    """Validating access to the parsed JSON, with element paths for error messages."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, message: str, hint: str | None = None):
        raise InputFileError(message, path=self.path, item=where or None,
                             hint=hint or "Fix the element or write the file again with "
                                          "musclemotion.")

    def get(self, obj, key, where, kind=None, default=...):
        if not isinstance(obj, dict):
            self.fail(where, "is not an object")
        if key not in obj:
            if default is not ...:
                return default
            self.fail(where, f"lacks {key!r}")
        value = obj[key]
        if kind is not None and not isinstance(value, kind):
            self.fail(f"{where}.{key}", f"must be {getattr(kind, '__name__', kind)}")
        return value

    def number(self, obj, key, where, default=...) -> float:
        value = self.get(obj, key, where, default=default)
        if value is default and default is not ...:
            return default
        if isinstance(value, str) and value in ("inf", "-inf"):
            return float(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(f"{where}.{key}", f"must be a number, not {value!r}")
        if not math.isfinite(value):
            self.fail(f"{where}.{key}", "must be finite")
        return float(value)

    def array(self, obj, key, where, shape) -> np.ndarray:
        value = self.get(obj, key, where)
        try:
            a = np.array([[float(x) if not isinstance(x, str) else float(x) for x in row]
                          for row in value] if len(shape) == 2 else
                         [float(x) for x in value], dtype=float)
        except (TypeError, ValueError):
            self.fail(f"{where}.{key}", f"must be numbers of shape {shape}")
        if a.shape != shape:
            self.fail(f"{where}.{key}", f"must have shape {shape}, not {a.shape}")
        return a

    def name_index(self, names: dict, value, where, what) -> int:
        if value not in names:
            self.fail(where, f"refers to unknown {what} {value!r}")
        return names[value]

    def function(self, spec, where):
        try:
            return function_from_spec(spec)
        except ValueError as error:
            self.fail(where, str(error))

    def items(self, doc, key, where=""):
        value = self.get(doc, key, where, list, default=[])
        for i, item in enumerate(value):
            name = item.get("name") if isinstance(item, dict) else None
            label = f"{key}[{i}]" + (f" ({name})" if name else "")
            if not isinstance(item, dict):
                self.fail(label, "is not an object")
            yield label, item


def read_model_file(path: str | os.PathLike) -> BodyModel:
    """Read and validate a model file written by :func:`write_model_file`.

    Raises
    ------
    InputFileError
        Missing or unreadable file, not JSON, another format or a newer version, or any
        element missing, of the wrong type or inconsistent (the message names it).
    """
    path = Path(path)
    r = _Reader(path)
    if not path.is_file():
        raise InputFileError("no such model file", path=path, hint="Check the path.")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        r.fail("", "is not UTF-8 text", "Give a .mmodel.json file written by musclemotion.")
    except json.JSONDecodeError as error:
        r.fail(f"line {error.lineno} column {error.colno}", f"is not valid JSON ({error.msg})",
               "Give a .mmodel.json file written by musclemotion.")
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        r.fail("format", f"is not a {FORMAT} file",
               "Give a .mmodel.json file written by musclemotion.")
    version = doc.get("format_version")
    if not isinstance(version, int) or isinstance(version, bool):
        r.fail("format_version", "is missing or not an integer")
    if version > FORMAT_VERSION:
        r.fail("format_version", f"is {version}, newer than this musclemotion reads "
                                 f"({FORMAT_VERSION})", "Update musclemotion.")
    return _read_model(r, doc)


def _read_model(r: _Reader, doc: dict) -> BodyModel:
    bodies = []
    for where, b in r.items(doc, "bodies"):
        mass = r.number(b, "mass", where)
        if mass < 0:
            r.fail(f"{where}.mass", "must not be negative")
        bodies.append(Body(r.get(b, "name", where, str), mass, r.array(b, "com", where, (3,)),
                           r.array(b, "inertia", where, (3, 3))))
    if not bodies or bodies[0].name != "ground":
        r.fail("bodies[0]", "must be 'ground'")
    body_names = {b.name: i for i, b in enumerate(bodies)}
    if len(body_names) != len(bodies):
        r.fail("bodies", "has repeated names")
    joint_names = {j.get("name"): i for i, j in enumerate(doc.get("joints", []))
                   if isinstance(j, dict)}
    coordinates = []
    for where, c in r.items(doc, "coordinates"):
        rng = r.array(c, "range", where, (2,))
        coordinates.append(Coordinate(
            r.get(c, "name", where, str),
            r.name_index(joint_names, r.get(c, "joint", where), f"{where}.joint", "joint"),
            r.get(c, "kind", where, str), r.number(c, "default", where),
            (float(rng[0]), float(rng[1])), bool(r.get(c, "locked", where, bool, False)),
            bool(r.get(c, "clamped", where, bool, True))))
    coord_names = {c.name: i for i, c in enumerate(coordinates)}
    joints = []
    for where, j in r.items(doc, "joints"):
        axes = []
        for k, a in enumerate(r.get(j, "axes", where, list)):
            aw = f"{where}.axes[{k}]"
            kind = r.get(a, "kind", aw, str)
            if kind not in ("rotation", "translation"):
                r.fail(f"{aw}.kind", f"must be 'rotation' or 'translation', not {kind!r}")
            coords = tuple(r.name_index(coord_names, c, f"{aw}.coordinates", "coordinate")
                           for c in r.get(a, "coordinates", aw, list))
            axes.append(TransformAxis(kind, r.array(a, "axis", aw, (3,)), coords,
                                      r.function(a.get("function"), f"{aw}.function")))
        parent = r.name_index(body_names, r.get(j, "parent", where), f"{where}.parent", "body")
        child = r.name_index(body_names, r.get(j, "child", where), f"{where}.child", "body")
        if parent >= child:
            r.fail(where, "parent must come before child in 'bodies'")
        joints.append(Joint(r.get(j, "name", where, str), r.get(j, "kind", where, str),
                            parent, child, r.array(j, "X_parent", where, (4, 4)),
                            r.array(j, "X_child", where, (4, 4)), tuple(axes)))
    markers = [Marker(r.get(m, "name", w, str),
                      r.name_index(body_names, r.get(m, "body", w), f"{w}.body", "body"),
                      r.array(m, "offset", w, (3,)), bool(r.get(m, "fixed", w, bool, False)))
               for w, m in r.items(doc, "markers")]
    wraps = []
    for w, o in r.items(doc, "wrap_objects"):
        dims = {k: (tuple(v) if isinstance(v, list) else float(v))
                for k, v in r.get(o, "dimensions", w, dict).items()}
        wraps.append(WrapObject(r.get(o, "name", w, str),
                                r.name_index(body_names, r.get(o, "body", w), f"{w}.body",
                                             "body"),
                                r.get(o, "kind", w, str), r.array(o, "X_body", w, (4, 4)), dims,
                                r.get(o, "quadrant", w, str, "all"),
                                bool(r.get(o, "active", w, bool, True))))
    wrap_names = {w.name: i for i, w in enumerate(wraps)}
    muscles = [_read_muscle(r, w, m, body_names, coord_names, wrap_names)
               for w, m in r.items(doc, "muscles")]
    couplers = [CoordinateCoupler(
        r.get(k, "name", w, str),
        r.name_index(coord_names, r.get(k, "dependent", w), f"{w}.dependent", "coordinate"),
        tuple(r.name_index(coord_names, c, f"{w}.independent", "coordinate")
              for c in r.get(k, "independent", w, list)),
        r.function(r.get(k, "function", w), f"{w}.function")) for w, k in r.items(doc,
                                                                                   "couplers")]
    passive = [PassiveJointMoment(
        r.get(p, "name", w, str),
        r.name_index(coord_names, r.get(p, "coordinate", w), f"{w}.coordinate", "coordinate"),
        tuple(r.name_index(coord_names, c, f"{w}.depends_on", "coordinate")
              for c in r.get(p, "depends_on", w, list)),
        r.function(r.get(p, "function", w), f"{w}.function"), r.get(p, "source", w, str, ""))
        for w, p in r.items(doc, "passive_moments")]
    return BodyModel(
        name=r.get(doc, "name", "", str), bodies=tuple(bodies), joints=tuple(joints),
        coordinates=tuple(coordinates), markers=tuple(markers), muscles=tuple(muscles),
        wrap_objects=tuple(wraps), couplers=tuple(couplers), passive_moments=tuple(passive),
        gravity=r.array(doc, "gravity", "", (3,)), up_axis=r.get(doc, "up_axis", "", str, "Y"),
        source=r.get(doc, "source", "", str, ""),
        warnings=tuple(r.get(doc, "warnings", "", list, [])))


def _read_muscle(r: _Reader, where, m, body_names, coord_names, wrap_names) -> Muscle:
    path = r.get(m, "path", where, dict)
    points = []
    for k, p in enumerate(r.get(path, "points", f"{where}.path", list)):
        pw = f"{where}.path.points[{k}]"
        kind = r.get(p, "kind", pw, str)
        body = r.name_index(body_names, r.get(p, "body", pw), f"{pw}.body", "body")
        loc = r.array(p, "location", pw, (3,))
        name = r.get(p, "name", pw, str)
        if kind == "fixed":
            points.append(PathPoint(name, body, loc))
        elif kind == "conditional":
            c = r.name_index(coord_names, r.get(p, "coordinate", pw), f"{pw}.coordinate",
                             "coordinate")
            rng = r.array(p, "active_range", pw, (2,))
            points.append(PathPoint(name, body, loc, kind, c, (float(rng[0]), float(rng[1]))))
        elif kind == "moving":
            specs = r.get(p, "moving_functions", pw, list)
            names = r.get(p, "moving_coordinates", pw, list)
            if len(specs) != 3 or len(names) != 3:
                r.fail(pw, "a moving point needs three moving_functions and coordinates")
            functions = tuple(r.function(s, f"{pw}.moving_functions[{i}]")
                              for i, s in enumerate(specs))
            coords = tuple(None if c is None else r.name_index(
                coord_names, c, f"{pw}.moving_coordinates", "coordinate") for c in names)
            first = next((c for c in coords if c is not None), None)
            points.append(PathPoint(name, body, loc, kind, first, None, functions, coords))
        else:
            r.fail(f"{pw}.kind", f"must be fixed, conditional or moving, not {kind!r}")
    if len(points) < 2:
        r.fail(f"{where}.path.points", "a path needs at least two points")
    wraps = tuple(PathWrap(r.name_index(wrap_names, r.get(w, "wrap_object", where),
                                        f"{where}.path.wraps", "wrap object"),
                           r.get(w, "method", where, str, "hybrid"),
                           tuple(r.get(w, "range", where, list, [-1, -1])))
                  for w in r.get(path, "wraps", f"{where}.path", list, []))
    params = dict(r.get(m, "parameters", where, dict, {}))
    source = r.get(m, "source", where, str, "")
    if source:
        params["source"] = source
    values = {k: r.number(m, k, where) for k in (
        "max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
        "pennation_angle", "max_contraction_velocity")}
    for k in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length"):
        if values[k] <= 0:
            r.fail(f"{where}.{k}", "must be positive")
    pcsa = m.get("pcsa")
    if pcsa is not None:
        pcsa = r.number(m, "pcsa", where)
    return Muscle(name=r.get(m, "name", where, str), model=r.get(m, "model", where, str),
                  path=MusclePath(tuple(points), wraps), pcsa=pcsa, parameters=params,
                  **values)
