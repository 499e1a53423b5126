"""Implicit joint damping: the rotational damping of flagged joints, integrated implicitly after each RK4 step.

Why: in a chain of light vertebrae, the rotational damping c between neighbours gives overdamped modes with
eigenvalues up to ≈ 4 c / I (I the slice inertia about the joint axis). Explicit RK4 is stable only for
h |λ| ≤ 2.79, so the physiological c = 0.1 s × k on the lateral and axial axes of the disc levels would need a
20 µs step (docs/full_cervical_model.md, Stable step). That damping is linear in the angular velocities,
so it can be taken out of the RK4 stages and applied exactly where it is stiff: implicitly.

The scheme (Lie splitting, RK4 stays the core): one RK4 step of the derivative WITHOUT the flagged joints'
rotational damping (the model's *stage* arrays, :attr:`cspine_ros.model.model.Model.k_stage`), then the
damping flow over the same step, backward Euler, orientations held:

    (J + h K) Ω⁺ = J Ω,    J = blockdiag(R_i I_i R_iᵀ),    Ω_i = R_i w_i,

with K the damping "Laplacian" of the flagged joints in B: D_j = R_a diag(c_j) R_aᵀ added to the (a, a) and
(b, b) blocks and subtracted from (a, b), (b, a) (only (b, b) for a joint on the base). J + hK is
symmetric positive definite: one Cholesky solve of 3 × (bodies touched) unknowns per step. Backward Euler
is unconditionally stable and damps every such mode, so the step is set by what stays explicit. The
splitting error is first order in h times the damping rate of the slow (physical) motion; measured
against the scipy reference of the full derivative in test/engine/test_implicit_damping.py and
docs/engine.md.

Everything that is not integration (outputs, section loads, the numpy and scipy references, the
equilibrium) uses the full derivative, damping included: the split changes how the ODE is integrated,
not the ODE.
"""

from __future__ import annotations

import math

from numba import njit

from cspine_ros.model import kernels as K


@njit(**K.HOT)
def damping_update(m, cimp, imap, d, y, h, A):  # pragma: no cover - compiled
    """Backward-Euler update of the angular velocities in ``y`` (in place) by the implicit rotational
    damping ``cimp`` (nj, 3) [N m s/rad] over ``h`` [s]. ``imap`` (nb,): each body's block in the reduced
    system (-1: no implicit joint touches it; its velocity is left alone); ``A`` (N + 1, N) scratch, N =
    3 × the bodies touched. Uses d.C for the frames (recomputed here)."""
    nb = m.mass.shape[0]
    N = A.shape[1]
    C = d.C
    K.body_frames(y, nb, C)
    inertia = m.inertia
    for r in range(N + 1):
        for c in range(N):
            A[r, c] = 0.0
    for i in range(nb):
        bi = imap[i]
        if bi < 0:
            continue
        o = i * K.BODY_STRIDE
        # the inertia in B, J = R I R^T, and the angular momentum R (I w)
        for r in range(3):
            for c in range(3):
                s = 0.0
                for p in range(3):
                    for q in range(3):
                        s += C[i, 3 * r + p] * inertia[i, p, q] * C[i, 3 * c + q]
                A[3 * bi + r, 3 * bi + c] = s
        wx, wy, wz = y[o + 10], y[o + 11], y[o + 12]
        hx = inertia[i, 0, 0] * wx + inertia[i, 0, 1] * wy + inertia[i, 0, 2] * wz
        hy = inertia[i, 1, 0] * wx + inertia[i, 1, 1] * wy + inertia[i, 1, 2] * wz
        hz = inertia[i, 2, 0] * wx + inertia[i, 2, 1] * wy + inertia[i, 2, 2] * wz
        for r in range(3):
            A[N, 3 * bi + r] = C[i, 3 * r] * hx + C[i, 3 * r + 1] * hy + C[i, 3 * r + 2] * hz
    joint_i = m.joint_i
    for j in range(joint_i.shape[0]):
        c0, c1, c2 = cimp[j, 0], cimp[j, 1], cimp[j, 2]
        if c0 == 0.0 and c1 == 0.0 and c2 == 0.0:
            continue
        a = joint_i[j, 0]
        b = joint_i[j, 1]
        ib = imap[b]
        ia = imap[a] if a >= 0 else -1
        for r in range(3):
            for s in range(3):
                if a >= 0:  # D = R_a diag(c) R_a^T: the damping acts on the axes of frame a
                    D = (C[a, 3 * r] * c0 * C[a, 3 * s] + C[a, 3 * r + 1] * c1 * C[a, 3 * s + 1]
                         + C[a, 3 * r + 2] * c2 * C[a, 3 * s + 2])
                else:
                    D = (c0 if r == 0 else (c1 if r == 1 else c2)) if r == s else 0.0
                hD = h * D
                A[3 * ib + r, 3 * ib + s] += hD
                if ia >= 0:
                    A[3 * ia + r, 3 * ia + s] += hD
                    A[3 * ia + r, 3 * ib + s] -= hD
                    A[3 * ib + r, 3 * ia + s] -= hD
    # Cholesky factor L (lower triangle of A, in place), then L L^T x = rhs (row N)
    for k in range(N):
        s = A[k, k]
        for p in range(k):
            s -= A[k, p] * A[k, p]
        s = math.sqrt(s)
        A[k, k] = s
        for i in range(k + 1, N):
            t = A[i, k]
            for p in range(k):
                t -= A[i, p] * A[k, p]
            A[i, k] = t / s
    for i in range(N):
        t = A[N, i]
        for p in range(i):
            t -= A[i, p] * A[N, p]
        A[N, i] = t / A[i, i]
    for i in range(N - 1, -1, -1):
        t = A[N, i]
        for p in range(i + 1, N):
            t -= A[p, i] * A[N, p]
        A[N, i] = t / A[i, i]
    for i in range(nb):
        bi = imap[i]
        if bi < 0:
            continue
        o = i * K.BODY_STRIDE
        Ox, Oy, Oz = A[N, 3 * bi], A[N, 3 * bi + 1], A[N, 3 * bi + 2]
        y[o + 10] = C[i, 0] * Ox + C[i, 3] * Oy + C[i, 6] * Oz
        y[o + 11] = C[i, 1] * Ox + C[i, 4] * Oy + C[i, 7] * Oz
        y[o + 12] = C[i, 2] * Ox + C[i, 5] * Oy + C[i, 8] * Oz


@njit(**K.HOT)
def add_damping_acceleration(m, cimp, C, y, dy):  # pragma: no cover - compiled
    """Add to the angular accelerations in ``dy`` what the implicit damping ``cimp`` contributes at state
    ``y`` (frames in ``C``, filled for ``y``): a stage derivative plus this is the full derivative (the
    criteria channels between samples need the full one)."""
    joint_i = m.joint_i
    ii = m.inv_inertia
    for j in range(joint_i.shape[0]):
        c0, c1, c2 = cimp[j, 0], cimp[j, 1], cimp[j, 2]
        if c0 == 0.0 and c1 == 0.0 and c2 == 0.0:
            continue
        a = joint_i[j, 0]
        b = joint_i[j, 1]
        Wx, Wy, Wz = C[b, 9], C[b, 10], C[b, 11]
        if a >= 0:
            Wx, Wy, Wz = Wx - C[a, 9], Wy - C[a, 10], Wz - C[a, 11]
            rx = C[a, 0] * Wx + C[a, 3] * Wy + C[a, 6] * Wz
            ry = C[a, 1] * Wx + C[a, 4] * Wy + C[a, 7] * Wz
            rz = C[a, 2] * Wx + C[a, 5] * Wy + C[a, 8] * Wz
            m0, m1, m2 = -c0 * rx, -c1 * ry, -c2 * rz
            Mx = C[a, 0] * m0 + C[a, 1] * m1 + C[a, 2] * m2
            My = C[a, 3] * m0 + C[a, 4] * m1 + C[a, 5] * m2
            Mz = C[a, 6] * m0 + C[a, 7] * m1 + C[a, 8] * m2
        else:
            Mx, My, Mz = -c0 * Wx, -c1 * Wy, -c2 * Wz
        for body, sg in ((b, 1.0), (a, -1.0)):
            if body < 0:
                continue
            o = body * K.BODY_STRIDE
            tx = sg * (C[body, 0] * Mx + C[body, 3] * My + C[body, 6] * Mz)
            ty = sg * (C[body, 1] * Mx + C[body, 4] * My + C[body, 7] * Mz)
            tz = sg * (C[body, 2] * Mx + C[body, 5] * My + C[body, 8] * Mz)
            dy[o + 10] += ii[body, 0, 0] * tx + ii[body, 0, 1] * ty + ii[body, 0, 2] * tz
            dy[o + 11] += ii[body, 1, 0] * tx + ii[body, 1, 1] * ty + ii[body, 1, 2] * tz
            dy[o + 12] += ii[body, 2, 0] * tx + ii[body, 2, 1] * ty + ii[body, 2, 2] * tz


@njit(**K.HOT)
def rk4_advance_split(m, ms, cimp, imap, d, y, n_steps, h, exc0, exc1, A):  # pragma: no cover - compiled
    """:func:`cspine_ros.model.kernels.rk4_advance` with the implicit damping split off: each step is an
    RK4 step of the stage arrays ``ms`` followed by :func:`damping_update`. Same excitation interpolation,
    quaternion normalisation and failure checks. Returns the number of ligaments that failed."""
    n = y.shape[0]
    nb = m.mass.shape[0]
    sc = d.scratch
    ex = d.ex
    nfail = 0
    for s in range(n_steps):
        a0 = s / n_steps
        am = (s + 0.5) / n_steps
        a1 = (s + 1.0) / n_steps
        for k in range(K.EXC_SIZE):
            ex[k] = exc0[k] + a0 * (exc1[k] - exc0[k])
        nfail += K.derivative_c(ms, d, y, ex, sc[0], True)
        for k in range(K.EXC_SIZE):
            ex[k] = exc0[k] + am * (exc1[k] - exc0[k])
        for k in range(n):
            sc[4, k] = y[k] + 0.5 * h * sc[0, k]
        K.derivative_c(ms, d, sc[4], ex, sc[1], False)
        for k in range(n):
            sc[4, k] = y[k] + 0.5 * h * sc[1, k]
        K.derivative_c(ms, d, sc[4], ex, sc[2], False)
        for k in range(K.EXC_SIZE):
            ex[k] = exc0[k] + a1 * (exc1[k] - exc0[k])
        for k in range(n):
            sc[4, k] = y[k] + h * sc[2, k]
        K.derivative_c(ms, d, sc[4], ex, sc[3], False)
        for k in range(n):
            y[k] += h / 6.0 * (sc[0, k] + 2.0 * sc[1, k] + 2.0 * sc[2, k] + sc[3, k])
        K.normalize_quats(y, nb)
        damping_update(m, cimp, imap, d, y, h, A)
    nfail += K.update_failures(m, d, y)
    return nfail


@njit(**K.HOT)
def _assemble_factor(m, cimp, imap, C, gh, A):  # pragma: no cover - compiled
    """W = J + gh K (frames in C) into A[:N] and its Cholesky factor in place (lower triangle)."""
    nb = m.mass.shape[0]
    N = A.shape[1]
    inertia = m.inertia
    for r in range(N):
        for c in range(N):
            A[r, c] = 0.0
    for i in range(nb):
        bi = imap[i]
        if bi < 0:
            continue
        for r in range(3):
            for c in range(3):
                s = 0.0
                for p in range(3):
                    for q in range(3):
                        s += C[i, 3 * r + p] * inertia[i, p, q] * C[i, 3 * c + q]
                A[3 * bi + r, 3 * bi + c] = s
    joint_i = m.joint_i
    for j in range(joint_i.shape[0]):
        c0, c1, c2 = cimp[j, 0], cimp[j, 1], cimp[j, 2]
        if c0 == 0.0 and c1 == 0.0 and c2 == 0.0:
            continue
        a = joint_i[j, 0]
        b = joint_i[j, 1]
        ib = imap[b]
        ia = imap[a] if a >= 0 else -1
        for r in range(3):
            for s in range(3):
                if a >= 0:
                    D = (C[a, 3 * r] * c0 * C[a, 3 * s] + C[a, 3 * r + 1] * c1 * C[a, 3 * s + 1]
                         + C[a, 3 * r + 2] * c2 * C[a, 3 * s + 2])
                else:
                    D = (c0 if r == 0 else (c1 if r == 1 else c2)) if r == s else 0.0
                hD = gh * D
                A[3 * ib + r, 3 * ib + s] += hD
                if ia >= 0:
                    A[3 * ia + r, 3 * ia + s] += hD
                    A[3 * ia + r, 3 * ib + s] -= hD
                    A[3 * ib + r, 3 * ia + s] -= hD
    for k in range(N):
        s = A[k, k]
        for p in range(k):
            s -= A[k, p] * A[k, p]
        s = math.sqrt(s)
        A[k, k] = s
        for i in range(k + 1, N):
            t = A[i, k]
            for p in range(k):
                t -= A[i, p] * A[k, p]
            A[i, k] = t / s


@njit(**K.HOT)
def _w_correct(m, cimp, imap, C0, C, dy, gh, A):  # pragma: no cover - compiled
    """Stage correction of the linearly implicit (W-) scheme: dy (a stage derivative without the implicit
    damping) gets a = a_E + W^-1 (tau_D - gh K a_E) in its angular accelerations, a_E = R w'_E in B,
    tau_D = -K_s Omega the implicit damping at this stage (frames C), K and W from the step start (C0)."""
    nb = m.mass.shape[0]
    N = A.shape[1]
    rhs = A[N]
    for k in range(N):
        rhs[k] = 0.0
    joint_i = m.joint_i
    for j in range(joint_i.shape[0]):
        c0, c1, c2 = cimp[j, 0], cimp[j, 1], cimp[j, 2]
        if c0 == 0.0 and c1 == 0.0 and c2 == 0.0:
            continue
        a = joint_i[j, 0]
        b = joint_i[j, 1]
        ob = b * K.BODY_STRIDE
        # a_E of b and a in B
        bx = C[b, 0] * dy[ob + 10] + C[b, 1] * dy[ob + 11] + C[b, 2] * dy[ob + 12]
        by_ = C[b, 3] * dy[ob + 10] + C[b, 4] * dy[ob + 11] + C[b, 5] * dy[ob + 12]
        bz = C[b, 6] * dy[ob + 10] + C[b, 7] * dy[ob + 11] + C[b, 8] * dy[ob + 12]
        Wx, Wy, Wz = C[b, 9], C[b, 10], C[b, 11]
        if a >= 0:
            oa = a * K.BODY_STRIDE
            ax_ = C[a, 0] * dy[oa + 10] + C[a, 1] * dy[oa + 11] + C[a, 2] * dy[oa + 12]
            ay_ = C[a, 3] * dy[oa + 10] + C[a, 4] * dy[oa + 11] + C[a, 5] * dy[oa + 12]
            az_ = C[a, 6] * dy[oa + 10] + C[a, 7] * dy[oa + 11] + C[a, 8] * dy[oa + 12]
            Wx, Wy, Wz = Wx - C[a, 9], Wy - C[a, 10], Wz - C[a, 11]
            bx, by_, bz = bx - ax_, by_ - ay_, bz - az_
            # damping at this stage: axes of frame a (stage frames)
            rx = C[a, 0] * Wx + C[a, 3] * Wy + C[a, 6] * Wz
            ry = C[a, 1] * Wx + C[a, 4] * Wy + C[a, 7] * Wz
            rz = C[a, 2] * Wx + C[a, 5] * Wy + C[a, 8] * Wz
            m0, m1, m2 = -c0 * rx, -c1 * ry, -c2 * rz
            Mx = C[a, 0] * m0 + C[a, 1] * m1 + C[a, 2] * m2
            My = C[a, 3] * m0 + C[a, 4] * m1 + C[a, 5] * m2
            Mz = C[a, 6] * m0 + C[a, 7] * m1 + C[a, 8] * m2
            # - gh K a_E with the step-start frames
            ex = C0[a, 0] * bx + C0[a, 3] * by_ + C0[a, 6] * bz
            ey = C0[a, 1] * bx + C0[a, 4] * by_ + C0[a, 7] * bz
            ez = C0[a, 2] * bx + C0[a, 5] * by_ + C0[a, 8] * bz
            n0, n1, n2 = -gh * c0 * ex, -gh * c1 * ey, -gh * c2 * ez
            Mx += C0[a, 0] * n0 + C0[a, 1] * n1 + C0[a, 2] * n2
            My += C0[a, 3] * n0 + C0[a, 4] * n1 + C0[a, 5] * n2
            Mz += C0[a, 6] * n0 + C0[a, 7] * n1 + C0[a, 8] * n2
        else:
            Mx = -c0 * Wx - gh * c0 * bx
            My = -c1 * Wy - gh * c1 * by_
            Mz = -c2 * Wz - gh * c2 * bz
        ib = imap[b]
        rhs[3 * ib] += Mx
        rhs[3 * ib + 1] += My
        rhs[3 * ib + 2] += Mz
        if a >= 0:
            ia = imap[a]
            rhs[3 * ia] -= Mx
            rhs[3 * ia + 1] -= My
            rhs[3 * ia + 2] -= Mz
    for i in range(N):
        t = rhs[i]
        for p in range(i):
            t -= A[i, p] * rhs[p]
        rhs[i] = t / A[i, i]
    for i in range(N - 1, -1, -1):
        t = rhs[i]
        for p in range(i + 1, N):
            t -= A[p, i] * rhs[p]
        rhs[i] = t / A[i, i]
    for i in range(nb):
        bi = imap[i]
        if bi < 0:
            continue
        o = i * K.BODY_STRIDE
        x0, x1, x2 = rhs[3 * bi], rhs[3 * bi + 1], rhs[3 * bi + 2]
        dy[o + 10] += C[i, 0] * x0 + C[i, 3] * x1 + C[i, 6] * x2
        dy[o + 11] += C[i, 1] * x0 + C[i, 4] * x1 + C[i, 7] * x2
        dy[o + 12] += C[i, 2] * x0 + C[i, 5] * x1 + C[i, 8] * x2


W_GAMMA = 0.5  #: W = J + gamma h K: stiff damped modes go to h lambda -> -1/gamma, inside RK4's region


@njit(**K.HOT)
def rk4_advance_w(m, ms, cimp, imap, d, y, n_steps, h, exc0, exc1, A, C0):  # pragma: no cover - compiled
    """RK4 with the implicit joints' damping linearly implicit in every stage (a W-method: W = J + γ h K,
    factored once per step): each stage derivative is the stage arrays' plus the damping, as
    a = a_E + W⁻¹(τ_D − γ h K a_E)."""
    n = y.shape[0]
    nb = m.mass.shape[0]
    sc = d.scratch
    ex = d.ex
    C = d.C
    gh = W_GAMMA * h
    nfail = 0
    for s in range(n_steps):
        a0 = s / n_steps
        am = (s + 0.5) / n_steps
        a1 = (s + 1.0) / n_steps
        K.body_frames(y, nb, C0)
        _assemble_factor(m, cimp, imap, C0, gh, A)
        for k in range(K.EXC_SIZE):
            ex[k] = exc0[k] + a0 * (exc1[k] - exc0[k])
        nfail += K.derivative_c(ms, d, y, ex, sc[0], True)
        _w_correct(m, cimp, imap, C0, C, sc[0], gh, A)
        for k in range(K.EXC_SIZE):
            ex[k] = exc0[k] + am * (exc1[k] - exc0[k])
        for k in range(n):
            sc[4, k] = y[k] + 0.5 * h * sc[0, k]
        K.derivative_c(ms, d, sc[4], ex, sc[1], False)
        _w_correct(m, cimp, imap, C0, C, sc[1], gh, A)
        for k in range(n):
            sc[4, k] = y[k] + 0.5 * h * sc[1, k]
        K.derivative_c(ms, d, sc[4], ex, sc[2], False)
        _w_correct(m, cimp, imap, C0, C, sc[2], gh, A)
        for k in range(K.EXC_SIZE):
            ex[k] = exc0[k] + a1 * (exc1[k] - exc0[k])
        for k in range(n):
            sc[4, k] = y[k] + h * sc[2, k]
        K.derivative_c(ms, d, sc[4], ex, sc[3], False)
        _w_correct(m, cimp, imap, C0, C, sc[3], gh, A)
        for k in range(n):
            y[k] += h / 6.0 * (sc[0, k] + 2.0 * sc[1, k] + 2.0 * sc[2, k] + sc[3, k])
        K.normalize_quats(y, nb)
    nfail += K.update_failures(m, d, y)
    return nfail
