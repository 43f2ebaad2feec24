/* SPDX-License-Identifier: MIT */
/* The frame graph of ptcal frames (graph.h). */
#include "graph.h"

#include <math.h>
#include <string.h>

int graph_find(const frame_graph *g, int a, int b)
{
    for (int k = 0; k < g->ne; k++)
        if ((g->e[k].a == a && g->e[k].b == b) || (g->e[k].a == b && g->e[k].b == a))
            return k;
    return -1;
}

int graph_candidate(frame_graph *g, int a, int b, unsigned from)
{
    if (a == b || a < 0 || b < 0 || a >= g->n || b >= g->n)
        return -1;
    int k = graph_find(g, a, b);
    if (k >= 0) {
        g->e[k].from |= from;
        return k;
    }
    if (g->ne >= GRAPH_MAX_EDGES)
        return -1;
    k = g->ne++;
    memset(&g->e[k], 0, sizeof g->e[k]);
    /* the lower frame first: x_b ~ H x_a with a < b, as the tracks want */
    g->e[k].a = a < b ? a : b;
    g->e[k].b = a < b ? b : a;
    g->e[k].from = from;
    return k;
}

static int uf_find(int *p, int i)
{
    while (p[i] != i)
        i = p[i] = p[p[i]];
    return i;
}

/* An edge's strength for the spanning tree: overlap times correlation
 * (the pairs that share most and match best carry the start best). */
static double strength(const graph_edge *e) { return (double)e->q.overlap * (double)e->q.ncc; }

static void tree_from(frame_graph *g, int root, int c)
{
    int queue[GRAPH_MAX_FRAMES], head = 0, tail = 0, seen[GRAPH_MAX_FRAMES] = {0};
    queue[tail++] = root;
    seen[root] = 1;
    g->parent[root] = g->pedge[root] = -1;
    ptcal_mat3_identity(g->g[root]);
    while (head < tail) {
        const int u = queue[head++];
        /* the unseen neighbours of u, strongest edge first */
        for (;;) {
            int best = -1;
            for (int k = 0; k < g->ne; k++) {
                const graph_edge *e = &g->e[k];
                if (!e->used || (e->a != u && e->b != u))
                    continue;
                const int v = e->a == u ? e->b : e->a;
                if (seen[v] || g->comp[v] != c)
                    continue;
                if (best < 0 || strength(e) > strength(&g->e[best]))
                    best = k;
            }
            if (best < 0)
                break;
            const graph_edge *e = &g->e[best];
            const int v = e->a == u ? e->b : e->a;
            ptcal_real huv[9];
            if (e->a == u)
                memcpy(huv, e->h, sizeof huv);
            else if (ptcal_mat3_inverse(e->h, huv) != PTCAL_OK)
                ptcal_mat3_identity(huv);          /* cannot happen for a verified H */
            ptcal_mat3_mul(huv, g->g[u], g->g[v]); /* root -> u -> v */
            /* det 1, not h[8] = 1: past 90 degrees from the root h[8] is
             * small or negative, and K^-1 H K must stay a rotation */
            const double d = cbrt((double)ptcal_mat3_det(g->g[v]));
            for (int i = 0; i < 9; i++)
                g->g[v][i] = (ptcal_real)(g->g[v][i] / d);
            g->parent[v] = u;
            g->pedge[v] = best;
            seen[v] = 1;
            queue[tail++] = v;
        }
    }
}

void graph_build(frame_graph *g, int ref)
{
    int p[GRAPH_MAX_FRAMES], deg[GRAPH_MAX_FRAMES] = {0};
    for (int i = 0; i < g->n; i++)
        p[i] = i;
    for (int k = 0; k < g->ne; k++)
        if (g->e[k].used) {
            deg[g->e[k].a]++;
            deg[g->e[k].b]++;
            const int ra = uf_find(p, g->e[k].a), rb = uf_find(p, g->e[k].b);
            if (ra != rb)
                p[ra < rb ? rb : ra] = ra < rb ? ra : rb;
        }
    /* the sets, then their order: by size, the reference's first among
     * equals, else by their lowest frame */
    int set[GRAPH_MAX_FRAMES], size[GRAPH_MAX_FRAMES] = {0}, ns = 0, id[GRAPH_MAX_FRAMES];
    for (int i = 0; i < g->n; i++) {
        const int r = uf_find(p, i);
        int s = 0;
        while (s < ns && set[s] != r)
            s++;
        if (s == ns)
            set[ns++] = r;
        size[s]++;
        id[i] = s;
    }
    const int refset = id[ref];
    int order[GRAPH_MAX_FRAMES];
    for (int s = 0; s < ns; s++)
        order[s] = s;
    for (int s = 1; s < ns; s++) /* insertion sort: sizes down, stable */
        for (int t = s; t > 0; t--) {
            const int x = order[t - 1], y = order[t];
            const int better = size[y] > size[x] || (size[y] == size[x] && y == refset);
            if (!better)
                break;
            order[t - 1] = y;
            order[t] = x;
        }
    int rank[GRAPH_MAX_FRAMES];
    for (int s = 0; s < ns; s++)
        rank[order[s]] = s;
    g->ncomp = ns;
    for (int i = 0; i < g->n; i++)
        g->comp[i] = rank[id[i]];
    for (int c = 0; c < ns; c++) {
        g->csize[c] = size[order[c]];
        int root = -1;
        for (int i = 0; i < g->n; i++)
            if (g->comp[i] == c && (root < 0 || deg[i] > deg[root]))
                root = i;
        if (g->comp[ref] == c)
            root = ref;
        g->root[c] = root;
        tree_from(g, root, c);
    }
}

void thumb_make(const ptcal_image *im, thumb *t)
{
    const int big = im->width > im->height ? im->width : im->height;
    const int step = (big + THUMB_MAX - 1) / THUMB_MAX;
    t->step = step;
    t->w = im->width / step;
    t->h = im->height / step;
    double sum = 0, sq = 0;
    for (int y = 0; y < t->h; y++)
        for (int x = 0; x < t->w; x++) {
            unsigned s = 0;
            for (int v = 0; v < step; v++) {
                const unsigned char *row = im->data + (size_t)(y * step + v) * (size_t)im->stride + (size_t)(x * step);
                for (int u = 0; u < step; u++)
                    s += row[u];
            }
            const double m = (double)s / (step * step);
            t->v[y * t->w + x] = (float)m;
            sum += m;
            sq += m * m;
        }
    const int n = t->w * t->h;
    const double mean = n ? sum / n : 0, var = n ? sq / n - mean * mean : 0;
    const double sd = var > 1e-9 ? sqrt(var) : 1;
    for (int i = 0; i < n; i++)
        t->v[i] = (float)((t->v[i] - mean) / sd);
}

/* The correlation of a's (x, y) with b's (x - dx, y - dy) over their
 * overlap, or -2 when it covers less than a quarter of the frame or is
 * flat. */
static double shifted_ncc(const thumb *a, const thumb *b, int dx, int dy)
{
    const int w = a->w, h = a->h;
    const int x0 = dx > 0 ? dx : 0, x1 = dx > 0 ? w : w + dx;
    const int y0 = dy > 0 ? dy : 0, y1 = dy > 0 ? h : h + dy;
    const int n = (x1 - x0) * (y1 - y0);
    if (x1 <= x0 || y1 <= y0 || n < w * h / 4)
        return -2;
    double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
    for (int y = y0; y < y1; y++) {
        const float *pa = a->v + y * w, *pb = b->v + (y - dy) * w - dx;
        for (int x = x0; x < x1; x++) {
            const double u = pa[x], v = pb[x];
            sa += u;
            sb += v;
            saa += u * u;
            sbb += v * v;
            sab += u * v;
        }
    }
    const double va = saa - sa * sa / n, vb = sbb - sb * sb / n;
    if (va <= 1e-9 || vb <= 1e-9)
        return -2;
    return (sab - sa * sb / n) / sqrt(va * vb);
}

double thumb_score(const thumb *a, const thumb *b, double *sx, double *sy)
{
    *sx = *sy = 0;
    if (a->w != b->w || a->h != b->h || a->w < 4 || a->h < 4)
        return 0;
    const int w = a->w, h = a->h;
    double best = -1;
    int bx = 0, by = 0;
    /* every shift (every second one finds a neighbour's peak on real
     * panoramas, whose low-overlap pairs the aligner then misses) */
    for (int dy = -(h - 2); dy <= h - 2; dy++)
        for (int dx = -(w - 2); dx <= w - 2; dx++) {
            const double r = shifted_ncc(a, b, dx, dy);
            if (r > best) {
                best = r;
                bx = dx;
                by = dy;
            }
        }
    double r3[3][3];
    for (int pass = 0; pass < 2; pass++) { /* the best's neighbours, again if it moved */
        const int cx = bx, cy = by;
        for (int dy = -1; dy <= 1; dy++)
            for (int dx = -1; dx <= 1; dx++) {
                const double r = shifted_ncc(a, b, cx + dx, cy + dy);
                r3[dy + 1][dx + 1] = r;
                if (r > best) {
                    best = r;
                    bx = cx + dx;
                    by = cy + dy;
                }
            }
        if (bx == cx && by == cy)
            break;
    }
    *sx = bx;
    *sy = by;
    /* to a fraction of a thumbnail pixel: the parabola through the peak
     * and its neighbours, each way (when the peak is the centre) */
    const double *row = r3[1];
    if (row[0] > -2 && row[2] > -2 && row[1] == best) {
        const double den = row[0] - 2 * row[1] + row[2];
        if (den < 0)
            *sx += 0.5 * (row[0] - row[2]) / den;
    }
    if (r3[0][1] > -2 && r3[2][1] > -2 && r3[1][1] == best) {
        const double den = r3[0][1] - 2 * r3[1][1] + r3[2][1];
        if (den < 0)
            *sy += 0.5 * (r3[0][1] - r3[2][1]) / den;
    }
    return best;
}

double graph_overlap(const ptcal_real h[9], int w, int hh)
{
    int in = 0, all = 0;
    for (int j = 0; j < 12; j++)
        for (int i = 0; i < 12; i++, all++) {
            const double x = (w - 1) * (i + 0.5) / 12, y = (hh - 1) * (j + 0.5) / 12;
            const double z = (double)h[6] * x + (double)h[7] * y + (double)h[8];
            if (!(z > 0))
                continue;
            const double u = ((double)h[0] * x + (double)h[1] * y + (double)h[2]) / z;
            const double v = ((double)h[3] * x + (double)h[4] * y + (double)h[5]) / z;
            in += u >= 0 && v >= 0 && u <= w - 1 && v <= hh - 1;
        }
    return (double)in / all;
}

int graph_rotation(const ptcal_real K[9], const ptcal_real H[9], ptcal_real R[9], ptcal_real *err)
{
    ptcal_real ki[9], t[9], q[9];
    if (ptcal_mat3_inverse(K, ki) != PTCAL_OK)
        return -1;
    ptcal_mat3_mul(ki, H, t);
    ptcal_mat3_mul(t, K, q);
    const double d = (double)ptcal_mat3_det(q);
    if (!(fabs(d) > 0) || !isfinite(d))
        return -1;
    const double s = cbrt(d); /* the sign too: det 1 */
    for (int i = 0; i < 9; i++)
        q[i] = (ptcal_real)(q[i] / s);
    if (err) {
        ptcal_real qt[9], qq[9];
        ptcal_mat3_transpose(q, qt);
        ptcal_mat3_mul(qt, q, qq);
        double e = 0;
        for (int i = 0; i < 9; i++) {
            const double v = (double)qq[i] - (i % 4 == 0);
            e += v * v;
        }
        *err = (ptcal_real)sqrt(e);
    }
    /* the nearest rotation: Newton's polar iteration R <- (R + R^-T) / 2 */
    for (int it = 0; it < 20; it++) {
        ptcal_real inv[9], invt[9];
        if (ptcal_mat3_inverse(q, inv) != PTCAL_OK)
            return -1;
        ptcal_mat3_transpose(inv, invt);
        double change = 0;
        for (int i = 0; i < 9; i++) {
            const ptcal_real v = (q[i] + invt[i]) / 2;
            change += fabs((double)(v - q[i]));
            q[i] = v;
        }
        if (change < 1e-12)
            break;
    }
    memcpy(R, q, sizeof q);
    return 0;
}

void graph_axis_angle(const ptcal_real R[9], ptcal_real axis[3], ptcal_real *angle)
{
    const double v[3] = {(double)(R[7] - R[5]), (double)(R[2] - R[6]), (double)(R[3] - R[1])};
    const double s = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]), c = (double)(R[0] + R[4] + R[8]) - 1;
    *angle = (ptcal_real)atan2(s, c);
    for (int i = 0; i < 3; i++)
        axis[i] = (ptcal_real)(s > 0 ? v[i] / s : i == 1);
}

double graph_axis_spread(const ptcal_real (*axes)[3], const double *w, int n)
{
    double S[9] = {0};
    for (int k = 0; k < n; k++)
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                S[3 * i + j] += w[k] * (double)axes[k][i] * (double)axes[k][j];
    /* the dominant axis: power iteration on S (positive semidefinite) */
    double u[3] = {0, 1, 0};
    for (int it = 0; it < 100; it++) {
        double v[3], l = 0;
        for (int i = 0; i < 3; i++) {
            v[i] = S[3 * i] * u[0] + S[3 * i + 1] * u[1] + S[3 * i + 2] * u[2];
            l += v[i] * v[i];
        }
        if (!(l > 0))
            return 0;
        for (int i = 0; i < 3; i++)
            u[i] = v[i] / sqrt(l);
    }
    /* each axis's angle from it, those of rotations of GRAPH_AXIS_MIN_ANGLE
     * and more (a small rotation's axis is mostly noise); the m-th
     * largest, m = max(2, n / 10): one wrong pair does not make a second
     * axis, a second row of frames does */
    double d[GRAPH_MAX_EDGES];
    int nd = 0;
    for (int k = 0; k < n && nd < GRAPH_MAX_EDGES; k++) {
        if (!(w[k] >= GRAPH_AXIS_MIN_ANGLE))
            continue;
        const double c = fabs(u[0] * (double)axes[k][0] + u[1] * (double)axes[k][1] + u[2] * (double)axes[k][2]);
        d[nd++] = acos(c < 1 ? c : 1);
    }
    const int m = nd / 10 > 2 ? nd / 10 : 2;
    if (nd < m)
        return 0;
    for (int i = 1; i < nd; i++) /* descending */
        for (int j = i; j > 0 && d[j - 1] < d[j]; j--) {
            const double t = d[j];
            d[j] = d[j - 1];
            d[j - 1] = t;
        }
    return d[m - 1];
}
