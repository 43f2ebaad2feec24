/* SPDX-License-Identifier: MIT */
/* The general n x n Cholesky factor and its solve: the aligner's normal
 * equations (8 to 15 unknowns) and the tracker's (4, and its field's 10). */
#include "linalg/linalg_int.h"

ptcal_status ptcal__spd_factor(int n, ptcal_real *a, ptcal_real pivot_min)
{
    for (int i = 0; i < n; i++) {
        ptcal_real *ai = a + i * n;
        for (int j = 0; j <= i; j++) {
            const ptcal_real *aj = a + j * n;
            ptcal_real s = ai[j];
            for (int k = 0; k < j; k++)
                s -= ai[k] * aj[k];
            if (i == j) {
                if (!(s > pivot_min))
                    return PTCAL_ERR_SINGULAR;
                ai[i] = RSQRT(s);
            } else {
                ai[j] = s / aj[j];
            }
        }
    }
    return PTCAL_OK;
}

void ptcal__spd_subst(int n, const ptcal_real *l, ptcal_real *b)
{
    for (int i = 0; i < n; i++) {
        const ptcal_real *li = l + i * n;
        ptcal_real s = b[i];
        for (int k = 0; k < i; k++)
            s -= li[k] * b[k];
        b[i] = s / li[i];
    }
    for (int i = n - 1; i >= 0; i--) {
        ptcal_real s = b[i];
        for (int k = i + 1; k < n; k++)
            s -= l[k * n + i] * b[k];
        b[i] = s / l[i * n + i];
    }
}
