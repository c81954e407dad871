"""Force platforms of C3D files: the ground reaction from the analog channels, and back.

Types 1-4 (``FORCE_PLATFORM:TYPE``) are turned into the reaction on the body in the lab frame
(force, moment about the lab origin, centre of pressure, free torque), vectorised over
samples, from the channels and ``FORCE_PLATFORM:CORNERS/ORIGIN/CAL_MATRIX`` (type 4's
calibration matrix) and ``FPCOPPOLY`` (type 3, Kistler's COP correction), with the same
conventions as ezc3d's ``extract_forceplat_data``. :func:`type2_channels` is the inverse, the
six channels of a type-2 plate that :func:`.c3d.write_c3d` stores.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from musclemotion.core.capture import AnalogData, ForcePlate
from musclemotion.core.errors import InputFileError
from musclemotion.core.preprocess import cop_from_wrench

from .c3d_params import FORCE_UNITS, LENGTH_UNITS, MOMENT_UNITS, first_number, param_value


def force_plates(
    params, analog: AnalogData | None, length_scale: float, path: Path, threshold: float
) -> tuple[ForcePlate, ...]:
    """The file's force platforms as ground reactions on the body, in the lab frame.

    Parameters
    ----------
    params : dict
        ezc3d's parameters.
    analog : AnalogData or None
        The analog channels, already scaled (``ANALOG:SCALE/OFFSET/GEN_SCALE``).
    length_scale : float
        Metres per ``POINT:UNITS`` (corners, origins and moments use that unit).
    path : Path
        For error messages.
    threshold : float
        Vertical force under which a plate has no centre of pressure, N.

    Returns
    -------
    tuple of ForcePlate
        Force (N), moment about the lab origin (N m), centre of pressure (m) and free
        torque (N m), each (N, 3) at the analog rate.

    Raises
    ------
    InputFileError
        Plates not fully described, of an unsupported type, referring to missing
        channels, or of type 4 without a calibration matrix.
    """
    used = int(first_number(params, "FORCE_PLATFORM", "USED") or 0)
    if used == 0 or analog is None:
        return ()
    types = np.asarray(param_value(params, "FORCE_PLATFORM", "TYPE", []), dtype=int).ravel()
    corners = np.asarray(param_value(params, "FORCE_PLATFORM", "CORNERS", []), dtype=float)
    origins = np.asarray(param_value(params, "FORCE_PLATFORM", "ORIGIN", []), dtype=float)
    channels = np.asarray(param_value(params, "FORCE_PLATFORM", "CHANNEL", []), dtype=int)
    cal = np.asarray(param_value(params, "FORCE_PLATFORM", "CAL_MATRIX", []), dtype=float)
    poly = np.asarray(param_value(params, "FORCE_PLATFORM", "FPCOPPOLY", []), dtype=float).ravel()
    if types.size < used or corners.size < 12 * used or channels.ndim != 2:
        raise InputFileError(
            f"FORCE_PLATFORM says {used} plates but does not describe them all", path=path,
            item="FORCE_PLATFORM", hint="Export the trial again with its force-plate set-up.",
        )
    corners = corners.reshape(3, 4, -1)
    origins = origins.reshape(3, -1) if origins.size else np.zeros((3, used))
    plates = []
    for k in range(used):
        plate_type = int(types[k])
        if plate_type not in (1, 2, 3, 4):
            raise InputFileError(
                f"force plate {k + 1} is of type {plate_type}; types 1-4 are supported",
                path=path, item="FORCE_PLATFORM:TYPE",
            )
        n_ch = 8 if plate_type == 3 else 6
        idx = channels[:n_ch, k] - 1
        if np.any(idx < 0) or np.any(idx >= analog.values.shape[1]):
            raise InputFileError(
                f"force plate {k + 1} refers to analog channels that do not exist", path=path,
                item="FORCE_PLATFORM:CHANNEL",
            )
        cal_k = None
        if plate_type == 4 and cal.size == 0:
            cal_k = np.eye(6)  # Motion Analysis writes none: channels already calibrated
        elif plate_type == 4:
            if cal.size < 36 * (k + 1):
                raise InputFileError(
                    f"force plate {k + 1} is of type 4 but has no calibration matrix",
                    path=path, item="FORCE_PLATFORM:CAL_MATRIX",
                )
            cal_k = cal.reshape(6, 6, -1)[:, :, k]
        signals = _plate_signals(analog, idx, plate_type, cal_k, length_scale)
        poly_k = None
        if plate_type == 3 and poly.size >= 12 * (k + 1):
            poly_k = poly[12 * k : 12 * (k + 1)]
        plates.append(_lab_wrench(
            signals, plate_type, corners[:, :, k].T * length_scale,
            origins[:, k] * length_scale, poly_k, length_scale,
        ))
    # Channels may hold the load on the plate or (as in most Vicon files, Fz < 0 when
    # loaded) the reaction on the body: the reaction is the one pointing up, decided once
    # for the file (all its plates come from one system).
    total_up = sum(float(np.sum(on_plate @ up)) for on_plate, _m, _c, up in plates)
    sign = 1.0 if total_up >= 0 else -1.0
    out = []
    for k, (on_plate, moment, corner_xyz, up) in enumerate(plates):
        force, moment = sign * on_plate, sign * moment
        cop, torque = cop_from_wrench(force, moment, corner_xyz.mean(axis=0), up, threshold)
        out.append(ForcePlate(
            name=f"FP{k + 1}", rate_hz=float(analog.rate_hz), force=force, moment=moment,
            cop=cop, free_torque=torque, corners=corner_xyz, plate_type=int(types[k]),
        ))
    return tuple(out)


def _plate_signals(
    analog: AnalogData, idx: np.ndarray, plate_type: int, cal: np.ndarray | None,
    length_scale: float,
) -> np.ndarray:
    """A plate's channels in SI units (N, N m, m), shape (N, 6) or (N, 8).

    Units come from ANALOG:UNITS where they are force, moment or length units; otherwise
    (and always after a type-4 calibration matrix, which maps the stored values, often
    volts, to force and moment) newtons and newton x POINT:UNITS, as ezc3d assumes.
    """
    values = analog.values[:, idx]
    if plate_type == 4:
        values = values @ cal.T
        return values * np.array([1.0] * 3 + [length_scale] * 3)
    factors = []
    for position, channel in enumerate(idx):
        unit = analog.units[channel].strip().lower()
        is_moment = plate_type == 2 and position >= 3 or plate_type == 1 and position == 5
        is_length = plate_type == 1 and position in (3, 4)
        if unit in FORCE_UNITS and not (is_moment or is_length):
            factors.append(FORCE_UNITS[unit])
        elif unit in MOMENT_UNITS and is_moment:
            factors.append(MOMENT_UNITS[unit])
        elif unit in LENGTH_UNITS and is_length:
            factors.append(LENGTH_UNITS[unit])
        else:
            factors.append(length_scale if (is_moment or is_length) else 1.0)
    return values * np.array(factors)


def plate_rotation(corners: np.ndarray) -> np.ndarray:
    """Columns: the plate's x, y, z axes in the lab, from its corners (4, 3).

    C3D numbers the corners (+x,+y), (-x,+y), (-x,-y), (+x,-y) in plate coordinates,
    so x = c1 - c2 and y = c1 - c4 (ezc3d's convention); z = x cross y points into the
    plate for the usual layouts.
    """
    x = corners[0] - corners[1]
    y = corners[0] - corners[3]
    z = np.cross(x, y)
    y = np.cross(z, x)
    return np.column_stack([x / np.linalg.norm(x), y / np.linalg.norm(y), z / np.linalg.norm(z)])


def _lab_wrench(
    signals: np.ndarray,
    plate_type: int,
    corners: np.ndarray,
    origin: np.ndarray,
    poly: np.ndarray | None,
    length_scale: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A plate's measured force and its moment about the lab origin, in the lab.

    From the channels in SI units (N, N m, m), plate axes. The moment channels (types 2,
    4) are about the transducer origin, at ``-o`` from the surface centre, where ``o`` is
    ``FORCE_PLATFORM:ORIGIN`` taken with a negative z (ezc3d negates an ORIGIN whose z is
    positive, the AMTI habit); the moment about the surface centre is ``M_c = M + F x o``.

    Returns
    -------
    force : ndarray (N, 3), N
    moment : ndarray (N, 3), N m, about the lab origin
    corners : ndarray (4, 3), m
    up : ndarray (3,), the surface's upward normal (the plate's z axis points down into it)
    """
    o = -origin if origin[2] > 0 else origin.copy()
    if plate_type == 1:
        o[:2] = 0.0
    force_p, moment_c = _plate_frame_wrench(signals, plate_type, o, poly, length_scale)
    rotation = plate_rotation(corners)
    centre = corners.mean(axis=0)
    on_plate = force_p @ rotation.T
    moment = moment_c @ rotation.T + np.cross(centre, on_plate)
    return on_plate, moment, corners, -rotation[:, 2]


def _plate_frame_wrench(
    ch: np.ndarray, plate_type: int, o: np.ndarray, poly: np.ndarray | None,
    length_scale: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray]:
    """Force on the plate and its moment about the surface centre, plate axes, (N, 3) each."""
    if plate_type == 1:  # Fx Fy Fz, COPx COPy (m, from the centre), Tz
        force = ch[:, 0:3]
        cop = np.column_stack([ch[:, 3], ch[:, 4], np.zeros(len(ch))])
        torque = np.column_stack([np.zeros(len(ch)), np.zeros(len(ch)), ch[:, 5]])
        return force, np.cross(cop, force) + torque
    if plate_type == 3:  # Kistler: fx12 fx34 fy14 fy23 fz1 fz2 fz3 fz4; o = (a, b, az0)
        a, b, az0 = o[0], o[1], o[2]
        force = np.column_stack([ch[:, 0] + ch[:, 1], ch[:, 2] + ch[:, 3], ch[:, 4:8].sum(axis=1)])
        moment = np.column_stack([
            b * (ch[:, 4] + ch[:, 5] - ch[:, 6] - ch[:, 7]),
            a * (ch[:, 5] + ch[:, 6] - ch[:, 4] - ch[:, 7]),
            b * (ch[:, 1] - ch[:, 0]) + a * (ch[:, 2] - ch[:, 3]),
        ])
        moment_c = moment + np.cross(force, np.array([0.0, 0.0, az0]))
        if poly is not None and np.any(poly):
            moment_c = _kistler_cop_correction(force, moment_c, poly, length_scale)
        return force, moment_c
    force, moment = ch[:, :3], ch[:, 3:6]  # types 2 and 4 (calibrated already)
    return force, moment + np.cross(force, o)


def _kistler_cop_correction(
    force: np.ndarray, moment_c: np.ndarray, p: np.ndarray, length_scale: float
) -> np.ndarray:
    """Apply Kistler's COP polynomial (FORCE_PLATFORM:FPCOPPOLY, 12 numbers) to the moment.

    The corrected COP is that of the Kistler manual as ezc3d applies it (coordinates in
    the file's length unit); the moment about the centre is rebuilt so that it places the
    reaction there, keeping the free torque.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        x = -moment_c[:, 1] / force[:, 2] / length_scale
        y = moment_c[:, 0] / force[:, 2] / length_scale
    dx = (p[0] * y**4 + p[1] * y**2 + p[2]) * x**3 + (p[3] * y**4 + p[4] * y**2 + p[5]) * x
    dy = (p[6] * x**4 + p[7] * x**2 + p[8]) * y**3 + (p[9] * x**4 + p[10] * x**2 + p[11]) * y
    x, y = (x - dx) * length_scale, (y - dy) * length_scale
    free = moment_c[:, 2] - (x * force[:, 1] - y * force[:, 0])
    cop = np.column_stack([x, y, np.zeros(len(x))])
    corrected = np.cross(cop, force) + np.column_stack([np.zeros(len(x)), np.zeros(len(x)), free])
    return np.where(np.isfinite(corrected), corrected, moment_c)


def type2_channels(plate: ForcePlate, depth: float) -> np.ndarray:
    """The six channels of a type-2 plate (force on the plate N, moment about a transducer
    ``depth`` m under the surface centre, N m) that give ``plate``'s ground reaction.

    Returns
    -------
    ndarray, shape (N, 6)
    """
    rotation = plate_rotation(plate.corners)
    centre = plate.corners.mean(axis=0)
    moment_c = plate.moment - np.cross(centre, plate.force)  # reaction, about the centre
    force_p = -plate.force @ rotation  # load on the plate, plate axes
    moment_cp = -moment_c @ rotation
    o = np.array([0.0, 0.0, -depth])  # transducer -> surface centre, plate axes (z down)
    moment_t = moment_cp - np.cross(force_p, o)
    return np.concatenate([force_p, moment_t], axis=1)
