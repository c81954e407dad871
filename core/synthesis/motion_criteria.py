"""The criteria and the stability of a given motion: a captured one, or a synthesised one.

The optimiser prices a motion on its grid (:mod:`.objective`); to see how much cheaper the
synthesised motion is than the captured one, the captured frames between the same two
times are priced the same way. :func:`motion_criteria` evaluates the per-sample model of
:class:`.criteria.SampleModel` -- Newton-Euler torques with the paper's load sharing (its
smooth centroids, as the optimiser uses them), the smoothed PCSA muscle forces and the
activations -- and integrates each criterion's ``L`` with the trapezoidal rule over the
given times (the torque change as the sum of squared differences of consecutive samples
over their spacing), exactly as the criterion stage does, without its penalties and
without its normalisation. On the optimiser's grid motion
(:attr:`.result.SynthesisResult.grid_motion`) it gives the optimiser's
:attr:`~.result.SynthesisResult.criterion_value` (tested to 1e-6).

The torques are those the motion needs with the ground reaction shared between the feet
down by the paper's rule (the muscle criteria's muscles choosing the feet's internal
wrench, :meth:`.criteria.SampleModel.internal_wrench_columns`), for the real motion too
(not the measured plate forces): both motions are priced by one rule, so the ratio
compares the motions, not the rules.

Which feet are down at each frame of a captured motion follows from the contact events
between the two times (the capture's, the plates' or typed, :mod:`.boundary`) and the
feet down at the start: :func:`contact_from_events`, with a sample exactly at an event
counted as down, as the synthesis counts it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import DataMismatchError
from ..model import BodyModel
from ..zmp import Foot, default_feet
from .contact import full_state
from .criteria import CRITERIA, MUSCLE_CRITERIA, SampleModel
from .objective import _torque_change
from .phases import FOOT_STRIKE, GaitEvent
from .stabilise import motion_stability

__all__ = ["contact_from_events", "motion_criteria", "priced_criteria", "stability_summary"]


def priced_criteria(model: BodyModel, criteria: Sequence[str] = CRITERIA) -> tuple[str, ...]:
    """Those of ``criteria`` the model can price (the muscle criteria need muscles)."""
    return tuple(c for c in criteria if model.muscles or c not in MUSCLE_CRITERIA)


def _checked(model: BodyModel, times, q, qd, qdd, contact, feet):
    times = np.asarray(times, dtype=float)
    arrays = [np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd)]
    contact = np.asarray(contact, dtype=bool)
    T, n = times.size, model.n_coordinates
    for name, a in zip(("q", "qd", "qdd"), arrays, strict=True):
        if a.shape != (T, n):
            raise DataMismatchError(f"{name} must have shape ({T}, {n}) for model "
                                    f"{model.name!r} and {T} times, not {a.shape}", item=name)
    if contact.shape != (T, len(feet)):
        raise DataMismatchError(f"contact must have shape ({T}, {len(feet)}) (times x feet), "
                                f"not {contact.shape}", item="contact")
    if T > 1 and not (np.diff(times) > 0).all():
        raise DataMismatchError("the motion's times must increase", item="times")
    return times, *full_state(model, *arrays), contact


def _floor(model: BodyModel, feet, q: np.ndarray, floor: float | None) -> float:
    if floor is not None:
        return float(floor)
    from .boundary import contact_from_postures

    return contact_from_postures(model, feet, q[0], q[-1])[2]


def motion_criteria(model: BodyModel, times: np.ndarray, q: np.ndarray, qd: np.ndarray,
                    qdd: np.ndarray, contact: np.ndarray, *,
                    feet: tuple[Foot, ...] | None = None, floor: float | None = None,
                    criteria: Sequence[str] = CRITERIA,
                    floor_limits: bool = True) -> dict[str, float]:
    """The criteria ``J`` of a motion, as the optimiser integrates them.

    Parameters
    ----------
    model : BodyModel
    times : ndarray, shape (T,)
        s, increasing.
    q, qd, qdd : ndarray, shape (T, n)
        Coordinates (rad, m) and their rates; locked and coupled coordinates are
        completed here.
    contact : ndarray of bool, shape (T, n_f)
        Feet down (:func:`contact_from_events` for a captured motion).
    feet : tuple of Foot, optional
        Default :func:`musclemotion.core.zmp.default_feet`.
    floor : float, optional
        Floor height along up, m (the synthesis' ``boundary.floor``); default: the lowest
        sole point of the first and the last posture, as :mod:`.boundary` finds it.
    criteria : sequence of str
        Any of :data:`.criteria.CRITERIA`.
    floor_limits : bool
        Double support within the floor's limits under the muscle criteria
        (:attr:`.synthesize.SynthesisSettings.floor_limits`, whose default this is).

    Returns
    -------
    dict of str to float
        Criterion name to ``J``: ``torque`` N^2 m^2 s, ``torque-change`` N^2 m^2 / s,
        ``muscle-action`` s, ``muscle-work`` J.

    Raises
    ------
    DataMismatchError
        Arrays of the wrong shapes, times that do not increase.
    ModelError
        A muscle criterion on a model without muscles (:func:`priced_criteria`).
    """
    feet = default_feet(model) if feet is None else tuple(feet)
    times, q, qd, qdd, contact = _checked(model, times, q, qd, qdd, contact, feet)
    floor = _floor(model, feet, q, floor)
    wanted = tuple(dict.fromkeys(criteria))
    models = {c: SampleModel(model, feet, floor, c, q_reference=q[0],
                             floor_limits=floor_limits) for c in wanted}
    muscles = any(m.uses_muscles for m in models.values())
    # one evaluation serves every criterion: only the integrand differs
    muscle_model = next((m for m in models.values() if m.uses_muscles), None)
    any_model = muscle_model or next(iter(models.values()), None)
    if any_model is None:
        return {}
    out = any_model.evaluate(q, qd, qdd, contact, muscles=muscles,
                             capacity=any_model.capacity(times, contact))
    w = _trapezoid_weights(times)
    values = {}
    for name, sm in models.items():
        J = float(np.sum(w * sm.integrand(out)))
        if name == "torque-change" and times.size > 1:
            J += _torque_change(times, out.tau[:, sm.joints])[0]
        values[name] = J
    return values


def _trapezoid_weights(times: np.ndarray) -> np.ndarray:
    """Trapezoidal quadrature weights, s (as :func:`.layout.make_grid`), shape (T,)."""
    w = np.zeros(times.size)
    if times.size > 1:
        dt = np.diff(times)
        w[:-1] += dt / 2
        w[1:] += dt / 2
    return w


def stability_summary(model: BodyModel, times: np.ndarray, q: np.ndarray, qd: np.ndarray,
                      qdd: np.ndarray, contact: np.ndarray, *,
                      feet: tuple[Foot, ...] | None = None, floor: float | None = None
                      ) -> tuple[float, float]:
    """The paper's S (eq. 32) and the fraction of the samples with the ZMP in the support
    area, as :func:`.stabilise.motion_stability` (and the synthesis' result) finds them.

    Parameters are those of :func:`motion_criteria`.

    Returns
    -------
    S : float
        N m s.
    zmp_inside_fraction : float
        0 to 1.
    """
    feet = default_feet(model) if feet is None else tuple(feet)
    times, q, qd, qdd, contact = _checked(model, times, q, qd, qdd, contact, feet)
    samples = SampleModel(model, feet, _floor(model, feet, q, floor), "torque")
    st, S, _, _ = motion_stability(samples, times, q, qd, qdd, contact)
    inside = float(np.mean(st.inside)) if times.size else 0.0
    return float(S), inside


def contact_from_events(times: np.ndarray, foot_names: Sequence[str],
                        initial_contact: Sequence[bool],
                        events: Sequence[GaitEvent] = ()) -> np.ndarray:
    """Which feet are down at each time of a captured motion.

    Parameters
    ----------
    times : ndarray, shape (T,)
        s.
    foot_names : sequence of str
        The feet's names, in the order of the feet.
    initial_contact : sequence of bool
        Feet down at ``times[0]`` (:attr:`.boundary.BoundaryConditions.initial_contact`).
    events : sequence of GaitEvent
        Foot offs and strikes (:func:`.boundary.events_from_capture`,
        :func:`.boundary.events_from_plate_contacts`, ...); those not strictly between the
        first and the last time are ignored, and events of other feet too.

    Returns
    -------
    ndarray of bool, shape (T, n_f)
        A foot counts as down at a time exactly at its event (as the synthesis counts it).
    """
    times = np.asarray(times, dtype=float)
    names = list(foot_names)
    if len(initial_contact) != len(names):
        raise DataMismatchError(f"{len(initial_contact)} initial contacts for "
                                f"{len(names)} feet", item="initial_contact")
    contact = np.tile(np.asarray(initial_contact, dtype=bool), (times.size, 1))
    for e in sorted(events, key=lambda e: e.time):
        if e.foot not in names or not times.size or not times[0] < e.time < times[-1]:
            continue
        k = names.index(e.foot)
        down = e.kind == FOOT_STRIKE
        after = times > e.time + 1e-12
        contact[after, k] = down
        # at the event itself the foot is down, whichever way it goes
        contact[np.abs(times - e.time) <= 1e-12, k] = True
    return contact
