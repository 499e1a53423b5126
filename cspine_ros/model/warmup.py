"""Compile every numba kernel once on a tiny model (or load it from the on-disk cache)."""

from __future__ import annotations

import numpy as np

from cspine_ros.model import kernels as K


def run() -> None:
    nb = 1
    y = np.zeros(K.BODY_STRIDE * nb)
    y[3] = 1.0
    exc = np.zeros(K.EXC_SIZE)
    line_i = np.zeros((1, K.N_LINE_I), np.int64)
    line_i[0, 1] = -1
    line_i[0, 3] = -1
    line_f = np.zeros((1, K.N_LINE_F))
    line_f[0, 6:11] = 1.0
    joint_i = np.array([[-1, 0]], np.int64)
    joint_f = np.zeros((1, K.N_JOINT_F))
    joint_f[0, 6] = 1.0
    m = K.KModel(np.ones(nb), np.tile(np.eye(3), (nb, 1, 1)), np.tile(np.eye(3), (nb, 1, 1)), line_i, line_f,
                 joint_i, joint_f, np.array([[0, 0, -1]], np.int64), np.zeros((1, K.N_CONTACT_F)),
                 np.zeros(1, np.int64), np.zeros((1, 3)))
    d = K.KData(np.zeros(1, np.bool_), np.zeros((nb, 6)), np.zeros((nb, K.N_FRAME)), np.zeros((5, y.size)),
                np.zeros(K.EXC_SIZE))
    out = np.zeros(y.size)
    K.derivative(m, d, y, exc, out)
    K.rk4_advance(m, d, y, 1, 1e-4, exc, exc)
    K.line_outputs(m, d, y, exc, np.zeros((1, 3)))
    K.section_wrench(m, d, y, exc, np.ones(nb, np.bool_), 0.0, 0.0, 0.0, np.zeros(6))
    K.update_failures(m, d, y)
    K.line_state(m, y, 0)
    K.joint_wrench(m, y, 0)
    from cspine_ros.model.implicit_damping import rk4_advance_implicit

    imp = K.KImplicit(np.ones((1, 3)), np.zeros(nb, np.int64), np.zeros(3 * nb, np.int64))
    rk4_advance_implicit(m, m, imp, d, y, 1, 1e-4, exc, exc, np.zeros((3 * nb + 1, 3 * nb)),
                         np.zeros((nb, K.N_FRAME)))
