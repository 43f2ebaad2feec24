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

static int str_eq(const char *a, const char *b)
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
        if (str_eq(name, method_names[i]))
            return i;
    return -1;
}

int ptcal__options_valid(const ptcal_options *o)
{
    if ((unsigned)o->method > (unsigned)PTCAL_METHOD_ALG2)
        return 0;
    if (o->constraints & ~(PTCAL_ZERO_SKEW | PTCAL_SQUARE_PIXEL | PTCAL_KNOWN_PP))
        return 0;
    if (!ptcal_isfinite_r(o->width) || !ptcal_isfinite_r(o->height) || o->width < 0 || o->height < 0)
        return 0;
    if ((o->width > 0) != (o->height > 0))
        return 0;
    if ((o->constraints & PTCAL_KNOWN_PP) && (!ptcal_isfinite_r(o->cx) || !ptcal_isfinite_r(o->cy)))
        return 0;
    if (!(o->min_angle >= 0) || !(o->min_angle < R_(1.5)) || !(o->rotation_tol > 0) || !(o->min_axis_angle >= 0) ||
        !(o->axis_tol > 0) || !ptcal_isfinite_r(o->rotation_tol) ||
        !ptcal_isfinite_r(o->min_axis_angle) || !ptcal_isfinite_r(o->axis_tol))
        return 0;
    return 1;
}
