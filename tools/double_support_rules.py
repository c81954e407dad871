"""Price motions under six rules for sharing the ground reaction in double support.

Prints the muscle-action criterion ``J`` of two motions, with the muscles it charges
most, under each rule:

- ``paper``: each foot gets the fraction ``w_k`` of the whole wrench (inverse distances
  from the centre of mass's vertical projection), so each foot's share acts at the ZMP,
  between the feet -- the paper's section 3.5 read literally, the synthesis' rule until
  2026-12-23;
- ``lever``: ``w_k`` of the force at foot k's contact centroid, the moment those forces
  leave unbalanced shared by ``w_k``;
- ``a-frame``: ``w_k`` of the vertical force at foot k's centroid, pointing at the point of
  the reaction's line of action at the centre of mass's height (each leg pushes along
  itself); what does not add up shared by ``w_k``;
- ``pairs``: the ``paper`` split plus the internal wrench between the feet that the
  muscle-force problem chooses
  (:meth:`musclemotion.core.synthesis.criteria.SampleModel.internal_wrench_columns`; the
  synthesis' rule from 2026-12-23, its default until the ninth session, now
  ``--no-floor-limits``);
- ``pairs-zmp``: the same with the distances measured from the ZMP, the centre of
  gravity projected along the reaction (``SampleModel(zmp_sharing=True)``);
- ``floor``: the split as an unknown of the muscle-force problem within the floor's
  limits, every sole point pushing and none pulling, a foot unloading before its
  foot-off and loading after its strike (:mod:`musclemotion.core.synthesis.floor`; the
  synthesis' default since 2026-12-25, ninth session).

The motions: the captured half cycle of ``gait2354_walk`` carried onto the adult body (as
``examples/gait.py``), and the squat of ``examples/squat.py`` synthesised under minimum
muscle action with small settings (with the synthesis' own rule). Each fixed rule prices
one of them high: the split of the reaction between two feet is a closed chain's
indeterminacy, which the muscles, not a fixed rule, settle.

Usage::

    .venv/bin/python tools/double_support_rules.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "examples"))

RULES = ("paper", "lever", "a-frame", "pairs", "pairs-zmp", "floor")


def shares(rule: str, need, weights, centroids, com, up, floor) -> np.ndarray:
    """Each foot's wrench (F, n_f, 6), ``[moment about the origin; force]``."""
    if rule == "paper":
        return weights[..., None] * need[:, None, :]
    f = need[:, 3:]
    if rule == "lever":
        force = weights[..., None] * f[:, None, :]
    else:
        fv = f @ up
        c0 = floor * up
        n_c = need[:, :3] - np.cross(c0, f)
        h = com @ up - floor
        towards = (np.cross(up, n_c)[:, None, :] + fv[:, None, None] * (c0 - centroids)
                   + h[:, None, None] * f[:, None, :])
        height = np.maximum((com[:, None, :] - centroids) @ up, 0.05)
        force = weights[..., None] * towards / height[..., None]
        force = force + weights[..., None] * (f - force.sum(axis=1))[:, None, :]
    moment = np.cross(centroids, force)
    moment = moment + weights[..., None] * (need[:, :3] - moment.sum(axis=1))[:, None, :]
    return np.concatenate([moment, force], axis=-1)


def price(model, feet, floor, times, q, qd, qdd, contact) -> dict:
    """The muscle-action integrand per sample under each rule, and the top muscles."""
    from musclemotion.core.synthesis.criteria import SampleModel

    sm = SampleModel(model, feet, floor, "muscle-action", q_reference=q[0],
                     internal_wrench=False, zmp_sharing=False)
    out = sm.evaluate(q, qd, qdd, contact, muscles=False)
    centroids = sm.contact_centroids(out.sole)
    need = out.foot_wrench.sum(axis=1)
    J = sm.load_jacobians(q)
    from musclemotion.core.kinematics import body_transforms

    X = body_transforms(model, q)
    w = np.gradient(times)
    names = [m.name for m in model.muscles]
    result = {}
    for rule in RULES:
        if rule in ("pairs", "pairs-zmp", "floor"):
            free = SampleModel(model, feet, floor, "muscle-action", q_reference=q[0],
                               zmp_sharing=rule == "pairs-zmp",
                               floor_limits=rule == "floor")
            o = free.evaluate(q, qd, qdd, contact, muscles=True,
                              capacity=free.capacity(times, contact))
            L, mus = free.integrand(o), o.muscles
            total = (mus.activation ** 2).sum(axis=0)
            result[rule] = {"J": float(np.sum(w * L)), "L": L,
                            "top": [(names[i], float(total[i]))
                                    for i in np.argsort(-total)[:3]]}
            continue
        new = shares(rule, need, out.extra["weights"], centroids, out.extra["com"], sm.up,
                     floor)
        tau = out.tau.copy()
        for k, foot in enumerate(feet):  # tau = tau_free - sum J' w: swap the shares
            d = out.foot_wrench[:, k] - new[:, k]
            o = X[:, foot.load_body, :3, 3]
            n_origin = d[:, :3] - np.cross(o, d[:, 3:])
            tau += (np.einsum("fin,fi->fn", J[:, k, :3], n_origin)
                    + np.einsum("fin,fi->fn", J[:, k, 3:], d[:, 3:]))
        mus = sm.muscle_state(q, qd, tau)
        out.muscles = mus
        L = sm.integrand(out)
        total = (mus.activation ** 2).sum(axis=0)
        result[rule] = {"J": float(np.sum(w * L)), "L": L,
                        "top": [(names[i], float(total[i])) for i in np.argsort(-total)[:3]]}
    return result


def captured_walk():
    import gait

    from musclemotion.core.builtin_model import default_model
    from musclemotion.core.synthesis.boundary import (
        BoundaryState,
        boundary_states,
        events_from_plate_contacts,
        transfer_state,
    )
    from musclemotion.core.synthesis.motion_criteria import contact_from_events
    from musclemotion.core.zmp import default_feet

    source, kin, (off, strike), contacts = gait.captured_walk()
    model = default_model(**gait.SUBJECT)
    start, end = boundary_states(kin.times, kin.q, off - gait.BEFORE, strike + gait.AFTER,
                                 qd=kin.qd, qdd=kin.qdd)
    keep = (kin.times >= start.time - 1e-9) & (kin.times <= end.time + 1e-9)
    moved = [transfer_state(source, model, BoundaryState(t, kin.q[i], kin.qd[i],
                                                         kin.qdd[i]), floor=0.0)[0]
             for i, t in enumerate(kin.times) if keep[i]]
    times = kin.times[keep]
    events = events_from_plate_contacts(contacts, start.time, end.time)
    feet = default_feet(model)
    contact = contact_from_events(times, [f.name for f in feet], [True, True], events)
    return (model, feet, 0.0, times, np.array([s.q for s in moved]),
            np.array([s.qd for s in moved]), np.array([s.qdd for s in moved]), contact)


def synthesised_squat():
    import importlib.util

    spec = importlib.util.spec_from_file_location("squat", REPO / "examples" / "squat.py")
    squat = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(squat)
    result = squat.run(harmonics=2, samples=11, max_iterations=20)["muscle-action"]["result"]
    g = result.grid_motion
    return (result.model, result.boundary.feet, result.boundary.floor, g.times, g.q, g.qd,
            g.qdd, g.contact)


def main() -> int:
    from paper_common import reference_folder

    try:
        reference_folder()
    except FileNotFoundError as error:
        print(f"double_support_rules: {error}", file=sys.stderr)
        return 2
    for label, motion in (("captured walk, gait2354 half cycle", captured_walk),
                          ("synthesised squat (small settings)", synthesised_squat)):
        priced = price(*motion())
        print(label)
        for rule, r in priced.items():
            top = ", ".join(f"{n} {v:.1f}" for n, v in r["top"])
            print(f"  {rule:8s} J = {r['J']:8.1f} s   largest L {r['L'].max():8.1f}   "
                  f"most charged: {top}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
