"""The Monte Carlo's consistency metrics: the rotation-consistent velocity error."""

import numpy as np
from scipy.spatial.transform import Rotation

from bench.montecarlo import rotation_consistent_velocity
from ins import errorstate
from ins.attitude import quat_from_euler, quat_mul

X_HAT = np.r_[0.6, 0.2, 50.0, 3.0, -2.0, 0.1, quat_from_euler(0.02, -0.01, 2.5)]


def _turned(x, alpha):
    """``x`` (10,) turned about the local down axis by ``alpha``: attitude and velocity."""
    out = x.copy()
    r = Rotation.from_rotvec([0.0, 0.0, alpha])  # the oracle for R_D(alpha)
    out[3:6] = r.apply(x[3:6])
    q = r.as_quat()  # scipy is scalar-last
    out[6:10] = quat_mul(np.r_[q[3], q[:3]], x[6:10])
    return out


def test_a_pure_heading_error_leaves_no_rotation_consistent_velocity_error():
    truth = _turned(X_HAT, 0.12)  # the 7 deg of heading the paper IMU drifts by
    e = errorstate.error_between(X_HAT, np.zeros(6), truth, np.zeros(6))
    P = np.eye(15) * 1e-2
    ev, Pv = rotation_consistent_velocity(X_HAT[3:6], truth[3:6], e, P)
    assert np.isclose(e[8], 0.12, atol=1e-12)
    assert np.linalg.norm(e[3:6]) > 0.4  # the additive error: |v| psi_D
    assert np.max(np.abs(ev)) < 1e-12
    # T P T^T: the velocity block plus psi_D's column through (e_D x v_hat)
    g = np.array([-X_HAT[4], X_HAT[3], 0.0])
    assert np.allclose(Pv, 1e-2 * (np.eye(3) + np.outer(g, g)), rtol=1e-12)


def test_the_rotation_consistent_error_is_the_additive_one_to_first_order():
    rng = np.random.default_rng(3)
    for scale in (1e-3, 1e-4):
        truth = _turned(X_HAT, scale * rng.normal())
        truth[3:6] += scale * rng.normal(size=3)
        e = errorstate.error_between(X_HAT, np.zeros(6), truth, np.zeros(6))
        ev, _ = rotation_consistent_velocity(X_HAT[3:6], truth[3:6], e, np.eye(15))
        first = e[3:6] + e[8] * np.array([-X_HAT[4], X_HAT[3], 0.0])
        assert np.linalg.norm(ev - first) < 10 * scale**2 * np.linalg.norm(X_HAT[3:6])
