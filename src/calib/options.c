/* SPDX-License-Identifier: MIT */
/* Calibration options: defaults, validation, method names, and the
 * tolerance the linear methods judge a null space by. */
#include "calib/calib_int.h"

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

static const char *const method_names[] = {"auto", "hartley", "formula", "alg1", "alg2"};

const char *ptcal_method_name(ptcal_method m)
{
    if ((unsigned)m >= sizeof method_names / sizeof method_names[0])
        return "unknown";
    return method_names[m];
}

static int is_same_string(const char *a, const char *b)
{
    while (*a && *a == *b) {
        a++;
        b++;
    }
    return *a == *b;
}

int ptcal_method_from_name(const char *name)
{
    if (!name)
        return -1;
    for (int i = 0; i < (int)(sizeof method_names / sizeof method_names[0]); i++)
        if (is_same_string(name, method_names[i]))
            return i;
    return -1;
}

/* lo <= x <= hi (false for NaN; with finite bounds, for infinities too). */
static PTCAL_NOINLINE int is_in(ptcal_real x, ptcal_real lo, ptcal_real hi) { return x >= lo && x <= hi; }

/* Image sizes beyond this are not a camera (and would make the
 * normalisation's scale meaningless). */
#define MAX_SIDE R_(1e6)

int ptcal__are_options_valid(const ptcal_options *o)
{
    if ((unsigned)o->method > (unsigned)PTCAL_METHOD_ALG2)
        return 0;
    if (o->constraints & ~(PTCAL_ZERO_SKEW | PTCAL_SQUARE_PIXEL | PTCAL_KNOWN_PP))
        return 0;
    /* both 0 (unknown), or both a real image size */
    if (!(o->width == 0 && o->height == 0) && !(is_in(o->width, 2, MAX_SIDE) && is_in(o->height, 2, MAX_SIDE)))
        return 0;
    /* the tolerances and a known principal point: finite */
    const ptcal_real big = PTCAL__BIG;
    if ((o->constraints & PTCAL_KNOWN_PP) && !(is_in(o->cx, -big, big) && is_in(o->cy, -big, big)))
        return 0;
    return is_in(o->min_angle, 0, R_(1.5)) && o->min_angle < R_(1.5) && is_in(o->rotation_tol, RTINY, big) &&
           is_in(o->min_axis_angle, 0, big) && is_in(o->axis_tol, RTINY, big);
}
