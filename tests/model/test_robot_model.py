"""The PUMA 560 model against the Robotics Toolbox's published values (Corke, mdl_puma560)."""

import numpy as np
import pinocchio as pin
import pytest

from puma_bench.model.robots import joint_friction, puma560, robot_data

QZ = np.zeros(6)
QN = np.deg2rad([0.0, 45.0, 180.0, 0.0, 45.0, 0.0])


def gravity(model, q):
    return pin.computeGeneralizedGravity(model, model.createData(), q)


def test_gravity_torque_at_qz_matches_toolbox():
    np.testing.assert_allclose(gravity(puma560(), QZ), [0, 37.4837, 0.2489, 0, 0, 0], atol=5e-5)


def test_gravity_torque_at_qn_matches_toolbox():
    np.testing.assert_allclose(gravity(puma560(), QN), [0, 31.6399, 6.0351, 0, 0.0283, 0], atol=5e-5)


def test_inertia_diagonal_at_qn_with_armature_matches_toolbox():
    model = puma560()
    M = pin.crba(model, model.createData(), QN)
    np.testing.assert_allclose(np.diag(M), [3.6594, 4.4137, 0.9378, 0.1925, 0.1713, 0.1941], atol=5e-5)


def test_armature_is_reflected_motor_inertia():
    data = robot_data()
    G, Jm = np.array(data["gear_ratio"]), np.array(data["motor_inertia"])
    np.testing.assert_allclose(puma560().armature, G**2 * Jm, rtol=1e-15)
    # e.g. joint 2: 107.815^2 * 200e-6 = 2.3248 kg m^2
    assert puma560().armature[1] == pytest.approx(2.32481, abs=1e-5)


def test_inertia_matrix_is_symmetric_positive_definite_and_rnea_consistent():
    model = puma560()
    data = model.createData()
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, v, a = rng.uniform(-np.pi, np.pi, (3, 6))
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        assert np.all(np.linalg.eigvalsh(M) > 0)
        # rnea(q, v, a) = M a + rnea(q, v, 0)
        np.testing.assert_allclose(
            pin.rnea(model, data, q, v, a), M @ a + pin.rnea(model, data, q, v, 0 * a), atol=1e-10
        )


def test_payload_adds_mass_and_gravity_through_flange_jacobian():
    m = 2.5
    base, loaded = puma560(), puma560(payload=m)
    assert pin.computeTotalMass(loaded) == pytest.approx(sum(robot_data()["mass"]) + m)
    rng = np.random.default_rng(2)
    for q in [QZ, QN, *rng.uniform(-2, 2, (3, 6))]:
        data = base.createData()
        fid = base.getFrameId("flange")
        J = pin.computeFrameJacobian(base, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        expected = gravity(base, q) + J.T @ np.array([0.0, 0.0, m * 9.81])
        np.testing.assert_allclose(gravity(loaded, q), expected, atol=1e-10)


def test_bad_payload_is_rejected():
    for bad in (-1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="payload"):
            puma560(payload=bad)


def test_joint_limits_and_friction_data():
    model = puma560()
    np.testing.assert_allclose(np.rad2deg(model.lowerPositionLimit), [-160, -45, -225, -110, -100, -266])
    np.testing.assert_allclose(np.rad2deg(model.upperPositionLimit), [160, 225, 45, 170, 100, 266])
    fr = joint_friction()
    # link side: viscous G^2 B, Coulomb |G| Tc (Corke's Link.friction); joint 1: 62.6111^2*1.48e-3, 62.6111*0.395
    assert fr.viscous[0] == pytest.approx(62.6111**2 * 1.48e-3)
    assert fr.coulomb_pos[0] == pytest.approx(62.6111 * 0.395)
    assert fr.coulomb_neg[0] == pytest.approx(-62.6111 * 0.435)
    assert np.all(fr.coulomb_pos > 0) and np.all(fr.coulomb_neg < 0)


# --- an independent implementation: Corke's Robotics Toolbox for Python (test-only dependency) ---

def _toolbox_puma():
    rtb = pytest.importorskip("roboticstoolbox", reason="roboticstoolbox-python is in the test extra")
    return rtb.models.DH.Puma560()


def test_rnea_and_inertia_match_robotics_toolbox_on_random_states():
    puma = _toolbox_puma()
    frictionless = puma.nofriction(coulomb=True, viscous=True)
    model = puma560()
    data = model.createData()
    rng = np.random.default_rng(4)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-np.pi, np.pi, 6), rng.uniform(-3, 3, 6), rng.uniform(-10, 10, 6)
        np.testing.assert_allclose(
            pin.rnea(model, data, q, qd, qdd), frictionless.rne(q, qd, qdd), rtol=1e-9, atol=1e-9
        )
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(M, puma.inertia(q), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(gravity(model, q), puma.gravload(q), rtol=1e-9, atol=1e-9)


def test_payload_matches_robotics_toolbox_payload():
    puma = _toolbox_puma()
    q = np.deg2rad([10.0, 30.0, -40.0, 20.0, 50.0, -30.0])
    puma.payload(2.5, [0, 0, 0])     # point mass at the origin of the last link frame
    np.testing.assert_allclose(gravity(puma560(payload=2.5), q), puma.gravload(q), rtol=1e-9, atol=1e-9)


def test_friction_matches_robotics_toolbox_link_friction():
    puma = _toolbox_puma()
    fr = joint_friction()
    for j, link in enumerate(puma.links):
        assert -(fr.viscous[j] * 1.5 + fr.coulomb_pos[j]) == pytest.approx(link.friction(1.5), rel=1e-12)
        assert -(fr.viscous[j] * -1.5 + fr.coulomb_neg[j]) == pytest.approx(link.friction(-1.5), rel=1e-12)
