"""Prototype numba kernel of rodload.estimate_tip_wrench (methods "paper" and "kirchhoff").

Single shape: points (n, 3) C-contiguous float64. Follows rodload/_frames.py, _selfweight.py,
_wrench.py, _estimate.py formula by formula (scalar loops instead of vectorised ufuncs).

Status codes: 0 ok, 1 straight rod, 2 rank-deficient, -1 non-finite, -2 repeated points,
-3 points out of order, -4 too few points for the window.
"""
# ruff: noqa: E741  (index names j, l as in the numpy code)

import math

import numpy as np
from numba import njit

MAX_CONDITION = 1e8
MAX_TURN = 0.1


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _smallest_eigvec(a00, a01, a02, a11, a12, a22):
    """_smallest_eigval_cf + _eigvec_cf for one symmetric 3x3 matrix."""
    q = (a00 + a11 + a22) / 3
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = (b00 ** 2 + b11 ** 2 + b22 ** 2 + 2 * (a01 ** 2 + a02 ** 2 + a12 ** 2)) / 6
    p = math.sqrt(p2)
    safe = p if p > 0 else 1.0
    det = (b00 * (b11 * b22 - a12 ** 2) - a01 * (a01 * b22 - a12 * a02)
           + a02 * (a01 * a12 - b11 * a02))
    arg = det / (2 * safe * safe * safe)
    arg = min(max(arg, -1.0), 1.0)
    phi = math.acos(arg) / 3
    lam = q + 2 * p * math.cos(phi + 2 * np.pi / 3)
    a, d, f = a00 - lam, a11 - lam, a22 - lam
    b, c, e = a01, a02, a12
    be_cd = b * e - c * d
    cb_ae = c * b - a * e
    ad_bb = a * d - b * b
    bf_ce = b * f - c * e
    cc_af = c * c - a * f
    df_ee = d * f - e * e
    n0 = be_cd * be_cd + cb_ae * cb_ae + ad_bb * ad_bb
    n1 = bf_ce * bf_ce + cc_af * cc_af + cb_ae * cb_ae
    n2 = df_ee * df_ee + bf_ce * bf_ce + be_cd * be_cd
    if n0 >= n1 and n0 >= n2:
        return be_cd, cb_ae, ad_bb
    if n1 >= n2:
        return bf_ce, cc_af, -cb_ae
    return df_ee, -bf_ce, be_cd


@njit(cache=True)
def _derivative(f, s, k, order):
    """rodload._frames._derivative for 1-D f, s of length m."""
    m = f.shape[0]
    out = np.zeros(m)
    if m <= 2 * k:
        return out
    ni = m - 2 * k
    inner = np.empty(ni)
    for i in range(ni):
        fl, fm, fr = f[i], f[i + k], f[i + 2 * k]
        sl, sm, sr = s[i], s[i + k], s[i + 2 * k]
        if order == 1:
            inner[i] = (fr - fl) / (sr - sl)
        else:
            inner[i] = 2 * ((fr - fm) / (sr - sm) - (fm - fl) / (sm - sl)) / (sr - sl)
    for j in range(m):
        idx = min(max(j - k, 0), ni - 1)
        out[j] = inner[idx]
    return out


@njit(cache=True)
def _torsion_exact(F, su):
    """rodload._frames._torsion_cf for one shape: F (3 [t, n, b], m, 3)."""
    m = su.shape[0]
    rate = np.empty(m - 1)
    R = np.empty((3, 3))
    for i in range(m - 1):
        for j in range(3):
            for l in range(3):
                R[j, l] = F[j, i, 0] * F[l, i + 1, 0] + F[j, i, 1] * F[l, i + 1, 1] \
                    + F[j, i, 2] * F[l, i + 1, 2]
        trace = R[0, 0] + R[1, 1] + R[2, 2]
        k0 = (R[2, 1] - R[1, 2]) * 0.5
        k1 = (R[0, 2] - R[2, 0]) * 0.5
        k2 = (R[1, 0] - R[0, 1]) * 0.5
        sin_angle = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
        angle = math.atan2(sin_angle, 0.5 * (trace - 1))
        factor = angle / sin_angle if sin_angle >= 1e-12 else 1.0
        rate[i] = factor * k0 / (su[i + 1] - su[i])
    tau = np.empty(m)
    tau[0] = rate[0]
    tau[m - 1] = rate[m - 2]
    for i in range(1, m - 1):
        tau[i] = (rate[i] + rate[i - 1]) * 0.5
    return tau


@njit(cache=True)
def robust_frames(P, s, k, correct):
    """rodload._frames._robust_frames for one shape P (n, 3) with arc length s (n,).

    Returns F (3, m, 3) = (t, n, b) per used point, kappa (m,), tau (m,).
    """
    n = P.shape[0]
    m = n - 2 * k
    w = 2 * k + 1
    F = np.empty((3, m, 3))
    nrm = np.empty((m, 3))
    cen = np.empty((m, 3))
    S = np.empty((3, 3))
    S2 = np.empty((3, 3))
    S4 = np.empty((3, 3))
    for i in range(m):
        c0 = 0.0
        c1 = 0.0
        c2 = 0.0
        for j in range(w):
            c0 += P[i + j, 0]
            c1 += P[i + j, 1]
            c2 += P[i + j, 2]
        c0 /= w
        c1 /= w
        c2 /= w
        cen[i, 0], cen[i, 1], cen[i, 2] = c0, c1, c2
        s00 = s01 = s02 = s11 = s12 = s22 = 0.0
        for j in range(w):
            u0 = P[i + j, 0] - c0
            u1 = P[i + j, 1] - c1
            u2 = P[i + j, 2] - c2
            s00 += u0 * u0
            s01 += u0 * u1
            s02 += u0 * u2
            s11 += u1 * u1
            s12 += u1 * u2
            s22 += u2 * u2
        S[0, 0], S[0, 1], S[0, 2] = s00, s01, s02
        S[1, 0], S[1, 1], S[1, 2] = s01, s11, s12
        S[2, 0], S[2, 1], S[2, 2] = s02, s12, s22
        tr2 = (s00 + s11 + s22) ** 2
        for a in range(3):
            for b in range(3):
                S2[a, b] = (S[a, 0] * S[0, b] + S[a, 1] * S[1, b] + S[a, 2] * S[2, b]) / tr2
        for a in range(3):
            for b in range(3):
                S4[a, b] = S2[a, 0] * S2[0, b] + S2[a, 1] * S2[1, b] + S2[a, 2] * S2[2, b]
        v0 = P[i + 2 * k, 0] - P[i, 0]
        v1 = P[i + 2 * k, 1] - P[i, 1]
        v2 = P[i + 2 * k, 2] - P[i, 2]
        for _ in range(2):
            a0 = S4[0, 0] * v0 + S4[0, 1] * v1 + S4[0, 2] * v2
            a1 = S4[1, 0] * v0 + S4[1, 1] * v1 + S4[1, 2] * v2
            a2 = S4[2, 0] * v0 + S4[2, 1] * v1 + S4[2, 2] * v2
            v0, v1, v2 = a0, a1, a2
        vn = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        t0, t1, t2 = v0 / vn, v1 / vn, v2 / vn
        F[0, i, 0], F[0, i, 1], F[0, i, 2] = t0, t1, t2
        if abs(t0) < 0.9:
            e0, e1, e2 = 0.0, t2, -t1
        else:
            e0, e1, e2 = -t2, 0.0, t0
        en = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        e0, e1, e2 = e0 / en, e1 / en, e2 / en
        f0, f1, f2 = _cross(t0, t1, t2, e0, e1, e2)
        se0 = s00 * e0 + s01 * e1 + s02 * e2
        se1 = s01 * e0 + s11 * e1 + s12 * e2
        se2 = s02 * e0 + s12 * e1 + s22 * e2
        sf0 = s00 * f0 + s01 * f1 + s02 * f2
        sf1 = s01 * f0 + s11 * f1 + s12 * f2
        sf2 = s02 * f0 + s12 * f1 + s22 * f2
        q11 = e0 * se0 + e1 * se1 + e2 * se2
        q22 = f0 * sf0 + f1 * sf1 + f2 * sf2
        q12 = e0 * sf0 + e1 * sf1 + e2 * sf2
        h = 0.5 * (q11 - q22)
        r = math.sqrt(h * h + q12 * q12)
        if h >= 0:
            cc1 = h + r if r > 0 else 1.0
            cc2 = q12
        else:
            cc1 = q12
            cc2 = r - h
        n0 = cc1 * e0 + cc2 * f0
        n1 = cc1 * e1 + cc2 * f1
        n2 = cc1 * e2 + cc2 * f2
        nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        nrm[i, 0], nrm[i, 1], nrm[i, 2] = n0 / nn, n1 / nn, n2 / nn
    # continuity flips
    sign = 1.0
    for i in range(m):
        if i > 0:
            d = nrm[i, 0] * nrm[i - 1, 0] + nrm[i, 1] * nrm[i - 1, 1] + nrm[i, 2] * nrm[i - 1, 2]
            if d < 0:
                sign = -sign
        F[1, i, 0] = nrm[i, 0] * sign
        F[1, i, 1] = nrm[i, 1] * sign
        F[1, i, 2] = nrm[i, 2] * sign
    # Taubin's circle in (t, n)
    kappa = np.empty(m)
    mom = np.empty((5, m))
    x = np.empty(w)
    y = np.empty(w)
    ksum = 0.0
    for i in range(m):
        t0, t1, t2 = F[0, i, 0], F[0, i, 1], F[0, i, 2]
        n0, n1, n2 = F[1, i, 0], F[1, i, 1], F[1, i, 2]
        xx = yy = xy = 0.0
        for j in range(w):
            u0 = P[i + j, 0] - cen[i, 0]
            u1 = P[i + j, 1] - cen[i, 1]
            u2 = P[i + j, 2] - cen[i, 2]
            xj = u0 * t0 + u1 * t1 + u2 * t2
            yj = u0 * n0 + u1 * n1 + u2 * n2
            x[j] = xj
            y[j] = yj
            xx += xj * xj
            yy += yj * yj
            xy += xj * yj
        zbar = (xx + yy) / w
        scale = 2 * math.sqrt(zbar if zbar > 0 else 1.0)
        zz = zx = zy = 0.0
        for j in range(w):
            zc = x[j] * x[j]
            zc += y[j] * y[j]
            zc -= zbar
            zz += zc * zc
            zx += zc * x[j]
            zy += zc * y[j]
        M00 = zz / (scale * scale * w)
        M01 = zx / (scale * w)
        M02 = zy / (scale * w)
        M12 = xy / w
        M11 = xx / w
        M22 = yy / w
        a, bb, cc = _smallest_eigvec(M00, M01, M02, M11, M12, M22)
        A = a / scale
        D = -A * zbar
        gx = 2 * A * x[k] + bb
        gy = 2 * A * y[k] + cc
        root = math.sqrt(bb * bb + cc * cc - 4 * A * D)
        kap = -2 * A * gy / (root * math.sqrt(gx * gx + gy * gy))
        kappa[i] = kap
        ksum += kap
        if correct:  # _window_moments
            m2 = m4 = m6 = 0.0
            for j in range(w):
                sg = x[j] - x[k]
                sq = sg * sg
                m2 += sg * sg
                m4 += sq * sq
                m6 += sq * (sq * sq)
            m2 /= w
            m4 /= w
            m6 /= w
            mom[0, i] = m2
            mom[1, i] = m4
            mom[2, i] = m6 - m2 * m4  # cov24
            mom[3, i] = m4 - m2 * m2  # var2
            mom[4, i] = m6 - m4 * m4 / m2  # v3
    overall = -1.0 if ksum < 0 else 1.0
    for i in range(m):
        kappa[i] = kappa[i] * overall
        F[1, i, 0] *= overall
        F[1, i, 1] *= overall
        F[1, i, 2] *= overall
        F[2, i, 0], F[2, i, 1], F[2, i, 2] = _cross(F[0, i, 0], F[0, i, 1], F[0, i, 2],
                                                    F[1, i, 0], F[1, i, 1], F[1, i, 2])
    su = s[k:n - k]
    if not correct:  # Eq. (14)
        tau = np.empty(m)
        for i in range(1, m):
            d = F[2, i - 1, 0] * F[1, i, 0] + F[2, i - 1, 1] * F[1, i, 1] \
                + F[2, i - 1, 2] * F[1, i, 2]
            d = min(max(d, -1.0), 1.0)
            tau[i] = math.asin(d) / (su[i] - su[i - 1])
        tau[0] = tau[1]
        return F, kappa, tau
    tau = _torsion_exact(F, su)
    # _window_bias
    d2k = _derivative(kappa, su, k, 2)
    for i in range(m):
        kappa[i] = kappa[i] - mom[2, i] / (12 * mom[3, i]) * (d2k[i] - kappa[i] * tau[i] ** 2)
    # _untilt
    dkappa = _derivative(kappa, su, k, 1)
    dtau = _derivative(tau, su, k, 1)
    G = np.empty((3, m, 3))
    for i in range(m):
        m2, m4, cov24, var2, v3 = mom[0, i], mom[1, i], mom[2, i], mom[3, i], mom[4, i]
        c = m4 / (6 * m2)
        kap = kappa[i]
        nz = abs(kap) > 0
        theta = ((2 * dkappa[i] * tau[i] + kap * dtau[i]) * cov24 / 12
                 + dkappa[i] * tau[i] * v3 / 9)
        theta = theta / ((kap if nz else 1.0) * var2)
        if not nz:
            theta = 0.0
        theta = min(max(theta, -MAX_TURN), MAX_TURN)
        ca = c * dkappa[i]
        cb = c * kap * tau[i]
        u0 = F[0, i, 0] - ca * F[1, i, 0] - cb * F[2, i, 0]
        u1 = F[0, i, 1] - ca * F[1, i, 1] - cb * F[2, i, 1]
        u2 = F[0, i, 2] - ca * F[1, i, 2] - cb * F[2, i, 2]
        un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        u0, u1, u2 = u0 / un, u1 / un, u2 / un
        r0 = F[1, i, 0] - theta * F[2, i, 0]
        r1 = F[1, i, 1] - theta * F[2, i, 1]
        r2 = F[1, i, 2] - theta * F[2, i, 2]
        dd = r0 * u0 + r1 * u1 + r2 * u2
        r0 = r0 - dd * u0
        r1 = r1 - dd * u1
        r2 = r2 - dd * u2
        rn = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        r0, r1, r2 = r0 / rn, r1 / rn, r2 / rn
        G[0, i, 0], G[0, i, 1], G[0, i, 2] = u0, u1, u2
        G[1, i, 0], G[1, i, 1], G[1, i, 2] = r0, r1, r2
        G[2, i, 0], G[2, i, 1], G[2, i, 2] = _cross(u0, u1, u2, r0, r1, r2)
    tau = _torsion_exact(G, su)
    return G, kappa, tau


@njit(cache=True)
def _sv_extremes(A):
    """Largest and smallest singular values of a 6x6 matrix by one-sided (Hestenes) Jacobi.

    Replaces LAPACK's dgesdd (np.linalg.svd costs ~10 us a call inside numba here).
    """
    U = A.copy()
    nc = U.shape[1]
    nr = U.shape[0]
    for _ in range(60):
        rotated = False
        for p in range(nc - 1):
            for r in range(p + 1, nc):
                alpha = beta = gamma = 0.0
                for i in range(nr):
                    alpha += U[i, p] * U[i, p]
                    beta += U[i, r] * U[i, r]
                    gamma += U[i, p] * U[i, r]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2 * gamma)
                t = (1.0 if zeta >= 0 else -1.0) / (abs(zeta) + math.sqrt(1 + zeta * zeta))
                c = 1 / math.sqrt(1 + t * t)
                sn = c * t
                for i in range(nr):
                    up, uq = U[i, p], U[i, r]
                    U[i, p] = c * up - sn * uq
                    U[i, r] = sn * up + c * uq
        if not rotated:
            break
    smax = 0.0
    smin = np.inf
    for j in range(nc):
        acc = 0.0
        for i in range(nr):
            acc += U[i, j] * U[i, j]
        v = math.sqrt(acc)
        smax = max(smax, v)
        smin = min(smin, v)
    return smax, smin


@njit(cache=True)
def solve_augmented(Ac, rows, length, wrench, cov):
    """`rodload._wrench._solve_augmented` for one system, Householder QR and Jacobi written out.

    Ac (7, rows) = [A | y] column-major, overwritten.
    Writes wrench (6,), cov (6, 6); returns (residual, condition, ok).
    """
    R = np.zeros((7, 7))
    nc = min(7, rows)
    for j in range(nc):
        nrm2 = 0.0
        for r in range(j, rows):
            nrm2 += Ac[j, r] * Ac[j, r]
        nrm = math.sqrt(nrm2)
        if nrm == 0.0:
            for c in range(j + 1, 7):
                R[j, c] = Ac[c, j]
            continue
        a0 = Ac[j, j]
        alpha = -nrm if a0 >= 0 else nrm
        Ac[j, j] = a0 - alpha
        vn2 = 2 * nrm * (nrm + abs(a0))
        for c in range(j + 1, 7):
            dot = 0.0
            for r in range(j, rows):
                dot += Ac[j, r] * Ac[c, r]
            f = 2 * dot / vn2
            for r in range(j, rows):
                Ac[c, r] -= f * Ac[j, r]
        R[j, j] = alpha
        for c in range(j + 1, 7):
            R[j, c] = Ac[c, j]
    sse = R[6, 6] ** 2 if rows > 6 else 0.0
    Rs = np.empty((6, 6))
    for i in range(6):
        for j in range(6):
            Rs[i, j] = R[i, j] / length if j < 3 else R[i, j]
    smax, smin = _sv_extremes(Rs)
    condition = smax / smin if smin > 0 else np.inf
    ok = condition < MAX_CONDITION
    X = np.zeros((6, 6))  # R^-1 (R replaced by I where rank-deficient)
    for i in range(5, -1, -1):
        rii = R[i, i] if ok else 1.0
        X[i, i] = 1.0 / rii
        for c in range(i + 1, 6):
            acc = 0.0
            for l in range(i + 1, c + 1):
                acc += (R[i, l] if ok else 0.0) * X[l, c]
            X[i, c] = -acc / rii
    nanf = 1.0 if ok else np.nan
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += X[i, j] * R[j, 6]
        wrench[i] = acc * nanf
    sig2 = sse / max(rows - 6, 1)
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for l in range(6):
                acc += X[i, l] * X[j, l]
            cov[i, j] = acc * sig2 * nanf
    return math.sqrt(sse / rows) * nanf, condition, ok


@njit(cache=True)
def _estimate_into(P, k, kirchhoff, length, EI, GJ, q, min_deflection, wrench, cov):
    """One shape; writes wrench (6,), cov (6, 6); returns (status, residual, condition, ratio)."""
    n = P.shape[0]
    if n < 2 * k + 3 or k < 1:
        return -4, np.nan, np.nan, np.nan
    for i in range(n):
        for c in range(3):
            if not math.isfinite(P[i, c]):
                return -1, np.nan, np.nan, np.nan
    # checks (_check_inputs) and the deflection ratio
    ds = np.empty(n - 1)
    rel2max = 0.0
    ch0, ch1, ch2 = P[n - 1, 0] - P[0, 0], P[n - 1, 1] - P[0, 1], P[n - 1, 2] - P[0, 2]
    cn2 = ch0 * ch0 + ch1 * ch1 + ch2 * ch2
    cn = math.sqrt(cn2 if cn2 > 0 else 1.0)
    ch0, ch1, ch2 = ch0 / cn, ch1 / cn, ch2 / cn
    off2 = -np.inf
    for i in range(n):
        r0, r1, r2 = P[i, 0] - P[0, 0], P[i, 1] - P[0, 1], P[i, 2] - P[0, 2]
        rel2 = r0 * r0 + r1 * r1 + r2 * r2
        rel2max = max(rel2max, rel2)
        along = r0 * ch0 + r1 * ch1 + r2 * ch2
        off2 = max(off2, rel2 - along * along)
        if i < n - 1:
            g0 = P[i + 1, 0] - P[i, 0]
            g1 = P[i + 1, 1] - P[i, 1]
            g2 = P[i + 1, 2] - P[i, 2]
            ds[i] = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    tiny = 1e-9 * max(math.sqrt(rel2max), 1e-300)
    for i in range(n - 1):
        if ds[i] <= tiny:
            return -2, np.nan, np.nan, np.nan
    for i in range(1, n - 1):
        turn = ((P[i + 1, 0] - P[i, 0]) * (P[i, 0] - P[i - 1, 0])
                + (P[i + 1, 1] - P[i, 1]) * (P[i, 1] - P[i - 1, 1])
                + (P[i + 1, 2] - P[i, 2]) * (P[i, 2] - P[i - 1, 2]))
        if turn <= 0:
            return -3, np.nan, np.nan, np.nan
    ratio = math.sqrt(max(off2, 0.0)) / length
    s = np.empty(n)
    s[0] = 0.0
    acc = 0.0
    for i in range(n - 1):
        acc += ds[i]
        s[i + 1] = acc
    F, kappa, tau = robust_frames(P, s, k, kirchhoff)
    m = n - 2 * k
    # self-weight w(s_i) (_selfweight_cf) at the used points
    P1 = np.zeros((n, 3))
    a0 = a1 = a2 = 0.0
    for j in range(n - 2, -1, -1):
        dsj = s[j + 1] - s[j]
        a0 += 0.5 * (P[j + 1, 0] + P[j, 0]) * dsj
        a1 += 0.5 * (P[j + 1, 1] + P[j, 1]) * dsj
        a2 += 0.5 * (P[j + 1, 2] + P[j, 2]) * dsj
        P1[j, 0], P1[j, 1], P1[j, 2] = a0, a1, a2
    tip0, tip1, tip2 = P[n - 1, 0], P[n - 1, 1], P[n - 1, 2]
    rows = 2 * m if kirchhoff else 3 * m
    Ac = np.zeros((7, rows))
    for i in range(m):
        p = i + k
        Q0 = s[n - 1] - s[p]
        w0, w1, w2 = _cross(P1[p, 0] - P[p, 0] * Q0, P1[p, 1] - P[p, 1] * Q0,
                            P1[p, 2] - P[p, 2] * Q0, q[0], q[1], q[2])
        d0, d1, d2 = tip0 - P[p, 0], tip1 - P[p, 1], tip2 - P[p, 2]
        bend = EI * kappa[i]
        if kirchhoff:
            for e in range(2):
                r = 2 * i + e
                v0, v1, v2 = F[1 + e, i, 0], F[1 + e, i, 1], F[1 + e, i, 2]
                x0, x1, x2 = _cross(v0, v1, v2, d0, d1, d2)
                Ac[0, r], Ac[1, r], Ac[2, r] = x0, x1, x2
                Ac[3, r], Ac[4, r], Ac[5, r] = v0, v1, v2
                Ac[6, r] = -(v0 * w0 + v1 * w1 + v2 * w2)
                if e == 1:
                    Ac[6, r] += bend
        else:
            gt = GJ * tau[i]
            r = 3 * i
            Ac[1, r], Ac[2, r] = -d2, d1
            Ac[0, r + 1], Ac[2, r + 1] = d2, -d0
            Ac[0, r + 2], Ac[1, r + 2] = -d1, d0
            Ac[3, r] = Ac[4, r + 1] = Ac[5, r + 2] = 1.0
            Ac[6, r] = (bend * F[2, i, 0] + gt * F[0, i, 0]) - w0
            Ac[6, r + 1] = (bend * F[2, i, 1] + gt * F[0, i, 1]) - w1
            Ac[6, r + 2] = (bend * F[2, i, 2] + gt * F[0, i, 2]) - w2
    residual, condition, ok = solve_augmented(Ac, rows, length, wrench, cov)
    if ratio < min_deflection:
        status = 1
    elif not ok:
        status = 2
    else:
        status = 0
    return status, residual, condition, ratio


@njit(cache=True)
def estimate(P, k, kirchhoff, length, EI, GJ, q, min_deflection):
    """One shape: (status, wrench (6,), residual, condition, covariance (6, 6), ratio)."""
    wrench = np.empty(6)
    cov = np.empty((6, 6))
    status, residual, condition, ratio = _estimate_into(P, k, kirchhoff, length, EI, GJ, q,
                                                        min_deflection, wrench, cov)
    return status, wrench, residual, condition, cov, ratio


@njit(cache=True)
def estimate_batch(Ps, k, kirchhoff, length, EI, GJ, q, min_deflection):
    """`estimate` for points (B, n, 3).

    Returns status (B,), wrench (B, 6), residual (B,), condition (B,), cov (B, 6, 6).
    """
    B = Ps.shape[0]
    status = np.empty(B, np.int64)
    wrench = np.empty((B, 6))
    residual = np.empty(B)
    condition = np.empty(B)
    cov = np.empty((B, 6, 6))
    for b in range(B):
        st, res, cond, _ = _estimate_into(Ps[b], k, kirchhoff, length, EI, GJ, q,
                                          min_deflection, wrench[b], cov[b])
        status[b] = st
        residual[b] = res
        condition[b] = cond
    return status, wrench, residual, condition, cov


def rod_args(rod, gravity=(0.0, 0.0, -9.81)):
    """(length, EI, GJ, q) from a rodload.Rod, as rodload computes them."""
    q = rod.mass_per_length * np.asarray(gravity, dtype=float)
    return rod.length, rod.bending_stiffness, rod.torsional_stiffness, q
