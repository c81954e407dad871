"""Hill-type muscle mechanics: curves, pennation, equilibrium and activation.

References: OpenSim 4.6's own muscles through the ``opensim`` package (Thelen2003Muscle's
``calcActiveFiberForceAlongTendon``, Millard2012EquilibriumMuscle's curve objects,
``equilibrateMuscles`` and ``calcInextensibleTendonActiveFiberForce`` on a one-muscle
model built here); the paper's Hill3E through :mod:`musclemotion.core.builtin_model.hill`;
finite differences for every derivative.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from musclemotion.core import muscle_mechanics as mm
from musclemotion.core.builtin_model import hill
from musclemotion.core.errors import ModelError
from musclemotion.core.model import Muscle, MusclePath

F0, LM0, LTS, ALPHA = 1000.0, 0.1, 0.2, 0.3
THELEN_PARAMS = dict(KshapeActive=0.5, KshapePassive=4.0, Flen=1.8, Af=0.3,
                     FmaxTendonStrain=0.033, FmaxMuscleStrain=0.6)


def _muscle(model, parameters=None, f0=F0, lm0=LM0, lts=LTS, alpha=ALPHA, name="m"):
    if model == mm.HILL3E and parameters is None:
        parameters = hill.parameters(f0, lm0, lts)
    return Muscle(name, model, f0, lm0, lts, alpha, 10.0, MusclePath(()),
                  parameters=dict(parameters or {}))


def _params(*muscles):
    return mm.muscle_parameters(muscles)


ALL = [_muscle(mm.THELEN, THELEN_PARAMS, name="thelen"),
       _muscle(mm.MILLARD, {"fiber_damping": 0.1}, name="millard"),
       _muscle(mm.MILLARD, {"fiber_damping": 0.0}, name="millard_undamped"),
       _muscle(mm.HILL3E, name="hill")]


# ----------------------------------------------------------------------------- OpenSim
@pytest.fixture(scope="module")
def osim():
    opensim = pytest.importorskip("opensim")
    opensim.Logger.setLevelString("error")
    return opensim


def _osim_muscle(osim, kind, damping=0.1):
    if kind == mm.THELEN:
        m = osim.Thelen2003Muscle("m", F0, LM0, LTS, ALPHA)
        m.set_KshapeActive(THELEN_PARAMS["KshapeActive"])
        m.set_KshapePassive(THELEN_PARAMS["KshapePassive"])
        m.set_Flen(THELEN_PARAMS["Flen"])
        m.set_Af(THELEN_PARAMS["Af"])
        m.set_FmaxTendonStrain(THELEN_PARAMS["FmaxTendonStrain"])
        m.set_FmaxMuscleStrain(THELEN_PARAMS["FmaxMuscleStrain"])
    else:
        m = osim.Millard2012EquilibriumMuscle("m", F0, LM0, LTS, ALPHA)
        m.set_fiber_damping(damping)
    return m


def _one_muscle_model(osim, muscle):
    """Ground, a body on a slider along X, the muscle from the ground origin to the
    body origin: the path length is the slider coordinate."""
    model = osim.Model()
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(0.1))
    model.addBody(body)
    joint = osim.SliderJoint("j", model.getGround(), body)
    model.addJoint(joint)
    muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(muscle)
    state = model.initSystem()
    cast = osim.Thelen2003Muscle if muscle.getConcreteClassName() == "Thelen2003Muscle" \
        else osim.Millard2012EquilibriumMuscle
    return model, state, joint.getCoordinate(), cast.safeDownCast(model.getMuscles().get(0))


def test_thelen_active_force_matches_opensim(osim):
    """f0 a f_l(l) f_v(v, a) cos(alpha) against Thelen2003Muscle's
    calcActiveFiberForceAlongTendon over activations, lengths and velocities, including
    the extrapolated regions beyond -vmax and F_len (tolerance 1e-7 N; measured 3e-11)."""
    om = _osim_muscle(osim, mm.THELEN)
    om.finalizeFromProperties()
    mp = _params(_muscle(mm.THELEN, THELEN_PARAMS))
    for a in (0.01, 0.3, 1.0):
        for lm in (0.05, 0.08, 0.1, 0.13, 0.16):
            v = np.linspace(-1.5, 1.5, 25)
            fl, _ = mm.active_force_length(mp, np.full((25, 1), lm / LM0))
            fv, _ = mm.force_velocity(mp, v[:, None], a)
            cos, _ = mm.pennation(mp, np.full((25, 1), lm))
            ours = F0 * a * fl * fv * cos
            ref = [om.calcActiveFiberForceAlongTendon(a, lm, float(x) * LM0 * 10.0) for x in v]
            np.testing.assert_allclose(ours[:, 0], ref, atol=1e-7, rtol=0)


@pytest.mark.parametrize("damping", [0.1, 0.0])
def test_millard_curves_match_opensim(osim, damping):
    """The four quintic-Bezier curves against the curve objects of a finalised
    Millard2012EquilibriumMuscle (damped: minimum active value 0; undamped: slopes at
    vmax raised), values and first derivatives (tolerance 1e-10; measured 1e-11)."""
    om = _osim_muscle(osim, mm.MILLARD, damping)
    om.finalizeFromProperties()
    mp = _params(_muscle(mm.MILLARD, {"fiber_damping": damping}))
    cases = [(om.getActiveForceLengthCurve(), mm.active_force_length, (0.2, 2.0)),
             (om.getForceVelocityCurve(), mm.force_velocity, (-1.2, 1.2)),
             (om.getFiberForceLengthCurve(), mm.passive_force_length, (0.8, 1.9)),
             (om.getTendonForceLengthCurve(), mm.tendon_force_length, (0.98, 1.08))]
    for curve, ours, (lo, hi) in cases:
        x = np.linspace(lo, hi, 157)
        value, slope = ours(mp, x[:, None])
        ref = [curve.calcValue(float(v)) for v in x]
        dref = [curve.calcDerivative(float(v), 1) for v in x]
        np.testing.assert_allclose(value[:, 0], ref, atol=1e-10, rtol=0)
        np.testing.assert_allclose(slope[:, 0], dref, atol=1e-10, rtol=1e-10)


def test_millard_custom_curve_parameters(osim):
    """Curve parameters other than the defaults reach the curves: a stiffer tendon
    (given stiffness, toe force and curviness), a shifted passive curve and a narrower
    active curve, against OpenSim's curve objects (tolerance 1e-10)."""
    om = _osim_muscle(osim, mm.MILLARD)
    tendon = om.upd_TendonForceLengthCurve()
    tendon.set_strain_at_one_norm_force(0.04)
    tendon.set_stiffness_at_one_norm_force(40.0)
    tendon.set_norm_force_at_toe_end(0.6)
    tendon.set_curviness(0.7)
    passive = om.upd_FiberForceLengthCurve()
    passive.set_strain_at_zero_force(0.1)
    passive.set_strain_at_one_norm_force(0.6)
    active = om.upd_ActiveForceLengthCurve()
    active.set_max_norm_active_fiber_length(1.6)
    om.finalizeFromProperties()
    params = {"fiber_damping": 0.1,
              "TendonForceLengthCurve": {"strain_at_one_norm_force": 0.04,
                                         "stiffness_at_one_norm_force": 40.0,
                                         "norm_force_at_toe_end": 0.6, "curviness": 0.7},
              "FiberForceLengthCurve": {"strain_at_zero_force": 0.1,
                                        "strain_at_one_norm_force": 0.6},
              "ActiveForceLengthCurve": {"max_norm_active_fiber_length": 1.6}}
    mp = _params(_muscle(mm.MILLARD, params))
    for curve, ours, x in [(om.getTendonForceLengthCurve(), mm.tendon_force_length,
                            np.linspace(0.99, 1.07, 41)),
                           (om.getFiberForceLengthCurve(), mm.passive_force_length,
                            np.linspace(1.0, 1.8, 41)),
                           (om.getActiveForceLengthCurve(), mm.active_force_length,
                            np.linspace(0.3, 1.7, 41))]:
        value, _ = ours(mp, x[:, None])
        np.testing.assert_allclose(value[:, 0], [curve.calcValue(float(v)) for v in x],
                                   atol=1e-10, rtol=0)


@pytest.mark.parametrize("kind", [mm.THELEN, mm.MILLARD])
def test_passive_and_tendon_forces_match_opensim_state(osim, kind):
    """Passive fibre multiplier and tendon force of an OpenSim muscle whose fibre-length
    state and path length are set (Thelen's passive exponential and toe/linear tendon,
    Millard's curves): tolerance 1e-9 in f0 units."""
    om = _osim_muscle(osim, kind)
    model, state, coord, muscle = _one_muscle_model(osim, om)
    params = THELEN_PARAMS if kind == mm.THELEN else {"fiber_damping": 0.1}
    mp = _params(_muscle(kind, params))
    for lmt in (0.28, 0.31, 0.34):
        for lm in (0.09, 0.11, 0.13):
            coord.setValue(state, lmt)
            muscle.setFiberLength(state, lm)
            model.realizeDynamics(state)
            fpe, _ = mm.passive_force_length(mp, np.array([[lm / LM0]]))
            cos, _ = mm.pennation(mp, np.array([[lm]]))
            ft, _ = mm.tendon_force_length(mp, (lmt - lm * cos) / LTS)
            assert fpe[0, 0] == pytest.approx(muscle.getPassiveForceMultiplier(state),
                                              abs=1e-9)
            assert F0 * ft[0, 0] == pytest.approx(muscle.getTendonForce(state), abs=1e-6)


@pytest.mark.parametrize("kind", [mm.THELEN, mm.MILLARD])
def test_static_equilibrium_matches_opensim(osim, kind):
    """At rest, the fibre length and tendon force of :func:`fiber_equilibrium` equal
    those of OpenSim's ``equilibrateMuscles`` (tolerance 1e-7 m and 1e-4 N; OpenSim
    stops at 1e-8 f0)."""
    om = _osim_muscle(osim, kind)
    model, state, coord, muscle = _one_muscle_model(osim, om)
    params = THELEN_PARAMS if kind == mm.THELEN else {"fiber_damping": 0.1}
    mp = _params(_muscle(kind, params))
    for lmt in (0.27, 0.30, 0.33):
        for a in (0.05, 0.5, 1.0):
            coord.setValue(state, lmt)
            coord.setSpeedValue(state, 0.0)
            muscle.setActivation(state, a)
            model.equilibrateMuscles(state)
            model.realizeDynamics(state)
            eq = mm.fiber_equilibrium(mp, np.array([[lmt]]), a)
            assert eq.converged.all()
            assert eq.fibers.length[0, 0] == pytest.approx(muscle.getFiberLength(state),
                                                          abs=1e-7)
            assert eq.tendon_force[0, 0] == pytest.approx(muscle.getTendonForce(state),
                                                          abs=1e-4)


@pytest.mark.parametrize("kind", [mm.THELEN, mm.MILLARD])
def test_rigid_tendon_strength_matches_opensim(osim, kind):
    """:func:`max_active_force` (``opensim_compatible``) against OpenSim's
    ``calcInextensibleTendonActiveFiberForce(s, 1)``, the per-control force of its static
    optimisation, over path lengths and lengthening speeds (tolerance 1e-6 N)."""
    om = _osim_muscle(osim, kind)
    model, state, coord, muscle = _one_muscle_model(osim, om)
    params = THELEN_PARAMS if kind == mm.THELEN else {"fiber_damping": 0.1}
    mp = _params(_muscle(kind, params))
    for lmt in (0.25, 0.29, 0.31, 0.35):
        for v in (-0.8, -0.2, 0.0, 0.3, 0.9):
            coord.setValue(state, lmt)
            coord.setSpeedValue(state, v)
            model.realizeVelocity(state)
            ref = muscle.calcInextensibleTendonActiveFiberForce(state, 1.0)
            ours = mm.max_active_force(mp, np.array([[lmt]]), np.array([[v]]),
                                       opensim_compatible=True)[0, 0]
            assert ours == pytest.approx(ref, abs=1e-6)


def test_millard_opensim_pennation_quirk():
    """OpenSim's Millard static-optimisation force uses the pennation of a fibre
    ``l_M / l_M0`` metres long: with ``opensim_compatible`` the force is larger by
    ``cos(alpha_quirk) / cos(alpha)`` (here alpha_0 = 0.3 rad, the ratio about 1.05)."""
    mp = _params(_muscle(mm.MILLARD))
    lmt = np.array([[LTS + LM0 * math.cos(ALPHA)]])  # fibre at optimal length
    plain = mm.max_active_force(mp, lmt)[0, 0]
    quirk = mm.max_active_force(mp, lmt, opensim_compatible=True)[0, 0]
    expected = math.cos(math.asin(LM0 * math.sin(ALPHA) / 1.0)) / math.cos(ALPHA)
    assert quirk / plain == pytest.approx(expected, rel=1e-9)


# ----------------------------------------------------------------------------- Hill3E
def test_hill3e_matches_builtin_hill_module():
    """The paper's model equals :mod:`.builtin_model.hill` (its source of constants):
    f_l, f_v (shortening-positive there), parallel and tendon forces (tolerance 1e-12)
    and the isometric equilibrium (1e-6 N against hill's bisection)."""
    mp = _params(_muscle(mm.HILL3E))
    x = np.linspace(0.4, 1.8, 29)[:, None]
    np.testing.assert_allclose(mm.active_force_length(mp, x)[0], hill.active_force_length(x),
                               atol=1e-12)
    v = np.linspace(-1.2, 1.2, 49)[:, None]
    np.testing.assert_allclose(mm.force_velocity(mp, v)[0], hill.force_velocity(-v),
                               atol=1e-12)
    np.testing.assert_allclose(F0 * mm.passive_force_length(mp, x)[0],
                               hill.parallel_force(x * LM0, F0, LM0), atol=1e-9)
    t = np.linspace(0.95, 1.05, 21)[:, None]
    np.testing.assert_allclose(F0 * mm.tendon_force_length(mp, t)[0],
                               hill.tendon_force(t * LTS, F0, LTS), atol=1e-9)
    lmt = np.linspace(0.26, 0.34, 9)[:, None]
    for a in (0.0, 0.4, 1.0):
        ours = mm.fiber_equilibrium(mp, lmt, a).tendon_force
        ref, _ = hill.isometric_force(lmt, a, F0, LM0, LTS, ALPHA)
        np.testing.assert_allclose(ours, ref, atol=1e-6)


def test_hill3e_tendon_is_paper_stiffness():
    """k_T = 37.5 f0 / l_T0 (paper eq. 11): 1 mm of tendon stretch carries
    37.5 f0 * 0.001 / l_T0 N, and nothing below the slack length."""
    mp = _params(_muscle(mm.HILL3E))
    f, _ = mm.tendon_force_length(mp, np.array([[(LTS + 0.001) / LTS], [0.99]]))
    assert F0 * f[0, 0] == pytest.approx(37.5 * F0 * 0.001 / LTS, rel=1e-12)
    assert f[1, 0] == 0.0


# ----------------------------------------------------------------------------- derivatives
@pytest.mark.parametrize("muscle", ALL, ids=lambda m: m.name)
@pytest.mark.parametrize("curve,points", [
    (mm.active_force_length, np.linspace(0.5, 1.7, 23)),
    (mm.passive_force_length, np.linspace(1.02, 1.7, 18)),
    (mm.tendon_force_length, np.linspace(1.001, 1.06, 18)),
    (mm.force_velocity, np.concatenate([np.linspace(-0.93, -0.03, 10),
                                        np.linspace(0.03, 0.9, 10)])),
], ids=["fl", "fpe", "fse", "fv"])
def test_derivatives_match_finite_differences(muscle, curve, points):
    """Analytic slopes of every curve of every model against central differences
    (step 1e-6; tolerance 1e-5 relative to the slope's scale), away from the kinks."""
    mp = _params(muscle)
    h = 1e-6
    x = points[:, None]
    _, slope = curve(mp, x)
    fd = (curve(mp, x + h)[0] - curve(mp, x - h)[0]) / (2 * h)
    np.testing.assert_allclose(slope, fd, atol=1e-5 * max(1.0, np.max(np.abs(fd))))


def test_thelen_force_velocity_activation_dependence():
    """Thelen's f_v depends on activation through 0.25 + 0.75 a: slower maximum
    shortening at low activation (f_v reaches 0 at v_N = -(0.25 + 0.75 a))."""
    mp = _params(_muscle(mm.THELEN, THELEN_PARAMS))
    for a in (0.2, 0.6, 1.0):
        c = 0.25 + 0.75 * a
        f, _ = mm.force_velocity(mp, np.array([[-c + 1e-9], [-c - 0.01]]), a)
        assert f[0, 0] == pytest.approx(0.0, abs=1e-7)
        assert f[1, 0] == 0.0


# ----------------------------------------------------------------------------- kinematics
def test_rigid_tendon_fibre_kinematics():
    """l_M cos(alpha) = l_MT - l_T0 with l_M sin(alpha) = l_M0 sin(alpha_0), and
    v_M = v_MT cos(alpha) (exact relations; tolerance 1e-12)."""
    mp = _params(*ALL)
    lmt = np.array([[0.27, 0.29, 0.31, 0.33]]).T * np.ones((1, 4))
    vmt = np.full(lmt.shape, 0.2)
    fib = mm.rigid_tendon_fibers(mp, lmt, vmt)
    h = LM0 * math.sin(ALPHA)
    np.testing.assert_allclose(fib.length * fib.cos_pennation, lmt - LTS, atol=1e-12)
    np.testing.assert_allclose(fib.length * np.sqrt(1 - fib.cos_pennation**2), h, atol=1e-12)
    np.testing.assert_allclose(fib.velocity, vmt * fib.cos_pennation, atol=1e-12)


def test_short_path_fibre_at_minimum_gives_no_force():
    """A path shorter than the slack tendon plus the minimum fibre length along it: the
    fibre is held at its minimum length and produces no active force; the tendon is
    slack so the passive force is zero too."""
    mp = _params(*ALL)
    lmt = np.full((1, 4), LTS + 0.001)
    fib = mm.rigid_tendon_fibers(mp, lmt)
    assert fib.at_minimum.all()
    np.testing.assert_allclose(fib.length, mp.min_fiber_length[None, :])
    assert np.all(mm.max_active_force(mp, lmt) == 0.0)
    assert np.all(mm.passive_force(mp, lmt) == 0.0)


# ----------------------------------------------------------------------------- equilibrium
@pytest.mark.parametrize("muscle", ALL, ids=lambda m: m.name)
def test_equilibrium_balances_forces(muscle):
    """At the solution, tendon force = fibre force along the tendon, for lengths from
    slack to stretched, activations 0-1 and moving paths (tolerance 1e-6 N)."""
    mp = _params(muscle)
    lmt = np.linspace(0.26, 0.36, 11)[:, None] * np.ones((1, 3))
    a = np.array([0.0, 0.5, 1.0])[None, :] * np.ones((11, 1))
    vmt = np.full(lmt.shape, -0.15)
    for mt_length, act, speed in [(lmt[:, :1], a[:, :1], 0.0),
                                  (lmt.reshape(-1, 1), a.reshape(-1, 1),
                                   vmt.reshape(-1, 1))]:
        eq = mm.fiber_equilibrium(mp, mt_length, act, speed)
        assert eq.converged.all()
        fib = eq.fibers
        fl, _ = mm.active_force_length(mp, fib.norm_length)
        fpe, _ = mm.passive_force_length(mp, fib.norm_length)
        fv, _ = mm.force_velocity(mp, fib.norm_velocity, act)
        fibre = F0 * (act * fl * fv + fpe + mp.fiber_damping * fib.norm_velocity)
        balanced = ~fib.at_minimum & (eq.tendon_force > 0)
        np.testing.assert_allclose((fibre * fib.cos_pennation)[balanced],
                                   eq.tendon_force[balanced], atol=1e-6)
        np.testing.assert_allclose(eq.tendon_length + fib.length * fib.cos_pennation,
                                   mt_length, atol=1e-12)


@pytest.mark.parametrize("muscle", ALL, ids=lambda m: m.name)
def test_activation_from_force_inverts_equilibrium(muscle):
    """Paper eq. 24: the activation recovered from the equilibrium tendon force at
    known activation, length and velocity is that activation (tolerance 1e-6)."""
    mp = _params(muscle)
    rng = np.random.default_rng(3)
    lmt = rng.uniform(0.29, 0.33, (40, 1))
    vmt = rng.uniform(-0.3, 0.3, (40, 1))
    a = rng.uniform(0.05, 1.0, (40, 1))
    eq = mm.fiber_equilibrium(mp, lmt, a, vmt)
    back, fib = mm.activation_from_force(mp, eq.tendon_force, lmt, vmt)
    np.testing.assert_allclose(fib.length, eq.fibers.length, atol=1e-9)
    np.testing.assert_allclose(back, a, atol=1e-6)


def test_activation_from_force_limits():
    """Below the passive force the activation is 0; above what full activation gives
    it exceeds 1."""
    mp = _params(*ALL)
    lmt = np.full((1, 4), 0.32)
    passive = mm.passive_force(mp, lmt)
    full = mm.fiber_equilibrium(mp, lmt, 1.0).tendon_force
    a_low, _ = mm.activation_from_force(mp, 0.5 * passive, lmt)
    a_high, _ = mm.activation_from_force(mp, 1.2 * full, lmt)
    assert np.all(a_low == 0.0)
    assert np.all(a_high > 1.0)


def test_tendon_inverse():
    """tendon_length_from_force inverts tendon_force_length for every model
    (tolerance 1e-10 in l_T / l_T0)."""
    mp = _params(*ALL)
    tl = np.linspace(1.0005, 1.06, 30)[:, None] * np.ones((1, 4))
    f, _ = mm.tendon_force_length(mp, tl)
    np.testing.assert_allclose(mm.tendon_length_from_force(mp, f), tl, atol=1e-10)
    assert np.all(mm.tendon_length_from_force(mp, np.zeros((1, 4))) == 1.0)


def test_passive_force_of_slack_and_stretched_muscles():
    """f_pass is zero while the path is shorter than l_T0 + l_M0 cos(alpha_0) (tendon
    and fibres both slack) and grows with the path length beyond."""
    mp = _params(*ALL)
    natural = LTS + LM0 * math.cos(ALPHA)
    lmt = np.array([natural - 0.01, natural + 0.02, natural + 0.04])[:, None] * np.ones((1, 4))
    fp = mm.passive_force(mp, lmt)
    assert np.all(fp[0] == 0.0)
    assert np.all(fp[2] > fp[1]) and np.all(fp[1] > 0.0)


def test_vectorised_over_frames_and_mixed_models():
    """A (frames, muscles) evaluation of a mixed set equals the muscle-by-muscle one."""
    mp = _params(*ALL)
    rng = np.random.default_rng(0)
    lmt = rng.uniform(0.27, 0.34, (7, 4))
    vmt = rng.uniform(-0.4, 0.4, (7, 4))
    together = mm.max_active_force(mp, lmt, vmt)
    eq = mm.fiber_equilibrium(mp, lmt, 0.7, vmt).tendon_force
    for j, muscle in enumerate(ALL):
        single = _params(muscle)
        np.testing.assert_allclose(together[:, j],
                                   mm.max_active_force(single, lmt[:, j:j + 1],
                                                       vmt[:, j:j + 1])[:, 0], rtol=1e-13)
        np.testing.assert_allclose(eq[:, j], mm.fiber_equilibrium(
            single, lmt[:, j:j + 1], 0.7, vmt[:, j:j + 1]).tendon_force[:, 0], rtol=1e-12)


def test_unknown_model_is_a_model_error():
    with pytest.raises(ModelError, match="not supported"):
        mm.muscle_parameters([_muscle("Schutte1993")])


# ----------------------------------------------------------------------------- real model
@pytest.mark.reference
def test_millard_gait2392_against_opensim(osim, reference):
    """OpenSim's gait2392 with Millard2012 muscles (92 muscles, their own curve
    parameters and pennations), at three poses with speeds: the per-control force of
    static optimisation (``opensim_compatible``) to 1e-5 relative, and at rest the
    equilibrium fibre lengths of ``equilibrateMuscles`` at activation 0.3 to 1e-6 m.
    Path lengths and speeds are OpenSim's own, so only the mechanics are compared."""
    path = reference / "models" / "gait2392_millard2012muscle.osim"
    read_osim = pytest.importorskip("musclemotion.io.osim_model").read_osim
    ours_model = read_osim(path)
    mp = mm.muscle_parameters(ours_model.muscles)
    model = osim.Model(str(path))
    state = model.initSystem()
    coords = model.getCoordinateSet()
    muscles = model.getMuscles()
    rng = np.random.default_rng(4)
    for pose in range(3):
        for i in range(coords.getSize()):
            c = coords.get(i)
            lo, hi = c.getRangeMin(), c.getRangeMax()
            mid = 0.5 * (lo + hi)
            c.setValue(state, mid + 0.3 * (hi - lo) * rng.uniform(-0.5, 0.5), False)
            c.setSpeedValue(state, rng.normal() * (0.0 if pose == 2 else 1.0))
        model.assemble(state)
        model.realizeVelocity(state)
        names = [muscles.get(j).getName() for j in range(muscles.getSize())]
        assert tuple(names) == ours_model.muscle_names
        lmt = np.array([[muscles.get(j).getLength(state) for j in range(len(names))]])
        vmt = np.array([[muscles.get(j).getLengtheningSpeed(state)
                         for j in range(len(names))]])
        ref = np.array([muscles.get(j).calcInextensibleTendonActiveFiberForce(state, 1.0)
                        for j in range(len(names))])
        ours = mm.max_active_force(mp, lmt, vmt, opensim_compatible=True)[0]
        np.testing.assert_allclose(ours, ref, rtol=1e-5, atol=1e-6)
        if pose == 2:
            for j in range(len(names)):
                muscles.get(j).setActivation(state, 0.3)
            model.equilibrateMuscles(state)
            model.realizeDynamics(state)
            eq = mm.fiber_equilibrium(mp, lmt, 0.3)
            fibre = np.array([osim.Millard2012EquilibriumMuscle.safeDownCast(
                muscles.get(j)).getFiberLength(state) for j in range(len(names))])
            np.testing.assert_allclose(eq.fibers.length[0], fibre, atol=1e-6)


def test_smooth_activation_below_the_stretch_limit_is_the_hill_inverse():
    """Up to what full activation can make, smooth_activation is activation_from_force
    with the capacity floor (to 0.5 %; Thelen's f_v, which depends on the activation, is
    taken at full activation there, so Thelen's muscles are left out)."""
    mp = _params(*ALL[1:])
    rng = np.random.default_rng(7)
    lmt = rng.uniform(0.29, 0.33, (30, 3))
    vmt = rng.uniform(-0.2, 0.2, (30, 3))
    a = rng.uniform(0.05, 1.0, (30, 3))
    force = mm.fiber_equilibrium(mp, lmt, a, vmt).tendon_force
    assert np.all(force < mm.STRETCH_LIMIT * F0)
    exact, _ = mm.activation_from_force(mp, force, lmt, vmt)
    smooth = mm.smooth_activation(mp, force, lmt, vmt)
    np.testing.assert_allclose(smooth, exact, rtol=5e-3)


def test_smooth_activation_grows_in_proportion_beyond_the_muscle():
    """Beyond STRETCH_LIMIT f0 the tendon stops stretching: doubling an impossible force
    about doubles the activation, where the tendon curve extrapolated would shorten the
    fibre and multiply it; the stretch force is C2 at the limit (finite differences)."""
    mp = _params(_muscle(mm.HILL3E))
    lmt = np.full((1, 1), 0.31)
    a4 = mm.smooth_activation(mp, np.full((1, 1), 4 * F0), lmt)
    a8 = mm.smooth_activation(mp, np.full((1, 1), 8 * F0), lmt)
    assert 1.8 < (a8 / a4).item() < 2.2
    knee = mm.STRETCH_LIMIT * F0
    h = 1e-3 * F0
    f = np.array([[knee - h, knee, knee + h]])
    s = mm.stretch_force(mp, f)
    assert abs((s[0, 2] - s[0, 0]) / (2 * h) - 1.0) < 1e-6
    assert abs((s[0, 2] - 2 * s[0, 1] + s[0, 0]) / h**2) < 1e-5  # O(h / d^2), no kink
    assert mm.stretch_force(mp, np.full((1, 1), 100 * F0)).item() <= (
        mm.STRETCH_LIMIT + mm.STRETCH_SOFTNESS) * F0
