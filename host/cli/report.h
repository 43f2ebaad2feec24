/* SPDX-License-Identifier: MIT */
/* The calibration report as SVG: the reference frame with the residual
 * vectors (magnified, coloured by frame), where the correspondences cover
 * the image, the distortion curve, and K +- sigma with the RMS.  Host code. */
#ifndef PTCAL_HOST_REPORT_H
#define PTCAL_HOST_REPORT_H

#include "ptcal/ptcal.h"

/* Write the report to path (atomically); 0, or -1 with errno set and a
 * message naming the path and the reason in err (errlen bytes). */
int report_svg(const char *path, const char *title, const ptcal_image *ref, const ptcal_refine_result *r,
               const ptcal_match *m, int n, char *err, size_t errlen);

#endif
