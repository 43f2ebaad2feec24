/* SPDX-License-Identifier: MIT */
/* Block Cholesky of the refinement's reduced system: dense storage, but
 * structurally zero blocks are skipped, so that a block-arrow system (every
 * frame linked to the reference only) factors in time linear in the
 * frames, and links between frames cost only their own fill. */
#include "refine/refine_int.h"

#define NZ(s, i, j) ((s)->nz[(i) * (s)->nb + (j)])
#define OFF(b) (3 * (b))
#define END(s, b) ((b) + 1 < (s)->nb ? 3 * (b) + 3 : (s)->n)

ptcal_status ptcal__bchol(ptcal__bsys *s)
{
    const int nb = s->nb, n = s->n;
    ptcal_real *a = s->a;
    /* symbolic: block (i, j), i > j, fills when some k < j links both */
    for (int j = 0; j < nb; j++)
        for (int i = j + 1; i < nb; i++)
            if (!NZ(s, i, j))
                for (int k = 0; k < j; k++)
                    if (NZ(s, i, k) && NZ(s, j, k)) {
                        NZ(s, i, j) = 1;
                        break;
                    }
    /* numeric, left-looking by block column */
    for (int bj = 0; bj < nb; bj++)
        for (int j = OFF(bj); j < END(s, bj); j++) {
            const ptcal_real *lj = a + (size_t)j * (size_t)n;
            for (int bi = bj; bi < nb; bi++) {
                if (!NZ(s, bi, bj))
                    continue;
                for (int i = bi == bj ? j : OFF(bi); i < END(s, bi); i++) {
                    ptcal_real *li = a + (size_t)i * (size_t)n;
                    ptcal_real v = li[j];
                    for (int bk = 0; bk <= bj; bk++) {
                        if (!NZ(s, bi, bk) || !NZ(s, bj, bk))
                            continue;
                        const int k1 = bk == bj ? j : END(s, bk);
                        for (int k = OFF(bk); k < k1; k++)
                            v -= li[k] * lj[k];
                    }
                    if (i == j) {
                        if (!(v > 0) || !ptcal_isfinite_r(v))
                            return PTCAL_ERR_NOT_POSDEF;
                        li[j] = RSQRT(v);
                    } else {
                        li[j] = v / lj[j];
                    }
                }
            }
        }
    return PTCAL_OK;
}

void ptcal__bsolve(const ptcal__bsys *s, ptcal_real *x)
{
    /* L y = x, then L^T z = y: dense (O(n^2), small next to the matches'
     * passes); the factor is zero outside the mask */
    const int n = s->n;
    const ptcal_real *a = s->a;
    for (int i = 0; i < n; i++) {
        const ptcal_real *li = a + (size_t)i * (size_t)n;
        ptcal_real v = x[i];
        for (int k = 0; k < i; k++)
            v -= li[k] * x[k];
        x[i] = v / li[i];
    }
    for (int i = n - 1; i >= 0; i--) {
        ptcal_real v = x[i];
        for (int k = i + 1; k < n; k++)
            v -= a[(size_t)k * (size_t)n + (size_t)i] * x[k];
        x[i] = v / a[(size_t)i * (size_t)n + (size_t)i];
    }
}

void ptcal__blast_inverse_diag(const ptcal__bsys *s, ptcal_real *diag)
{
    const int o = OFF(s->nb - 1), n = s->n, m = n - o;
    const ptcal_real *a = s->a;
    /* column c of L_kk^-1 by forward substitution; diag_i = sum_r (L^-1)_ri^2 */
    for (int i = 0; i < m; i++)
        diag[i] = 0;
    for (int c = 0; c < m; c++) {
        ptcal_real y[PTCAL_P_COUNT];
        for (int i = 0; i < m; i++) {
            const ptcal_real *li = a + (size_t)(o + i) * (size_t)n + (size_t)o; /* row o + i from column o */
            ptcal_real v = i == c ? R_(1.0) : 0;
            for (int k = c; k < i; k++)
                v -= li[k] * y[k];
            y[i] = i < c ? 0 : v / li[i];
        }
        for (int i = c; i < m; i++)
            diag[c] += y[i] * y[i];
    }
}
