/*
 * Shared preparation of homographies: normalisation, det = 1 scaling, the
 * eigen-structure (rotation angle, fixed axis, complex eigenvector), and the
 * symmetric-matrix parametrisations the linear methods solve in.
 */
#include "internal.h"

void ptcal_options_default(ptcal_options *opt)
{
    if (!opt)
        return;
    opt->method = PTCAL_METHOD_AUTO;
    opt->constraints = 0;
    opt->cx = opt->cy = 0;
    opt->width = opt->height = 0;
    opt->axes = 0;
    opt->min_angle = R_(0.2) * RPI / R_(180.0);
    opt->rotation_tol = R_(0.05);
    opt->min_axis_angle = R_(1.0) * RPI / R_(180.0);
    opt->axis_tol = R_(0.2);
}

ptcal_real ptcal__gap_tol(void)
{
#if defined(PTCAL_REAL_FLOAT) && PTCAL_REAL_FLOAT
    return R_(3e-6);
#else
    return R_(1e-13);
#endif
}

int ptcal__prepare(const ptcal_real h[9], const ptcal_norm *nm, const ptcal_options *opt,
                   ptcal_prep *out)
{
    return ptcal__prepare_ex(h, nm, opt, 1, out);
}

int ptcal__prepare_ex(const ptcal_real h[9], const ptcal_norm *nm, const ptcal_options *opt, int need_f,
                      ptcal_prep *out)
{
    if (!ptcal__finite9(h))
        return PTCAL_ERR_NONFINITE;
    /* g = N h N^{-1}, N = [[1/s,0,-cx/s],[0,1/s,-cy/s],[0,0,1]]:
     * rows 0, 1 of N h are (h_r - c_r h_2) / s; then columns 0, 1 scale by s
     * and column 2 becomes cx col0 + cy col1 + col2 (before scaling). */
    const ptcal_real s = nm->s, cx = nm->cx, cy = nm->cy, is = R_(1.0) / s;
    ptcal_real t[9], g[9];
    for (int c = 0; c < 3; c++) {
        t[c] = (h[c] - cx * h[6 + c]) * is;
        t[3 + c] = (h[3 + c] - cy * h[6 + c]) * is;
        t[6 + c] = h[6 + c];
    }
    for (int r = 0; r < 3; r++) {
        g[3 * r] = s * t[3 * r];
        g[3 * r + 1] = s * t[3 * r + 1];
        g[3 * r + 2] = cx * t[3 * r] + cy * t[3 * r + 1] + t[3 * r + 2];
    }
    ptcal_real det = ptcal_mat3_det(g);
    if (!(RFABS(det) > RTINY) || !(RFABS(det) > R_(1e3) * PTCAL_REAL_EPSILON * ptcal__hadamard(g)))
        return PTCAL_ERR_SINGULAR;
    ptcal_real k = RCBRT(det);
    for (int i = 0; i < 9; i++)
        out->p[i] = g[i] / k;
    ptcal_eigen3 e;
    int st = ptcal__eig3(out->p, &e, need_f);
    if (st == PTCAL_ERR_DEGENERATE)
        return PTCAL_ERR_STATIONARY; /* p = I: no motion at all */
    if (st != PTCAL_OK)
        return st;
    if (e.n_real == 3) {
        /* Real spectrum: near-identity (noise split the pair) or not a
         * rotation at all. */
        for (int i = 0; i < 3; i++)
            if (RFABS(e.value[i].re - R_(1.0)) > opt->rotation_tol)
                return PTCAL_ERR_NOT_ROTATION;
        return PTCAL_ERR_STATIONARY;
    }
    ptcal_real dev1 = RFABS(e.value[0].re - R_(1.0));
    ptcal_real dev2 = RFABS(ptcal_c_abs(e.value[1]) - R_(1.0));
    if (dev1 > opt->rotation_tol || dev2 > opt->rotation_tol)
        return PTCAL_ERR_NOT_ROTATION;
    /* angle = atan2(|Im|, Re) of the pair; below min_angle (< pi/2) is
     * stationary: compared through the sine, no atan2 on this path */
    const ptcal_real mag = ptcal_c_abs(e.value[1]);
    out->co = e.value[1].re / mag;
    out->si = RFABS(e.value[1].im) / mag;
    if (out->co > 0 && out->si < RSIN(opt->min_angle))
        return PTCAL_ERR_STATIONARY;
    for (int i = 0; i < 3; i++) {
        out->t3[i] = e.vector[0][i].re;
        out->f[i] = e.vector[1][i];
    }
    return PTCAL_OK;
}

void ptcal__scale_guess(const ptcal_real (*h)[9], int n, ptcal_norm *nm)
{
    /* |h13|, |h23| ~ f theta and |h31|, |h32| ~ theta / f for a rotation */
    ptcal_real num = 0, den = 0;
    for (int i = 0; i < n; i++) {
        ptcal_real d = RCBRT(ptcal_mat3_det(h[i]));
        if (!(RFABS(d) > 0) || !ptcal_isfinite_r(d))
            continue;
        num += ptcal_sq(h[i][2] / d) + ptcal_sq(h[i][5] / d);
        den += ptcal_sq(h[i][6] / d) + ptcal_sq(h[i][7] / d);
    }
    nm->cx = nm->cy = 0;
    if (den > 0 && num > 0)
        nm->s = RSQRT(RSQRT(num / den));
    else /* a roll: no perspective row; the translation sets the scale */
        nm->s = num > 1 ? RSQRT(num) : R_(1.0);
    if (!(nm->s > 0) || !ptcal_isfinite_r(nm->s))
        nm->s = 1;
}

int ptcal__prepare_single(const ptcal_real h[9], const ptcal_options *opt, ptcal_norm *nm, ptcal_prep *pp)
{
    ptcal_options def;
    if (!opt) {
        ptcal_options_default(&def);
        opt = &def;
    }
    ptcal__scale_guess((const ptcal_real(*)[9])h, 1, nm);
    return ptcal__prepare(h, nm, opt, pp);
}

int ptcal_analyze(const ptcal_real h[9], const ptcal_options *opt, ptcal_real *angle,
                  ptcal_real t3[3], ptcal_complex f[3])
{
    if (!h)
        return PTCAL_ERR_ARG;
    ptcal_norm nm;
    ptcal_prep pp;
    int st = ptcal__prepare_single(h, opt, &nm, &pp);
    if (st != PTCAL_OK)
        return st;
    /* back to pixel coordinates: v = N^{-1} v' = diag(s, s, 1) v' */
    ptcal_real tp[3] = {nm.s * pp.t3[0], nm.s * pp.t3[1], pp.t3[2]};
    ptcal_complex fp[3] = {{nm.s * pp.f[0].re, nm.s * pp.f[0].im},
                           {nm.s * pp.f[1].re, nm.s * pp.f[1].im},
                           {pp.f[2].re, pp.f[2].im}};
    ptcal_real tn = ptcal_vec3_norm(tp), fn = ptcal_cvec3_norm(fp);
    if (angle)
        *angle = RATAN2(pp.si, pp.co);
    for (int i = 0; i < 3; i++) {
        if (t3)
            t3[i] = tp[i] / tn;
        if (f) {
            f[i].re = fp[i].re / fn;
            f[i].im = fp[i].im / fn;
        }
    }
    return PTCAL_OK;
}

ptcal_axis ptcal__nearest_axis(const ptcal_real t3[3])
{
    ptcal_real ax = RFABS(t3[0]), ay = RFABS(t3[1]), az = RFABS(t3[2]);
    if (ax >= ay && ax >= az)
        return PTCAL_AXIS_X;
    return ay >= az ? PTCAL_AXIS_Y : PTCAL_AXIS_Z;
}

const unsigned char ptcal__ut_r[6] = {0, 0, 0, 1, 1, 2}, ptcal__ut_c[6] = {0, 1, 2, 1, 2, 2};

enum { U00, U01, U02, U11, U12, U22, UNONE = 255 };

static void add_basis(ptcal_symbasis *sb, unsigned char t1, unsigned char t2)
{
    sb->term1[sb->m] = t1;
    sb->term2[sb->m] = t2;
    sb->m++;
}

void ptcal__symbasis(unsigned constraints, ptcal_symbasis *sb)
{
    const int pp = (constraints & PTCAL_KNOWN_PP) != 0;
    const int sq = (constraints & PTCAL_SQUARE_PIXEL) != 0;
    const int zs = sq || (constraints & PTCAL_ZERO_SKEW) != 0;
    sb->m = 0;
    if (!zs) {
        /* DIAC C = K K^T; with the principal point at the origin C13 = C23 = 0 */
        sb->use_omega = 0;
        add_basis(sb, U00, UNONE);
        add_basis(sb, U01, UNONE);
        if (!pp)
            add_basis(sb, U02, UNONE);
        add_basis(sb, U11, UNONE);
        if (!pp)
            add_basis(sb, U12, UNONE);
        add_basis(sb, U22, UNONE);
    } else {
        /* IAC omega = K^-T K^-1: zero skew <=> w12 = 0; square: w11 = w22;
         * principal point at the origin (zero skew): w13 = w23 = 0 */
        sb->use_omega = 1;
        if (sq) {
            add_basis(sb, U00, U11);
        } else {
            add_basis(sb, U00, UNONE);
            add_basis(sb, U11, UNONE);
        }
        if (!pp) {
            add_basis(sb, U02, UNONE);
            add_basis(sb, U12, UNONE);
        }
        add_basis(sb, U22, UNONE);
    }
}

int ptcal__solve_sym(const ptcal_symbasis *sb, const ptcal_real *nrm, unsigned constraints, ptcal_real k[9])
{
    ptcal_real x[6], gap;
    int st = ptcal_psd_null(nrm, sb->m, x, &gap);
    if (st != PTCAL_OK)
        return st;
    if (sb->m >= 2 && !(gap > ptcal__gap_tol()))
        return PTCAL_ERR_DEGENERATE;
    return ptcal__k_from_sym(sb, x, constraints, k);
}

int ptcal__k_from_sym(const ptcal_symbasis *sb, const ptcal_real *x, unsigned constraints,
                      ptcal_real k[9])
{
    ptcal_real s[9] = {0}, c[9];
    for (int j = 0; j < sb->m; j++)
        for (int t = 0; t < 2; t++) {
            unsigned char u = t ? sb->term2[j] : sb->term1[j];
            if (u > 5)
                continue;
            int a = ptcal__ut_r[u], b = ptcal__ut_c[u];
            s[3 * a + b] += x[j];
            if (a != b)
                s[3 * b + a] += x[j];
        }
    if (sb->use_omega) {
        if (ptcal_mat3_inverse(s, c) != PTCAL_OK)
            return PTCAL_ERR_NOT_POSDEF;
    } else {
        for (int i = 0; i < 9; i++)
            c[i] = s[i];
    }
    if (c[8] < 0)
        for (int i = 0; i < 9; i++)
            c[i] = -c[i];
    ptcal_real kk[9];
    int st = ptcal_chol_upper3(c, kk);
    if (st != PTCAL_OK)
        return st;
    for (int i = 0; i < 9; i++)
        kk[i] /= kk[8];
    /* The parametrisation already imposes the constraints; clear the
     * rounding residue so they hold exactly. */
    if (constraints & (PTCAL_ZERO_SKEW | PTCAL_SQUARE_PIXEL))
        kk[1] = 0;
    if (constraints & PTCAL_SQUARE_PIXEL)
        kk[0] = kk[4] = R_(0.5) * (kk[0] + kk[4]);
    if (constraints & PTCAL_KNOWN_PP)
        kk[2] = kk[5] = 0;
    if (!ptcal_mat3_isfinite(kk) || !(kk[0] > 0) || !(kk[4] > 0))
        return PTCAL_ERR_NOT_POSDEF;
    for (int i = 0; i < 9; i++)
        k[i] = kk[i];
    return PTCAL_OK;
}
