"""Physics of :mod:`mlflc.model` against references that do not use the module.

Every expected value below is computed in this file from first principles or by an
independent engine; :mod:`mlflc.model` is only ever the thing under test. Conventions are
those of ERRATA (stance foot at the origin, y up, absolute angles θi from the upward
vertical, positive towards +x; swing foot at hip − ℓ3 (sin θ3, cos θ3)).

Tests and their references
--------------------------
test_mass_matrix_symmetric_positive_definite
    ``numpy.linalg.eigvalsh`` of M(q) at random states: exact symmetry, all eigenvalues
    positive.
test_mass_matrix_from_link_jacobians
    M = Σ m_i J_iᵀ J_i + diag(I_i), with J_i the Jacobians of the link centres of mass
    CoM1 = (ℓ1 − ℓa1)(s1, c1), CoM2 = ℓ1(s1, c1) + ℓ2(s2, c2), CoM3 = ℓ1(s1, c1) − ℓa3(s3, c3),
    obtained by complex-step differentiation (a finite difference without subtractive
    cancellation, exact to rounding) of those formulas. Relative tolerance 1e-12.
test_dynamics_against_mujoco
    MuJoCo (E1): an MJCF tree stance → torso → swing built here with explicit ``<inertial>``
    elements, hinges about y, no damping/armature/springs, contacts off. Engine coordinates
    r = S q; M_abs = Sᵀ M_engine S and h_abs = Sᵀ qfrc_bias. ``mass_matrix``, ``bias_forces``
    and ``accelerations`` (random generalized forces Q, against both
    ``solve(M_abs, Q − h_abs)`` and MuJoCo's own forward dynamics with
    ``qfrc_applied = S⁻ᵀ Q``) at 200 random states per plant, relative tolerance 1e-9.
test_forced_rk4_step_against_mujoco
    One ``integration.rk4_step`` (h = 1e-3) with random generalized forces against classical
    RK4 written here on MuJoCo's forward-dynamics q̈; increments to 1e-9 relative. This
    covers the integrator's own acceleration routine, not only ``model.accelerations``.
test_kinematics_against_mujoco
    Link centres of mass and hip / swing-foot sites of the same MJCF model against the
    kinematics written in this file (checks the MJCF model itself, and so the test above).
test_energy_formula
    ½ Σ m_i |v_i|² + ½ Σ I_i θ̇_i² + Σ m_i g y_i from the kinematics written here, against
    ``total_energy``; relative tolerance 1e-12.
test_energy_conserved_by_rk4
    Zero control, no disturbances: 1 s of ``integration.rk4_step`` at dt = 1e-4 from the
    reference initial state of E3 (θm = 30°, T_m = 0.5 s, ω = 3.094) and from a random state
    conserves ``total_energy`` (checked against the formula of this file) to 1e-8 relative.
test_rigid_impact_conservation_laws
    E8 (Hurmuzlu–Marghitu 1994; Westervelt et al. 2007, ch. 3). Both feet on the ground,
    random θ2 and rates. After the impact the swing foot is at rest, so every post-impact
    velocity follows from θ̇⁺ (hip velocity ℓ3 θ̇3⁺ (c3, −s3), old stance foot free). With
    momenta computed here: (a) whole-robot angular momentum about the impacting foot,
    (b) torso about the hip, (c) old stance leg about the hip are each conserved
    (relative 1e-10). These three fully determine θ̇⁺, and using the zero swing-foot velocity
    (d) to build the post-impact velocities means (d) is checked along with them.
test_rigid_impact_without_leg_motion_is_trivial
    Legs at rest, torso rotating: the swing foot already has zero velocity, so the
    impulse is zero and the velocities are unchanged.
test_world_points, test_swing_foot_position
    ``world_points``, ``hip_position`` and ``swing_foot_position`` against the ERRATA
    formulas written here, plus hand-computed configurations.
"""

from __future__ import annotations

import numpy as np
import pytest

from mlflc import integration, model
from mlflc.config import RobotParameters


@pytest.fixture(scope="module")
def mujoco():
    """MuJoCo, for the tests that compare with it (skipped where it is not installed)."""
    return pytest.importorskip("mujoco")


def rk4_step(y, h, force, plant):
    """One step of the kernel's RK4 (no disturbances), as the kernel calls it."""
    no_disturbances = (np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 3)))
    return np.array(
        integration.rk4_step(
            0.0,
            tuple(y),
            model.angle_sincos(y[0], y[1], y[2]),
            h,
            (
                tuple(force),
                model.dynamics_constants(plant),
                (plant[model.P_L1], plant[model.P_L3]),
                -1.0,
                no_disturbances,
            ),
        )
    )


# ----------------------------------------------------------------------------- plants

DEFAULT = RobotParameters()
# Every parameter different from the default, legs of unequal length and non-rod inertias.
OTHER = RobotParameters(
    m1=7.3,
    m2=31.0,
    m3=5.9,
    l1=0.81,
    l2=0.37,
    l3=0.88,
    la1=0.29,
    la3=0.52,
    I1=0.47,
    I2=2.3,
    I3=0.21,
    g=9.63,
)
PLANTS = [pytest.param(DEFAULT, id="default"), pytest.param(OTHER, id="other")]

# Engine (relative) coordinates r = S q of the MuJoCo tree stance → torso → swing.
S = np.array([[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [0.0, -1.0, 1.0]])


def _plant(p: RobotParameters) -> np.ndarray:
    return p.to_array()


# ----------------------------------------------------------------------------- kinematics
# Written out here from the conventions of ERRATA; nothing below comes from mlflc.model.


def _e(theta):
    """d/dθ of (sin θ, cos θ)."""
    return np.array([np.cos(theta), -np.sin(theta)])


def _u(theta):
    return np.array([np.sin(theta), np.cos(theta)])


def _coms(q, p: RobotParameters):
    """Centres of mass of stance leg, torso and swing leg, stance foot at the origin."""
    q1, q2, q3 = q
    c1 = (p.l1 - p.la1) * _u(q1)
    c2 = p.l1 * _u(q1) + p.l2 * _u(q2)
    c3 = p.l1 * _u(q1) - p.la3 * _u(q3)
    return [c1, c2, c3]


def _points(q, p: RobotParameters):
    """Hip, torso CoM and swing foot, stance foot at the origin."""
    hip = p.l1 * _u(q[0])
    return hip, hip + p.l2 * _u(q[1]), hip - p.l3 * _u(q[2])


def _com_velocities(q, qd, p: RobotParameters, v_base=(0.0, 0.0)):
    """Velocities of the three centres of mass, the stance foot moving at ``v_base``."""
    q1, q2, q3 = q
    w1, w2, w3 = qd
    vb = np.asarray(v_base, dtype=float)
    v_hip = vb + p.l1 * w1 * _e(q1)
    return [vb + (p.l1 - p.la1) * w1 * _e(q1), v_hip + p.l2 * w2 * _e(q2), v_hip - p.la3 * w3 * _e(q3)]


def _masses(p):
    return [p.m1, p.m2, p.m3]


def _inertias(p):
    return [p.I1, p.I2, p.I3]


def _complex_step_jacobian(f, q, h=1e-30):
    """Jacobian of f: R³ → R² at q, column k = Im f(q + i h e_k) / h (exact to rounding)."""
    cols = []
    for k in range(3):
        qc = np.array(q, dtype=complex)
        qc[k] += 1j * h
        cols.append(np.imag(f(qc)) / h)
    return np.column_stack(cols)


def _energy(q, qd, p):
    """Kinetic plus potential energy, potential from the stance-foot height."""
    kin = sum(0.5 * m * v @ v for m, v in zip(_masses(p), _com_velocities(q, qd, p)))
    rot = sum(0.5 * inertia * w * w for inertia, w in zip(_inertias(p), qd))
    pot = sum(m * p.g * c[1] for m, c in zip(_masses(p), _coms(q, p)))
    return kin + rot + pot


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _angular_momentum(point, links, q, qd, p, v_base):
    """Σ over ``links`` of m (r_c − P) × v_c + I ω_z about ``point``.

    ω_z is the counter-clockwise rate, −θ̇, since θ grows clockwise (towards +x, y up).
    """
    coms = _coms(q, p)
    vels = _com_velocities(q, qd, p, v_base)
    m, inertia = _masses(p), _inertias(p)
    return sum(m[i] * _cross(coms[i] - point, vels[i]) - inertia[i] * qd[i] for i in links)


def _random_states(rng, n, angle_deg=60.0, rate=5.0):
    q = rng.uniform(-np.radians(angle_deg), np.radians(angle_deg), size=(n, 3))
    qd = rng.uniform(-rate, rate, size=(n, 3))
    return q, qd


# ----------------------------------------------------------------------------- MuJoCo


def _mjcf(p: RobotParameters) -> str:
    """E1's engine model. MuJoCo's hinge about +y maps (0, 0, ℓ) to (ℓ sin a, 0, ℓ cos a)."""

    def inertial(mass, z, inertia):
        return f'<inertial pos="0 0 {z!r}" mass="{mass!r}" diaginertia="{inertia!r} {inertia!r} {inertia!r}"/>'

    return f"""
<mujoco model="tu_lee_biped">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option gravity="0 0 {-p.g!r}" integrator="RK4">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="stance" pos="0 0 0">
      <joint name="ankle" type="hinge" axis="0 1 0" pos="0 0 0"
             damping="0" armature="0" stiffness="0" limited="false"/>
      {inertial(p.m1, p.l1 - p.la1, p.I1)}
      <body name="torso" pos="0 0 {p.l1!r}">
        <joint name="hip_torso" type="hinge" axis="0 1 0" pos="0 0 0"
               damping="0" armature="0" stiffness="0" limited="false"/>
        {inertial(p.m2, p.l2, p.I2)}
        <site name="hip" pos="0 0 0"/>
        <body name="swing" pos="0 0 0">
          <joint name="hip_swing" type="hinge" axis="0 1 0" pos="0 0 0"
                 damping="0" armature="0" stiffness="0" limited="false"/>
          {inertial(p.m3, -p.la3, p.I3)}
          <site name="swing_foot" pos="0 0 {-p.l3!r}"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


class _Engine:
    def __init__(self, p: RobotParameters, mujoco):
        self.mujoco = mujoco
        self.m = mujoco.MjModel.from_xml_string(_mjcf(p))
        self.d = mujoco.MjData(self.m)
        assert self.m.nv == 3

    def forward(self, q, qd, q_force=None):
        """M_abs, h_abs and q̈ (from MuJoCo's forward dynamics) at absolute (q, q̇)."""
        d = self.d
        d.qpos[:] = S @ q
        d.qvel[:] = S @ qd
        # Q_abs = Sᵀ τ_engine, so τ_engine = S⁻ᵀ Q_abs.
        d.qfrc_applied[:] = 0.0 if q_force is None else np.linalg.solve(S.T, q_force)
        self.mujoco.mj_forward(self.m, d)
        dense = np.zeros((3, 3))
        _full_m(self.mujoco, self.m, d, dense)
        m_abs = S.T @ dense @ S
        h_abs = S.T @ d.qfrc_bias
        qdd = np.linalg.solve(S, d.qacc)
        return m_abs, h_abs, qdd


def _full_m(mujoco, m, d, dst):
    """``mj_fullM``: (m, d, dst) in MuJoCo 4.x, (m, dst, qM) before."""
    try:
        mujoco.mj_fullM(m, d, dst)
    except TypeError:
        mujoco.mj_fullM(m, dst, d.qM)


def _assert_close_rel(actual, expected, rtol, what):
    """Element-wise comparison scaled by the largest entry of the reference."""
    scale = max(np.max(np.abs(expected)), 1e-300)
    err = np.max(np.abs(np.asarray(actual) - np.asarray(expected))) / scale
    assert err <= rtol, f"{what}: relative error {err:.3e} > {rtol:g}\nactual={actual}\nexpected={expected}"


# ----------------------------------------------------------------------------- 1. mass matrix


@pytest.mark.parametrize("params", PLANTS)
def test_mass_matrix_symmetric_positive_definite(params):
    plant = _plant(params)
    rng = np.random.default_rng(101)
    q_all, _ = _random_states(rng, 500, angle_deg=180.0)
    for q in q_all:
        mm = model.mass_matrix(q, plant)
        assert mm.shape == (3, 3)
        np.testing.assert_array_equal(mm, mm.T)
        eig = np.linalg.eigvalsh(mm)
        assert eig[0] > 1e-6 * eig[-1] > 0.0, f"M not positive definite at q={q}: {eig}"


@pytest.mark.parametrize("params", PLANTS)
def test_mass_matrix_from_link_jacobians(params):
    plant = _plant(params)
    rng = np.random.default_rng(102)
    q_all, _ = _random_states(rng, 100, angle_deg=180.0)
    for q in q_all:
        expected = np.diag(_inertias(params)).astype(float)
        for i, mass in enumerate(_masses(params)):
            jac = _complex_step_jacobian(lambda qq, i=i: _coms(qq, params)[i], q)
            expected += mass * jac.T @ jac
        _assert_close_rel(model.mass_matrix(q, plant), expected, 1e-12, f"M at q={q}")


# ----------------------------------------------------------------------------- 2. MuJoCo


@pytest.mark.parametrize("params", PLANTS)
def test_dynamics_against_mujoco(params, mujoco):
    plant = _plant(params)
    engine = _Engine(params, mujoco)
    rng = np.random.default_rng(202)
    q_all, qd_all = _random_states(rng, 200)
    forces = rng.uniform(-300.0, 300.0, size=(200, 3))
    for q, qd, f in zip(q_all, qd_all, forces):
        m_abs, h_abs, _ = engine.forward(q, qd)
        _assert_close_rel(model.mass_matrix(q, plant), m_abs, 1e-9, f"M at q={q}")
        _assert_close_rel(model.bias_forces(q, qd, plant), h_abs, 1e-9, f"h at q={q}, qd={qd}")

        acc = np.array(model.accelerations(q[0], q[1], q[2], qd[0], qd[1], qd[2], f[0], f[1], f[2], plant))
        _assert_close_rel(acc, np.linalg.solve(m_abs, f - h_abs), 1e-9, f"qdd at q={q}, qd={qd}, Q={f}")
        _, _, qdd_engine = engine.forward(q, qd, f)
        _assert_close_rel(acc, qdd_engine, 1e-9, f"qdd (MuJoCo forward) at q={q}, qd={qd}, Q={f}")

        # Unforced: gravity and velocity terms alone.
        acc0 = np.array(model.accelerations(q[0], q[1], q[2], qd[0], qd[1], qd[2], 0.0, 0.0, 0.0, plant))
        _assert_close_rel(acc0, np.linalg.solve(m_abs, -h_abs), 1e-9, f"unforced qdd at q={q}, qd={qd}")


@pytest.mark.parametrize("params", PLANTS)
def test_kinematics_against_mujoco(params, mujoco):
    engine = _Engine(params, mujoco)
    m, d = engine.m, engine.d
    ids = {name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name) for name in ("stance", "torso", "swing")}
    sites = {name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name) for name in ("hip", "swing_foot")}
    rng = np.random.default_rng(203)
    q_all, _ = _random_states(rng, 50)
    for q in q_all:
        d.qpos[:] = S @ q
        mujoco.mj_kinematics(m, d)
        xz = lambda v: np.array([v[0], v[2]])  # noqa: E731  world (x, z) = our (x, y)
        for name, com in zip(("stance", "torso", "swing"), _coms(q, params)):
            np.testing.assert_allclose(xz(d.xipos[ids[name]]), com, rtol=0, atol=1e-13)
            assert abs(d.xipos[ids[name]][1]) < 1e-15
        hip, _, foot = _points(q, params)
        np.testing.assert_allclose(xz(d.site_xpos[sites["hip"]]), hip, rtol=0, atol=1e-13)
        np.testing.assert_allclose(xz(d.site_xpos[sites["swing_foot"]]), foot, rtol=0, atol=1e-13)


@pytest.mark.parametrize("params", PLANTS)
def test_forced_rk4_step_against_mujoco(params, mujoco):
    """``rk4_step`` with generalized forces against one RK4 step built on MuJoCo's q̈.

    Covers the integrator's own acceleration path (whatever it calls), including forces.
    """
    plant = _plant(params)
    engine = _Engine(params, mujoco)
    rng = np.random.default_rng(204)
    q_all, qd_all = _random_states(rng, 40)
    forces = rng.uniform(-300.0, 300.0, size=(40, 3))
    h = 1e-3

    def f(y, force):
        return np.concatenate([y[3:], engine.forward(y[:3], y[3:], force)[2]])

    for q, qd, force in zip(q_all, qd_all, forces):
        y = np.concatenate([q, qd])
        k1 = f(y, force)
        k2 = f(y + h / 2 * k1, force)
        k3 = f(y + h / 2 * k2, force)
        k4 = f(y + h * k3, force)
        expected = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out = rk4_step(y, h, force, plant)
        # Compare the increments, so the tolerance is relative to what the step changed.
        _assert_close_rel(out - y, expected - y, 1e-9, f"RK4 step at y={y}, Q={force}")


# ----------------------------------------------------------------------------- 3. energy


def _reference_initial_state(theta_m=np.radians(30.0), period=0.5, omega=3.094):
    """E3 at τ = 0: θ1 = −θm, θ̇1 = ω D2, θ2 = θ̇2 = 0, θ3 = θm, θ̇3 = θ̇1*(T_m)."""
    d1, d2 = -theta_m, theta_m / np.tanh(omega * period / 2)
    w3 = omega * (d1 * np.sinh(omega * period) + d2 * np.cosh(omega * period))
    return np.array([-theta_m, 0.0, theta_m, omega * d2, 0.0, w3])


@pytest.mark.parametrize("params", PLANTS)
def test_energy_formula(params):
    plant = _plant(params)
    rng = np.random.default_rng(301)
    q_all, qd_all = _random_states(rng, 30)
    states = [(q, qd) for q, qd in zip(q_all, qd_all)]
    y0 = _reference_initial_state()
    states.append((y0[:3], y0[3:]))
    for q, qd in states:
        expected = _energy(q, qd, params)
        got = model.total_energy(q, qd, plant)
        assert abs(got - expected) <= 1e-12 * abs(expected), (q, qd, got, expected)


def _rk4_energy_drift(y0, plant, params, dt=1e-4, duration=1.0):
    control = np.zeros(3)
    y = y0.astype(float).copy()
    e0 = _energy(y[:3], y[3:], params)
    worst = 0.0
    n = round(duration / dt)
    for k in range(n):
        y = rk4_step(y, dt, control, plant)
        if k % 50 == 49:
            worst = max(worst, abs(model.total_energy(y[:3], y[3:], plant) - e0))
    final_independent = _energy(y[:3], y[3:], params)
    return worst / abs(e0), abs(final_independent - e0) / abs(e0), y, y0


@pytest.mark.parametrize("params", PLANTS)
@pytest.mark.parametrize("start", ["reference", "random"])
def test_energy_conserved_by_rk4(params, start):
    plant = _plant(params)
    if start == "reference":
        y0 = _reference_initial_state()
    else:
        rng = np.random.default_rng(302)
        q, qd = _random_states(rng, 1, angle_deg=40.0, rate=2.0)
        y0 = np.concatenate([q[0], qd[0]])
    drift, drift_independent, y_end, _ = _rk4_energy_drift(y0, plant, params)
    # The run must actually move (an integrator that stood still would conserve energy).
    assert np.max(np.abs(y_end[:3] - y0[:3])) > 0.2
    assert drift < 1e-8, f"energy drift {drift:.3e}"
    assert drift_independent < 1e-8, f"energy drift (formula of this file) {drift_independent:.3e}"


# ----------------------------------------------------------------------------- 4. impact


def _impact_states(rng, n, params):
    """Pre-impact states with both feet on the ground, swing foot ahead."""
    states = []
    for _ in range(n):
        a = rng.uniform(np.radians(10.0), np.radians(35.0))
        q3 = -np.arccos(params.l1 * np.cos(a) / params.l3)
        q = np.array([a, rng.uniform(-np.radians(15.0), np.radians(15.0)), q3])
        qd = np.array([rng.uniform(0.3, 3.0), rng.uniform(-2.0, 2.0), rng.uniform(-4.0, 4.0)])
        states.append((q, qd))
    return states


@pytest.mark.parametrize("params", PLANTS)
def test_rigid_impact_conservation_laws(params):
    plant = _plant(params)
    rng = np.random.default_rng(401)
    for q, qd in _impact_states(rng, 60, params):
        hip, _, foot = _points(q, params)
        assert abs(foot[1]) < 1e-12 and foot[0] > 0  # the swing foot touches, ahead
        post = np.asarray(model.rigid_impact(q, qd, plant))
        assert post.shape == (3,)
        # Before: stance foot at rest. After: swing foot at rest (d), so the hip moves with
        # the swing leg pivoting about it, and the old stance foot follows the hip.
        v_base_pre = np.zeros(2)
        v_hip_post = params.l3 * post[2] * _e(q[2])
        v_base_post = v_hip_post - params.l1 * post[0] * _e(q[0])

        cases = {
            "(a) whole robot about the swing foot": (foot, (0, 1, 2)),
            "(b) torso about the hip": (hip, (1,)),
            "(c) old stance leg about the hip": (hip, (0,)),
        }
        for what, (point, links) in cases.items():
            before = _angular_momentum(point, links, q, qd, params, v_base_pre)
            after = _angular_momentum(point, links, q, post, params, v_base_post)
            scale = sum(abs(_angular_momentum(point, (i,), q, qd, params, v_base_pre)) for i in links)
            scale = max(scale, sum(m for m in _masses(params)) * params.l1**2 * np.max(np.abs(qd)))
            assert abs(after - before) <= 1e-10 * scale, (
                f"{what} not conserved at q={q}, qd={qd}: before {before:.15g}, after {after:.15g}"
            )

        # Sanity of the post-impact velocities themselves (d): swing foot at rest.
        v_swing = v_hip_post - params.l3 * post[2] * _e(q[2])
        np.testing.assert_allclose(v_swing, 0.0, atol=1e-14)
        # The impact must change something (non-trivial data).
        assert np.max(np.abs(post - qd)) > 1e-3


@pytest.mark.parametrize("params", PLANTS)
def test_rigid_impact_without_leg_motion_is_trivial(params):
    plant = _plant(params)
    rng = np.random.default_rng(402)
    for q, qd in _impact_states(rng, 10, params):
        qd = np.array([0.0, qd[1], 0.0])
        post = np.asarray(model.rigid_impact(q, qd, plant))
        np.testing.assert_allclose(post, qd, rtol=0, atol=1e-12 * max(1.0, abs(qd[1])))


# ----------------------------------------------------------------------------- 5. kinematics


@pytest.mark.parametrize("params", PLANTS)
def test_world_points(params):
    plant = _plant(params)
    rng = np.random.default_rng(501)
    n = 40
    q, _ = _random_states(rng, n, angle_deg=180.0)
    foot0 = rng.uniform(-5.0, 5.0, size=(n, 2))
    hip, torso, swing = model.world_points(np.ascontiguousarray(q), np.ascontiguousarray(foot0), plant)
    for k in range(n):
        e_hip, e_torso, e_swing = _points(q[k], params)
        np.testing.assert_allclose(hip[k], foot0[k] + e_hip, rtol=0, atol=1e-13)
        np.testing.assert_allclose(torso[k], foot0[k] + e_torso, rtol=0, atol=1e-13)
        np.testing.assert_allclose(swing[k], foot0[k] + e_swing, rtol=0, atol=1e-13)
        np.testing.assert_allclose(model.hip_position(q[k, 0], plant), e_hip, rtol=0, atol=1e-14)


@pytest.mark.parametrize("params", PLANTS)
def test_swing_foot_position(params):
    plant = _plant(params)
    rng = np.random.default_rng(502)
    q, _ = _random_states(rng, 40, angle_deg=180.0)
    for qk in q:
        np.testing.assert_allclose(
            model.swing_foot_position(qk[0], qk[2], plant), _points(qk, params)[2], rtol=0, atol=1e-14
        )
    # Hand-computed: upright, the swing foot hangs ℓ3 below the hip.
    np.testing.assert_allclose(model.swing_foot_position(0.0, 0.0, plant), (0.0, params.l1 - params.l3), atol=1e-15)
    # Start of a step (ERRATA): θ1 = −θm, θ3 = +θm, equal legs → trailing foot on the ground behind.
    th = np.radians(30.0)
    x, y = model.swing_foot_position(-th, th, DEFAULT.to_array())
    np.testing.assert_allclose((x, y), (-2 * DEFAULT.l1 * 0.5, 0.0), atol=1e-14)
    # End of a step: θ1 = +θm, θ3 = −θm → the swing foot on the ground ahead, one step length.
    x, y = model.swing_foot_position(th, -th, DEFAULT.to_array())
    np.testing.assert_allclose((x, y), (DEFAULT.l1, 0.0), atol=1e-14)
    # Torso leaning forward by 90°: its CoM level with the hip, ℓ2 ahead.
    hip, torso, _ = model.world_points(np.array([[0.0, np.pi / 2, 0.0]]), np.zeros((1, 2)), plant)
    np.testing.assert_allclose(torso[0], hip[0] + (params.l2, 0.0), atol=1e-14)
    np.testing.assert_allclose(hip[0], (0.0, params.l1), atol=1e-15)
