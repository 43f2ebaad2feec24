/* SPDX-License-Identifier: MIT */
/*
 * Direct image alignment, the orchestration: arguments and workspace, the
 * direct path (gn.c) from the caller's guess, the feature path (features.c)
 * for a start when it fails or is doubtful, the result's plausibility and
 * the quality report.
 *
 * Workspace layout: the solver's state (normal equations, factor, block
 * weights: off the stack, which a microcontroller keeps small), A's and
 * B's pyramid levels 1.. (level 0 is the caller's images), then the
 * template points (PT_STRIDE floats each), then the feature path's area.
 */
#include "align/align_int.h"
#include "base/arena.h"
#include "ptcal/align.h"

/* A direct result whose overlap correlation is below this is checked
 * against an independent feature H (when the fallback is on). */
#define DOUBT_NCC R_(0.9)
/* The verification bound of a result that started from features (see
 * PTCAL_ALIGN_MIN_NCC): right ones of rendered hand-held frames score 0.77
 * and more, those locked onto a near object 0.53-0.63. */
#define FEATURE_MIN_NCC R_(0.7)
/* Quality report: an inlier's residual is within this many robust sigmas. */
#define INLIER_SIGMAS R_(2.5)

/* The enums replaced ints: the same size (the ABI) on every target. */
PTCAL__STATIC_ASSERT(sizeof(ptcal_photometric) == sizeof(int), photometric_is_int_sized);
PTCAL__STATIC_ASSERT(sizeof(ptcal_align_path) == sizeof(int), align_path_is_int_sized);

void ptcal_align_options_default(ptcal_align_options *opt)
{
    if (!opt)
        return;
    opt->levels = 0;
    opt->max_iterations = 40;
    opt->tol = R_(0.002);
    opt->initial = 0;
    opt->search = PTCAL_ALIGN_SEARCH_AUTO;
    opt->max_points = PTCAL_ALIGN_DEFAULT_POINTS;
    opt->photometric = PTCAL_PHOTOMETRIC_FULL;
    opt->fallback = 1;
    opt->cross_check = 0;
    opt->cancel = 0;
    opt->cancel_user = 0;
}

/* The feature path's finest level: half resolution when that is still
 * 160 px wide (the corners there are the most repeatable), else full; its
 * corner budget sizes the workspace. */
static int feature_level(int width) { return width / 2 >= 160 ? 1 : 0; }
static int feature_cap(int width, int height)
{
    const int lf = feature_level(width);
    return ptcal__feature_cap(width >> lf, height >> lf);
}

/* The workspace, one description for the size query (a sizing arena,
 * lvl NULL) and the carve: the direct path's state, A's and B's levels
 * 1.. (all PTCAL_ALIGN_MAX_LEVELS - 1 of them: the size does not know how
 * many the pyramid uses) into lvl[2 l], lvl[2 l + 1], the template points,
 * the feature path's area (after the points: its matches outlive a direct
 * run from them, to check its support). */
typedef struct align_work {
    ptcal__direct_out *d;
    pt_t *pts;
    void *fwork;
} align_work;

static PTCAL_NOINLINE align_work align_layout(ptcal__arena *ar, int width, int height, int maxp, unsigned char **lvl)
{
    align_work w;
    w.d = (ptcal__direct_out *)ptcal__take(ar, sizeof(ptcal__direct_out), 8);
    int lw = width, lh = height;
    for (int l = 1; l < PTCAL_ALIGN_MAX_LEVELS; l++) {
        lw /= 2;
        lh /= 2;
        for (int k = 0; k < 2; k++) {
            unsigned char *p = (unsigned char *)ptcal__take(ar, ptcal__sz_mul((size_t)lw, (size_t)lh), 8);
            if (lvl)
                lvl[2 * l + k] = p;
        }
    }
    w.pts = (pt_t *)ptcal__take(ar, ptcal__sz_mul((size_t)maxp, PT_STRIDE * sizeof(pt_t)), 8);
    w.fwork = ptcal__take(ar, ptcal__feature_bytes(feature_cap(width, height)), 8);
    (void)ptcal__take(ar, 8, 8); /* slack the published totals have always counted */
    return w;
}

size_t ptcal_align_workspace_size(int width, int height, int max_points)
{
    if (!ptcal__frame_size_ok(width, height) || max_points < 0)
        return 0;
    ptcal__arena ar = ptcal__arena_sizing();
    (void)align_layout(&ar, width, height, max_points ? max_points : PTCAL_ALIGN_DEFAULT_POINTS, 0);
    return ptcal__arena_size(&ar);
}

/* The carve (work_size checked) and both pyramids in it; the level
 * pointers in this frame only, gone before the feature path's. */
static PTCAL_NOINLINE align_work align_carve(const ptcal_image *a, const ptcal_image *b, int nl, int maxp, void *work,
                                             size_t work_size, ptcal__level *lv)
{
    unsigned char *lvl[2 * PTCAL_ALIGN_MAX_LEVELS];
    ptcal__arena ar = ptcal__arena_carving(work, work_size);
    const align_work w = align_layout(&ar, a->width, a->height, maxp, lvl);
    ptcal__build_pyramids(a, b, nl, lvl, lv);
    return w;
}

static int options_are_valid(const ptcal_align_options *o)
{
    if (o->levels < 0 || o->levels > PTCAL_ALIGN_MAX_LEVELS || o->max_iterations < 1 || o->max_iterations > 1000 ||
        !(o->tol > 0) || !ptcal_isfinite_r(o->tol) || o->search < PTCAL_ALIGN_SEARCH_AUTO || o->search > 64 ||
        o->max_points < 0 || o->max_points > 1000000)
        return 0;
    if (o->initial && !ptcal__finite9(o->initial))
        return 0;
    return 1;
}

/* Step 1: arguments, options and workspace. */
static ptcal_status align_validate(const ptcal_image *a, const ptcal_image *b, const ptcal_align_options *opt,
                                   const void *work, size_t work_size, const ptcal_real *h, ptcal_align_options *o,
                                   int *maxp)
{
    if (opt)
        *o = *opt;
    else
        ptcal_align_options_default(o);
    if (!a || !b || !h || !work || !a->data || !b->data || !options_are_valid(o))
        return PTCAL_ERR_ARG;
    if (a->width < PTCAL_FRAME_SIDE_MIN || a->height < PTCAL_FRAME_SIDE_MIN || a->stride < a->width ||
        b->stride < b->width)
        return PTCAL_ERR_ARG;
    if (a->width != b->width || a->height != b->height)
        return PTCAL_ERR_SIZE;
    if (((size_t)work & 7u) != 0)
        return PTCAL_ERR_ARG;
    *maxp = o->max_points ? o->max_points : PTCAL_ALIGN_DEFAULT_POINTS;
    const size_t need = ptcal_align_workspace_size(a->width, a->height, *maxp);
    if (need == 0)
        return PTCAL_ERR_ARG;
    if (work_size < need)
        return PTCAL_ERR_WORKSPACE;
    return PTCAL_OK;
}

/* A homography a camera rotation makes keeps the orientation of the image
 * and, over the overlap, scales areas by (cos a / cos b)^3 for rays at
 * angles a, b from the two optical axes: within a factor 16 either way for
 * any lens up to a 120 degree diagonal field.  A converged warp that does
 * not (a mirrored or collapsed fit), or that keeps no grid point of A
 * inside B, is a false optimum, never a result.  Checked on a 9 x 9 grid. */
static int is_plausible(const ptcal__level *l0, const ptcal_real *h)
{
    const ptcal_real det = ptcal_mat3_det(h);
    if (!(det > 0))
        return 0;
    int inside = 0;
    for (int gy = 0; gy < 9; gy++)
        for (int gx = 0; gx < 9; gx++) {
            const ptcal_real x = (ptcal_real)gx * (ptcal_real)(l0->w - 1) / 8;
            const ptcal_real y = (ptcal_real)gy * (ptcal_real)(l0->h - 1) / 8;
            const ptcal_real z = h[6] * x + h[7] * y + h[8];
            if (!(z > 0))
                continue;
            const ptcal_real u = (h[0] * x + h[1] * y + h[2]) / z, v = (h[3] * x + h[4] * y + h[5]) / z;
            if (!(u >= 0 && v >= 0 && u <= (ptcal_real)(l0->w - 1) && v <= (ptcal_real)(l0->h - 1)))
                continue;
            /* d(u, v) / d(x, y) = det(H) / z^3 */
            const ptcal_real j = det / (z * z * z);
            if (!(j > R_(1.0) / R_(16.0) && j < R_(16.0)))
                return 0;
            inside++;
        }
    return inside > 0;
}

/* How the result was reached, for the quality report. */
typedef struct align_path {
    ptcal_align_path path;
    int f_in, f_match;
    ptcal_real agree;
} align_path;

/* Mean corner distance (level-0 px) between two homographies. */
static ptcal_real corner_distance(const ptcal__level *l0, const ptcal_real *h1, const ptcal_real *h2)
{
    ptcal_real agree = 0;
    for (int k = 0; k < 4; k++) {
        ptcal_real x = (k & 1) ? (ptcal_real)(l0->w - 1) : 0, y = (k & 2) ? (ptcal_real)(l0->h - 1) : 0;
        ptcal_real z1 = h1[6] * x + h1[7] * y + h1[8], z2 = h2[6] * x + h2[7] * y + h2[8];
        agree += RHYPOT((h1[0] * x + h1[1] * y + h1[2]) / z1 - (h2[0] * x + h2[1] * y + h2[2]) / z2,
                        (h1[3] * x + h1[4] * y + h1[5]) / z1 - (h2[3] * x + h2[4] * y + h2[5]) / z2);
    }
    agree *= R_(0.25);
    return ptcal_isfinite_r(agree) ? agree : R_(1e9);
}

/* Whether the RANSAC inliers of the feature run in fwork support h (level
 * 0): half of them within 1.5 px of the feature level (their RANSAC
 * bound is 3 px; a correct H keeps most of them within a pixel, a fit a few
 * pixels off does not). */
static int is_supported(const ptcal_real *h, int lf, const void *fwork, int cap, const align_path *ap)
{
    ptcal_real hl[9];
    for (int i = 0; i < 9; i++)
        hl[i] = h[i];
    for (int l = 0; l < lf; l++)
        ptcal__level_down(hl, 0);
    int in = 0;
    const int ok = ptcal__feature_support(fwork, cap, ap->f_match, hl, R_(1.5), &in);
    return in > 0 && 2 * ok >= in;
}

/* The direct fit from a feature H (level 0), from the feature level down
 * (the coarser levels would blend a near object's parallax into the
 * background's motion), verified: it must keep the consensus's support,
 * and correlate over the overlap as a right H does (RANSAC can lock onto
 * one plane of a scene with depth, a near object under parallax, whose H
 * its own inliers support; over the whole overlap such an H correlates
 * less). */
static ptcal_status from_features(const ptcal__level *lv, int lf, const ptcal_align_options *o, const ptcal_real *hf,
                                  pt_t *pts, int maxp, ptcal__direct_out *d, const void *fwork, int cap,
                                  const align_path *ap)
{
    ptcal_status st = ptcal__direct_align(lv, lf, o, hf, 2, pts, maxp, d);
    if (st == PTCAL_OK && (!is_supported(d->hp, lf, fwork, cap, ap) || !(d->ncc >= FEATURE_MIN_NCC)))
        st = PTCAL_ERR_NO_CONVERGENCE;
    return st;
}

/* Step 2: the direct path; on failure (or when its result is doubtful and
 * the features contradict it) features for a start, then direct again from
 * the feature level; or a feature cross-check of a direct success. */
static ptcal_status align_run(const ptcal__level *lv, int nl, const ptcal_align_options *o, const align_work *w,
                              int maxp, align_path *ap)
{
    pt_t *pts = w->pts;
    ptcal__direct_out *d = w->d;
    ap->path = PTCAL_ALIGN_PATH_DIRECT;
    ap->f_in = ap->f_match = 0;
    ap->agree = -1;
    /* the automatic search: wide without a guess, the guess's own
     * uncertainty with one */
    const int search = o->search != PTCAL_ALIGN_SEARCH_AUTO ? o->search : o->initial ? 6 : 12;
    ptcal_status st = ptcal__direct_align(lv, nl - 1, o, o->initial, search, pts, maxp, d);
    /* the feature levels: from feature_level() down, as far as the pyramid goes */
    int lf = feature_level(lv[0].w);
    if (lf >= nl)
        lf = nl - 1;
    ptcal__fimg fl[PTCAL_FEAT_LEVELS];
    int nfl = 0;
    for (int l = lf; l < nl && nfl < PTCAL_FEAT_LEVELS; l++, nfl++) {
        fl[nfl].a = lv[l].a;
        fl[nfl].b = lv[l].b;
        fl[nfl].sa = lv[l].sa;
        fl[nfl].sb = lv[l].sb;
        fl[nfl].w = lv[l].w;
        fl[nfl].h = lv[l].h;
    }
    const int cap = feature_cap(lv[0].w, lv[0].h);
    void *fwork = w->fwork;
    const int doubtful = st == PTCAL_OK && o->fallback && d->ncc < DOUBT_NCC;
    if (!(((st == PTCAL_ERR_NO_CONVERGENCE || st == PTCAL_ERR_NO_OVERLAP) && o->fallback) || doubtful ||
          (st == PTCAL_OK && o->cross_check)))
        return st;
    ptcal_real hf[9], h1[9];
    if (ptcal__feature_h(fl, nfl, cap, fwork, h1, &ap->f_in, &ap->f_match) != PTCAL_OK)
        return st; /* no independent evidence: the direct result stands or falls alone */
    for (int i = 0; i < 9; i++)
        hf[i] = h1[i];
    for (int l = lf; l > 0; l--)
        ptcal__level_down(hf, 1);
    if (st == PTCAL_OK) {
        ap->agree = corner_distance(&lv[0], d->hp, hf);
        if (!doubtful || is_supported(d->hp, lf, fwork, cap, ap))
            return st;
    }
    ap->path = PTCAL_ALIGN_PATH_FEATURES;
    ap->agree = -1;
    st = from_features(lv, lf, o, hf, pts, maxp, d, fwork, cap, ap);
    /* not verified: RANSAC's consensus may mix a near object with the
     * background (a compromise the fit then carries to the near object);
     * once more from the matches again under it, through a rotation */
    if ((st == PTCAL_ERR_NO_CONVERGENCE || st == PTCAL_ERR_NO_OVERLAP) &&
        ptcal__feature_again(fwork, cap, h1, lv[lf].w, lv[lf].h, hf, &ap->f_in, &ap->f_match) == PTCAL_OK) {
        for (int l = lf; l > 0; l--)
            ptcal__level_down(hf, 1);
        st = from_features(lv, lf, o, hf, pts, maxp, d, fwork, cap, ap);
    }
    return st;
}

/* Step 3: the quality report: inliers, photometric RMS, covariance sigma^2
 * M^-1 with sigma^2 = cost / (wsum - np), and the corners' uncertainty. */
static PTCAL_NOINLINE ptcal_status align_report(const ptcal__level *lv, int nl, const ptcal_align_options *o,
                                                const pt_t *pts, ptcal__direct_out *d, const align_path *ap,
                                                ptcal_align_quality *q)
{
    /* filled here, copied out whole: q untouched on error, and this frame
     * (the covariance) not on the stack under the feature path */
    ptcal_align_quality qb, *qq = &qb;
    const int n = d->n, np = ptcal__n_params(o);
    const ptcal_real cost = d->cost, wsum = d->wsum, scale = d->scale;
    int inl = 0;
    for (int i = 0; i < n; i++) {
        ptcal_real r = (ptcal_real)pts[(size_t)i * PT_STRIDE + PT_RES];
        if (!IS_OUTSIDE(r) && RFABS(r) <= INLIER_SIGMAS * scale)
            inl++;
    }
    qq->rms = wsum > 0 ? RSQRT(cost / wsum) : 0;
    qq->overlap = (ptcal_real)d->inside / (ptcal_real)n;
    qq->points = n;
    qq->inliers = inl;
    qq->iterations = d->total_it;
    qq->levels = nl;
    qq->gain = d->st.gain;
    qq->bias = d->st.bias;
    qq->path = ap->path;
    qq->feature_inliers = ap->f_in;
    qq->feature_matches = ap->f_match;
    qq->feature_agreement = ap->agree;
    const ptcal_status st = ptcal__warp_cov(d->m, np, cost, wsum, qq->cov, d->mm);
    if (st != PTCAL_OK)
        return st;
    qq->corner_sigma = ptcal__corners_sigma(&lv[0], qq->cov);
    qq->ncc = d->ncc;
    *q = qb;
    return PTCAL_OK;
}

ptcal_status ptcal_align(const ptcal_image *a, const ptcal_image *b, const ptcal_align_options *opt, void *work,
                         size_t work_size, ptcal_real h[9], ptcal_align_quality *q)
{
    ptcal_align_options o;
    int maxp;
    ptcal_status st = align_validate(a, b, opt, work, work_size, h, &o, &maxp);
    if (st != PTCAL_OK)
        return st;
    const int nl = o.levels ? o.levels : ptcal__auto_levels(a->width, a->height);
    ptcal__level lv[PTCAL_ALIGN_MAX_LEVELS];
    const align_work w = align_carve(a, b, nl, maxp, work, work_size, lv);
    /* B must have texture too (aligning to a blank frame would let the
     * gain collapse to 0 and "explain" it) */
    if (ptcal__count_textured(b->data, b->width, b->height, b->stride, MIN_POINTS_L0) < MIN_POINTS_L0)
        return PTCAL_ERR_NO_TEXTURE;
    ptcal__direct_out *d = w.d;
    align_path ap;
    if ((st = align_run(lv, nl, &o, &w, maxp, &ap)) != PTCAL_OK)
        return st;
    if (!is_plausible(&lv[0], d->hp))
        return PTCAL_ERR_NO_CONVERGENCE; /* a warp no camera rotation makes: not an H to report */
    if (q && (st = align_report(lv, nl, &o, w.pts, d, &ap, q)) != PTCAL_OK)
        return st;
    for (int i = 0; i < 9; i++)
        h[i] = d->hp[i];
    return PTCAL_OK;
}
