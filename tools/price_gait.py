"""Price the synthesised half cycle and the captured one alike, phase by phase.

Synthesises ``examples/gait.py``'s half cycle on the adult (or ``child``) body, then
prices it and the captured walk carried onto the same body with the synthesis' own sample
model (:func:`musclemotion.core.synthesis.synthesize.sample_model`, minimum muscle action)
on the capture's frames, and prints: the criterion per sample in single and in double
support, the muscles whose mean squared activation in single support differs most, and
the mean absolute stance-leg torques. Measured 2026-12-25 on the adult (docs/synthesis.md,
"The captured walk is cheaper than the optimum found"): synthesised 141.5 / 98.1 per
sample, captured 2.1 / 146.0; after the feasible start's second way (later that day,
"The feasible start, the treadmill and double support's price"): synthesised 17.1 / 11.2.

Usage::

    .venv/bin/python tools/price_gait.py [default|child]

Needs the reference data (``MUSCLEMOTION_REFERENCE`` or ``../shared/reference``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "examples"))

import gait  # noqa: E402

from musclemotion.core.synthesis.boundary import BoundaryState, transfer_state  # noqa: E402
from musclemotion.core.synthesis.contact import full_state  # noqa: E402
from musclemotion.core.synthesis.motion_criteria import contact_from_events  # noqa: E402
from musclemotion.core.synthesis.phases import foot_chains  # noqa: E402
from musclemotion.core.synthesis.synthesize import sample_model  # noqa: E402


def main(body: str = "default") -> None:
    report = gait.run(body)
    result = report["result"]
    model, motion, bc = result.model, result.motion, result.boundary
    chains, _ = foot_chains(model, bc.feet, bc.start.q)
    sm = sample_model(model, bc, chains, "muscle-action")
    _, _, (source, kin, _, _) = gait.half_cycle(body)
    between = (kin.times >= bc.start.time - 1e-9) & (kin.times <= bc.end.time + 1e-9)
    states = [transfer_state(source, model, BoundaryState(t, kin.q[i], kin.qd[i],
                                                          kin.qdd[i]), floor=0.0)[0]
              for i, t in enumerate(kin.times) if between[i]]
    captured = tuple(np.array([getattr(s, k) for s in states]) for k in ("q", "qd", "qdd"))
    contact = contact_from_events(motion.times, bc.foot_names, bc.initial_contact, bc.events)
    single = ~contact.all(axis=1)
    priced = {}
    for label, state in (("synthesised", (motion.q, motion.qd, motion.qdd)),
                         ("captured", captured)):
        out = sm.evaluate(*full_state(model, *state), contact, muscles=True)
        cost = sm.integrand(out)
        priced[label] = (out.muscles.activation, out.tau)
        print(f"{label:12s} criterion per sample: single support {cost[single].mean():.1f}, "
              f"double support {cost[~single].mean():.1f}")
    names = [m.name for m in model.muscles]
    a2 = {k: (v[0][single] ** 2).mean(axis=0) for k, v in priced.items()}
    change = a2["synthesised"] - a2["captured"]
    print("mean a^2 in single support, synthesised / captured, most changed:")
    for k in np.concatenate([np.argsort(change)[:5], np.argsort(change)[-5:]]):
        print(f"  {names[k]:14s} {a2['synthesised'][k]:.3f} / {a2['captured'][k]:.3f}")
    stance = "r" if contact[single][0, 0] else "l"
    for joint in ("hip_flexion", "hip_adduction", "knee_angle", "ankle_angle"):
        c = model.coordinate_index(f"{joint}_{stance}")
        values = [np.abs(v[1][single, c]).mean() for v in priced.values()]
        print(f"  stance {joint:14s} mean |torque| {values[0]:6.1f} / {values[1]:6.1f} N m")


if __name__ == "__main__":
    main(*sys.argv[1:])
