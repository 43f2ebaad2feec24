/* SPDX-License-Identifier: MIT */
/* The single-homography entry points' shared preparation, and
 * ptcal_analyze. */
#include "calib/calib_int.h"

ptcal_status ptcal__prepare_single(const ptcal_real h[9], const ptcal_options *opt, ptcal_norm *nm, ptcal_prep *pp)
{
    ptcal_options def;
    if (!opt) {
        ptcal_options_default(&def);
        opt = &def;
    }
    ptcal__scale_guess(h, 1, nm);
    return ptcal__prepare(h, nm, opt, pp);
}

ptcal_status ptcal_analyze(const ptcal_real h[9], const ptcal_options *opt, ptcal_real *angle, ptcal_real t3[3],
                           ptcal_complex f[3])
{
    if (!h)
        return PTCAL_ERR_ARG;
    ptcal_norm nm;
    ptcal_prep pp;
    const ptcal_status st = ptcal__prepare_single(h, opt, &nm, &pp);
    if (st != PTCAL_OK)
        return st;
    /* back to pixel coordinates: v = N^{-1} v' = diag(s, s, 1) v' */
    ptcal_real tp[3] = {nm.s * pp.t3[0], nm.s * pp.t3[1], pp.t3[2]};
    ptcal_complex fp[3] = {
        {nm.s * pp.f[0].re, nm.s * pp.f[0].im}, {nm.s * pp.f[1].re, nm.s * pp.f[1].im}, {pp.f[2].re, pp.f[2].im}};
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
