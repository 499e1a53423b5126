"""Implicit joint damping: the rotational damping of flagged joints made linearly implicit in every RK4 stage.

Why: in a chain of light vertebrae the rotational damping c between neighbours has overdamped modes with
eigenvalues up to ≈ 4 c / I (I: the slice's inertia about the joint axis). Explicit RK4 is stable only
for h |λ| ≤ 2.79, so the physiological c = 0.1 s × k on the lateral and axial axes of the disc levels
(|λ| ≈ 6.3e4 1/s) would need a 20 µs step. The damping is linear in the angular velocities, so it can be
treated implicitly where it is stiff, with RK4 as the integrator of everything.

The scheme (a W-method on the classic RK4 tableau). Every stage derivative is computed from the *stage*
arrays (:attr:`cspine_ros.model.model.Model.k_stage`: the model without these joints' rotational damping),
giving the angular accelerations a_E in B, and then the damping is added as

    a = a_E + W⁻¹ (τ_D − γ h K a_E),    W = J + γ h K,

- J = blockdiag(R_i I_i R_iᵀ) is the bodies' inertia in B;
- K is the damping "Laplacian" in B: each flagged joint adds D_j = R_a diag(c_j) R_aᵀ to the (a, a) and
  (b, b) blocks and subtracts it from (a, b) and (b, a) (only (b, b) for a joint on the base);
- τ_D = −K Ω is the damping torque at the stage state.

This is the stage equation (J + γhK) a = J a_E + τ_D: for γh → 0 it is the exact derivative. Every damped
mode's rate becomes λ / (1 − γhλ), which lies inside RK4's region for any λ < 0 (hλ → −1/γ = −2). The slow
motion a stiff damper allows (ω ≈ −kθ/c) is unchanged to first order: its rate is off by ≈ γhλ_slow.
W is factored once per step, at the state where the step starts. Its Cholesky factor stays inside the
envelope of the joint graph, :attr:`Model.implicit_first`, so a chain costs O(bodies) rather than
O(bodies³). Each stage then costs two envelope triangular solves.

Measured (docs/engine.md, "Stiff joint damping"; test/engine/test_implicit_damping.py): against an
explicit 5 µs run of the same ODE, the head position error is 0.017 mm at 50 µs. Lie splitting (an RK4
step without the damping, then a backward-Euler damping update) was 3.1 mm, because its stages never see
the damping.

Everything that is not integration uses the full derivative with the damping included: outputs, section
loads, the numpy and scipy references, the equilibrium. The scheme changes how the ODE is integrated, not
the ODE.
"""

from __future__ import annotations

import math

from numba import njit

from cspine_ros.model import kernels as K

#: W = J + GAMMA h K. Stiff damped modes go to h λ → −1/GAMMA = −2, inside RK4's real-axis bound 2.785;
#: the slow motion's rate error is ≈ GAMMA h λ_slow.
GAMMA = 0.5


@njit(**K.INLINE)
def _rot(C, i, x, y, z):  # pragma: no cover - compiled
    """R_i v: a vector in body i's axes to B (R row-major in the frame cache C)."""
    return (C[i, 0] * x + C[i, 1] * y + C[i, 2] * z, C[i, 3] * x + C[i, 4] * y + C[i, 5] * z,
            C[i, 6] * x + C[i, 7] * y + C[i, 8] * z)


@njit(**K.INLINE)
def _rot_t(C, i, x, y, z):  # pragma: no cover - compiled
    """R_iᵀ v: a vector in B to body i's axes."""
    return (C[i, 0] * x + C[i, 3] * y + C[i, 6] * z, C[i, 1] * x + C[i, 4] * y + C[i, 7] * z,
            C[i, 2] * x + C[i, 5] * y + C[i, 8] * z)


@njit(**K.INLINE)
def _damping_moment(C, a, b, c0, c1, c2):  # pragma: no cover - compiled
    """The damping moment [N m] in B that joint (a, b) exerts on b at the state whose frames are in C:
    -D_j (Omega_b - Omega_a), with D_j = R_a diag(c) R_a^T (R_a = I on the base)."""
    Wx, Wy, Wz = C[b, 9], C[b, 10], C[b, 11]
    if a < 0:
        return -c0 * Wx, -c1 * Wy, -c2 * Wz
    rx, ry, rz = _rot_t(C, a, Wx - C[a, 9], Wy - C[a, 10], Wz - C[a, 11])
    return _rot(C, a, -c0 * rx, -c1 * ry, -c2 * rz)


@njit(**K.HOT)
def factor_w(m, cimp, imap, first, C0, gh, A):  # pragma: no cover - compiled
    """W = J + gh K at the frames C0 into A[:N], then its Cholesky factor L in place (lower triangle;
    row r has its first structural non-zero at column first[r], and L keeps that envelope)."""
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
                        s += C0[i, 3 * r + p] * inertia[i, p, q] * C0[i, 3 * c + q]
                A[3 * bi + r, 3 * bi + c] = s
    joint_i = m.joint_i
    for j in range(joint_i.shape[0]):
        c0, c1, c2 = cimp[j, 0], cimp[j, 1], cimp[j, 2]
        if c0 == 0.0 and c1 == 0.0 and c2 == 0.0:
            continue
        a = joint_i[j, 0]
        ib = imap[joint_i[j, 1]]
        ia = imap[a] if a >= 0 else -1
        for r in range(3):
            for s in range(3):
                if a >= 0:  # D = R_a diag(c) R_a^T: the damping acts on the axes of frame a
                    D = (C0[a, 3 * r] * c0 * C0[a, 3 * s] + C0[a, 3 * r + 1] * c1 * C0[a, 3 * s + 1]
                         + C0[a, 3 * r + 2] * c2 * C0[a, 3 * s + 2])
                elif r == s:
                    D = c0 if r == 0 else (c1 if r == 1 else c2)
                else:
                    D = 0.0
                hD = gh * D
                A[3 * ib + r, 3 * ib + s] += hD
                if ia >= 0:
                    A[3 * ia + r, 3 * ia + s] += hD
                    A[3 * ia + r, 3 * ib + s] -= hD
                    A[3 * ib + r, 3 * ia + s] -= hD
    for k in range(N):
        s = A[k, k]
        for p in range(first[k], k):
            s -= A[k, p] * A[k, p]
        s = math.sqrt(s)
        A[k, k] = s
        for i in range(k + 1, N):
            f = first[i]
            if f > k:
                continue
            t = A[i, k]
            for p in range(max(f, first[k]), k):
                t -= A[i, p] * A[k, p]
            A[i, k] = t / s


@njit(**K.HOT)
def stage_correct(m, cimp, imap, first, C0, C, dy, gh, A):  # pragma: no cover - compiled
    """Add the implicit damping to the stage derivative ``dy`` (the stage arrays' derivative at a state
    whose frames are in C): its angular accelerations become a_E + W⁻¹(τ_D − gh K a_E), with K and the
    factor of W (in A) from the step start (frames C0) and τ_D at this state."""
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
        # relative angular acceleration a_E(b) - a_E(a), in B
        ex, ey, ez = _rot(C, b, dy[ob + 10], dy[ob + 11], dy[ob + 12])
        # tau_D: the joint's damping moment at this state ...
        Mx, My, Mz = _damping_moment(C, a, b, c0, c1, c2)
        if a >= 0:
            oa = a * K.BODY_STRIDE
            qx, qy, qz = _rot(C, a, dy[oa + 10], dy[oa + 11], dy[oa + 12])
            ex -= qx
            ey -= qy
            ez -= qz
            # ... minus gh K a_E, K with the step-start frames (as W)
            sx, sy, sz = _rot_t(C0, a, ex, ey, ez)
            nx, ny, nz = _rot(C0, a, -gh * c0 * sx, -gh * c1 * sy, -gh * c2 * sz)
            Mx += nx
            My += ny
            Mz += nz
        else:
            Mx -= gh * c0 * ex
            My -= gh * c1 * ey
            Mz -= gh * c2 * ez
        ib = imap[b]
        rhs[3 * ib] += Mx
        rhs[3 * ib + 1] += My
        rhs[3 * ib + 2] += Mz
        if a >= 0:
            ia = imap[a]
            rhs[3 * ia] -= Mx
            rhs[3 * ia + 1] -= My
            rhs[3 * ia + 2] -= Mz
    # L L^T x = rhs, inside the envelope
    for i in range(N):
        t = rhs[i]
        for p in range(first[i], i):
            t -= A[i, p] * rhs[p]
        rhs[i] = t / A[i, i]
    for i in range(N - 1, -1, -1):
        x = rhs[i] / A[i, i]
        rhs[i] = x
        for p in range(first[i], i):
            rhs[p] -= A[i, p] * x
    for i in range(nb):
        bi = imap[i]
        if bi < 0:
            continue
        o = i * K.BODY_STRIDE
        x0, x1, x2 = _rot_t(C, i, rhs[3 * bi], rhs[3 * bi + 1], rhs[3 * bi + 2])
        dy[o + 10] += x0
        dy[o + 11] += x1
        dy[o + 12] += x2


@njit(**K.HOT)
def add_damping_acceleration(m, cimp, C, dy):  # pragma: no cover - compiled
    """Add to the angular accelerations in ``dy`` what the implicit damping contributes at the state whose
    frames are in ``C``, I⁻¹ Rᵀ τ_D per body: a stage-array derivative plus this is the full derivative
    (the criteria channels between samples take the full one)."""
    joint_i = m.joint_i
    ii = m.inv_inertia
    for j in range(joint_i.shape[0]):
        c0, c1, c2 = cimp[j, 0], cimp[j, 1], cimp[j, 2]
        if c0 == 0.0 and c1 == 0.0 and c2 == 0.0:
            continue
        a = joint_i[j, 0]
        b = joint_i[j, 1]
        Mx, My, Mz = _damping_moment(C, a, b, c0, c1, c2)
        for body, sg in ((b, 1.0), (a, -1.0)):
            if body < 0:
                continue
            o = body * K.BODY_STRIDE
            tx, ty, tz = _rot_t(C, body, Mx, My, Mz)
            tx, ty, tz = sg * tx, sg * ty, sg * tz
            dy[o + 10] += ii[body, 0, 0] * tx + ii[body, 0, 1] * ty + ii[body, 0, 2] * tz
            dy[o + 11] += ii[body, 1, 0] * tx + ii[body, 1, 1] * ty + ii[body, 1, 2] * tz
            dy[o + 12] += ii[body, 2, 0] * tx + ii[body, 2, 1] * ty + ii[body, 2, 2] * tz


@njit(**K.HOT)
def rk4_advance_implicit(m, ms, imp, d, y, n_steps, h, exc0, exc1, A, C0):  # pragma: no cover - compiled
    """:func:`cspine_ros.model.kernels.rk4_advance` (same excitation interpolation, quaternion
    normalisation and failure checks) with the stages on the stage arrays ``ms`` and the implicit joint
    damping ``imp`` (:data:`cspine_ros.model.model.KImplicit`) linearly implicit in each of them. Scratch:
    A (N + 1, N), C0 (nb, N_FRAME). Returns the number of ligaments that failed."""
    n = y.shape[0]
    nb = m.mass.shape[0]
    sc = d.scratch
    ex = d.ex
    C = d.C
    cimp, imap, first = imp.c, imp.map, imp.first
    gh = GAMMA * h
    nfail = 0
    for s in range(n_steps):
        a0 = s / n_steps
        am = (s + 0.5) / n_steps
        a1 = (s + 1.0) / n_steps
        K.body_frames(y, nb, C0)
        factor_w(m, cimp, imap, first, C0, gh, A)
        for k in range(K.EXC_SIZE):
            ex[k] = exc0[k] + a0 * (exc1[k] - exc0[k])
        nfail += K.derivative_c(ms, d, y, ex, sc[0], True)
        stage_correct(m, cimp, imap, first, C0, C, sc[0], gh, A)
        for k in range(K.EXC_SIZE):
            ex[k] = exc0[k] + am * (exc1[k] - exc0[k])
        for k in range(n):
            sc[4, k] = y[k] + 0.5 * h * sc[0, k]
        K.derivative_c(ms, d, sc[4], ex, sc[1], False)
        stage_correct(m, cimp, imap, first, C0, C, sc[1], gh, A)
        for k in range(n):
            sc[4, k] = y[k] + 0.5 * h * sc[1, k]
        K.derivative_c(ms, d, sc[4], ex, sc[2], False)
        stage_correct(m, cimp, imap, first, C0, C, sc[2], gh, A)
        for k in range(K.EXC_SIZE):
            ex[k] = exc0[k] + a1 * (exc1[k] - exc0[k])
        for k in range(n):
            sc[4, k] = y[k] + h * sc[2, k]
        K.derivative_c(ms, d, sc[4], ex, sc[3], False)
        stage_correct(m, cimp, imap, first, C0, C, sc[3], gh, A)
        for k in range(n):
            y[k] += h / 6.0 * (sc[0, k] + 2.0 * sc[1, k] + 2.0 * sc[2, k] + sc[3, k])
        K.normalize_quats(y, nb)
    nfail += K.update_failures(m, d, y)
    return nfail
