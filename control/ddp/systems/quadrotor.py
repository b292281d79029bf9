"""16-state quadrotor with conflicting controls: the pitch flip of report section 3.6 (eq. 161-162).

    dx/dt = f(x) + G (u - v),   x = [r (3), Phi = (phi, theta, psi), r', (p, q, r), Omega (4)]

The report gives the structure, not the model. This is the GRASP/Hummingbird model of Michael,
Mellinger, Lindsey and Kumar (IEEE RAM 2010): Z-X-Y Euler angles (singular at roll = +-pi/2, so a
pitch flip through 2 pi is regular), rotor forces ``k_F w^2`` and moments ``k_M w^2``, first-order
motors ``w' = k_m (w_des - w)`` and the mixer

    w_des = w_h + [dF - dth + dps, dF + dph - dps, dF + dth + dps, dF - dph - dps]

acting on ``u - v = (dF, dph, dth, dps)``, deviations from hover ``(w_h, 0, 0, 0)`` in rad/s.
``Omega`` is stored as the deviation ``w - w_h`` so that the target ``p`` (zero except
``p[4] = theta = 2 pi``, eq. 162) is hover after one full pitch turn. SI units; m = 0.5 kg,
arm 0.175 m, inertia diag(2.32e-3, 2.32e-3, 4e-3), k_F = 6.11e-8 N/rpm^2, k_M = 1.5e-9 N m/rpm^2
(converted to rad/s), k_m = 20 /s.

Cost (report): ``1/2 int (x-p)'Q(x-p) + u'R_u u - v'R_v v dt + 1/2 (x-p)'Q_f(x-p)`` with
``Q = 0.01 Q_f``, ``R_u = 1e-4 I``, ``R_v = 5e-4 I``, ``gamma = 0.5``. ``Q_f`` and ``t_f`` are not
in the report; the defaults here (below) are this implementation's choice.

    >>> quad = quadrotor()
    >>> hover = np.zeros(16)
    >>> bool(np.allclose(quad.f(hover, np.zeros(4), np.zeros(4)), 0.0, atol=1e-12))
    True
"""

from __future__ import annotations

import numpy as np

from zenswarm.control.ddp.problem import GameProblem

RPM = 2 * np.pi / 60  # rad/s per rpm
MASS, ARM, GRAVITY = 0.5, 0.175, 9.81
INERTIA = np.array([2.32e-3, 2.32e-3, 4.0e-3])
K_F = 6.11e-8 / RPM**2  # N / (rad/s)^2
K_M = 1.5e-9 / RPM**2
K_MOTOR = 20.0
W_HOVER = float(np.sqrt(MASS * GRAVITY / (4 * K_F)))
MIXER = np.array([[1, 0, -1, 1], [1, 1, 0, -1], [1, 0, 1, 1], [1, -1, 0, -1]], dtype=float)
#: terminal weights: position, angles, velocity, body rates, motor deviations (this package's choice)
QF_DIAG = np.array([100.0] * 3 + [100.0] * 3 + [10.0] * 3 + [10.0] * 3 + [0.0] * 4)


def quadrotor_f(x, u, v):
    x = np.asarray(x)
    w = np.asarray(u) - np.asarray(v)
    vel, rates, dw = x[..., 6:9], x[..., 9:12], x[..., 12:16]
    ph, th, ps = x[..., 3], x[..., 4], x[..., 5]
    cph, sph, cth, sth, cps, sps = np.cos(ph), np.sin(ph), np.cos(th), np.sin(th), np.cos(ps), np.sin(ps)
    p, q, r = rates[..., 0], rates[..., 1], rates[..., 2]
    # body rates -> Euler rates, inverse of [cth 0 -cph sth; 0 1 sph; sth 0 cph cth] (Z-X-Y)
    ph_dot = cth * p + sth * r
    ps_dot = (-sth * p + cth * r) / cph
    th_dot = q - sph * ps_dot
    omega = W_HOVER + dw
    forces, moments = K_F * omega**2, K_M * omega**2
    thrust = forces.sum(-1) / MASS
    acc = np.stack([thrust * (cps * sth + cth * sph * sps), thrust * (sps * sth - cps * cth * sph),
                    thrust * cph * cth - GRAVITY], axis=-1)
    torque = np.stack([ARM * (forces[..., 1] - forces[..., 3]), ARM * (forces[..., 2] - forces[..., 0]),
                       moments[..., 0] - moments[..., 1] + moments[..., 2] - moments[..., 3]], axis=-1)
    Iw = INERTIA * rates
    gyro = np.stack([q * Iw[..., 2] - r * Iw[..., 1], r * Iw[..., 0] - p * Iw[..., 2],
                     p * Iw[..., 1] - q * Iw[..., 0]], axis=-1)
    rate_dot = (torque - gyro) / INERTIA
    motor_dot = K_MOTOR * (w @ MIXER.T - dw)
    return np.concatenate([vel, np.stack([ph_dot, th_dot, ps_dot], -1), acc, rate_dot, motor_dot], axis=-1)


def quadrotor(horizon=2.0, steps=100, qf_diag=QF_DIAG, q_ratio=0.01, r_u=1e-4, r_v=5e-4, gamma=0.5) -> GameProblem:
    target = np.zeros(16)
    target[4] = 2 * np.pi
    qf = np.asarray(qf_diag, dtype=float)
    q_diag = q_ratio * qf  # Q = 0.01 Q_f (diagonal)

    def cost(x, u, v):
        e = np.asarray(x) - target
        return 0.5 * ((e * e * q_diag).sum(-1) + r_u * (np.asarray(u) ** 2).sum(-1)
                      - r_v * (np.asarray(v) ** 2).sum(-1))

    def terminal(x):
        e = np.asarray(x) - target
        return 0.5 * (e * e * qf).sum(-1)

    return GameProblem("quadrotor", quadrotor_f, cost, terminal, x0=np.zeros(16), n_u=4, n_v=4,
                       horizon=horizon, steps=steps, gamma=gamma,
                       meta={"target": target, "w_hover": W_HOVER, "R_u": r_u, "R_v": r_v})
