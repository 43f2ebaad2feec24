/* SPDX-License-Identifier: MIT */
/* The frame graph of ptcal frames: frames are nodes, every verified pair
 * homography (x_b ~ H x_a) an edge.  Candidate pairs, their connected
 * components, a spanning tree per component that gives each frame its
 * start homography to the component's root, whole-frame similarity over
 * thumbnails (candidates whatever the file order), the overlap a rotation
 * estimate predicts, and rotation diagnostics under a K.  Host code. */
#ifndef PTCAL_HOST_GRAPH_H
#define PTCAL_HOST_GRAPH_H

#include "ptcal/ptcal.h"
#include "manifest.h"

#define GRAPH_MAX_FRAMES MAXF
#define GRAPH_MAX_EDGES (GRAPH_MAX_FRAMES * (GRAPH_MAX_FRAMES - 1) / 2)

/* Where a candidate pair came from (bits). */
#define GRAPH_FROM_ORDER 1u     /* neighbours in the given order: i, i+1 and i, i+2 */
#define GRAPH_FROM_LOOP 2u      /* the last frame with the first (a 360 degree pan) */
#define GRAPH_FROM_THUMB 4u     /* whole-frame similarity of the thumbnails */
#define GRAPH_FROM_PREDICTED 8u /* overlap predicted by the current K and rotations */
#define GRAPH_FROM_STRICT 16u   /* --strict: every frame with the reference */

typedef struct graph_edge {
    int a, b;           /* input frames, x_b ~ h x_a */
    unsigned from;      /* GRAPH_FROM_* */
    int tried;          /* aligned (st holds the status) */
    ptcal_status st;    /* the alignment's status */
    int used;           /* a verified homography still in the graph */
    const char *reason; /* why not used (static text), NULL when used */
    ptcal_real h[9];
    ptcal_align_quality q;
} graph_edge;

typedef struct frame_graph {
    int n;  /* frames */
    int ne; /* edges */
    graph_edge e[GRAPH_MAX_EDGES];
    /* from graph_build: components by size (largest first; the reference's
     * first among equals), each frame's component, every component's root,
     * the spanning tree (parent frame and edge, -1 at a root) and the
     * frame's homography from its root (x_i ~ g[i] x_root, scaled to det 1:
 * its sign that of K R K^-1 however far the frame turned) */
    int ncomp;
    int comp[GRAPH_MAX_FRAMES];
    int csize[GRAPH_MAX_FRAMES];
    int root[GRAPH_MAX_FRAMES];
    int parent[GRAPH_MAX_FRAMES], pedge[GRAPH_MAX_FRAMES];
    ptcal_real g[GRAPH_MAX_FRAMES][9];
} frame_graph;

/* Add the candidate pair (a, b) unless it is there (then its sources
 * grow): its index, or -1 when a == b or out of range. */
int graph_candidate(frame_graph *g, int a, int b, unsigned from);

/* The index of the pair (a, b) in either order, or -1. */
int graph_find(const frame_graph *g, int a, int b);

/* Components of the used edges (union-find) and a spanning tree of each
 * (breadth first, the strongest edges first, from ref for ref's component
 * and from the best-connected frame otherwise).  Frames in no used edge
 * are components of their own. */
void graph_build(frame_graph *g, int ref);

/* A thumbnail: the frame averaged down to at most THUMB_MAX x THUMB_MAX,
 * zero mean and unit variance. */
#define THUMB_MAX 32
typedef struct thumb {
    int w, h, step; /* step: frame pixels a thumbnail pixel */
    float v[THUMB_MAX * THUMB_MAX];
} thumb;
void thumb_make(const ptcal_image *im, thumb *t);

/* The similarity of two thumbnails: the best normalised cross-correlation
 * over integer shifts that keep at least a quarter of the frame
 * overlapping (a pan or tilt between frames is nearly a shift).  *dx,
 * *dy receive that shift, in thumbnail pixels to a fraction: a's (x, y)
 * shows what b's (x - dx, y - dy) does. */
double thumb_score(const thumb *a, const thumb *b, double *dx, double *dy);

/* The fraction of frame a (w x h) that H (x_b ~ H x_a, its scale and sign
 * those of K R K^-1) maps inside frame b, in front of the camera. */
double graph_overlap(const ptcal_real h[9], int w, int h_);

/* The rotation K^-1 H K scaled to det 1 and made orthonormal: 0, or -1
 * when H or K is singular.  err: || Q^T Q - I ||_F before the projection
 * (may be NULL). */
int graph_rotation(const ptcal_real K[9], const ptcal_real H[9], ptcal_real R[9], ptcal_real *err);

/* Angle (radians) and unit axis of a rotation. */
void graph_axis_angle(const ptcal_real R[9], ptcal_real axis[3], ptcal_real *angle);

/* The spread of rotation axes (unit, n of them, w their angles in
 * radians), robust to a wrong pair: the angle from the dominant axis that
 * max(2, n / 10) of the rotations of at least GRAPH_AXIS_MIN_ANGLE exceed,
 * 0 for one axis (and for fewer than two such rotations).  Radians. */
#define GRAPH_AXIS_MIN_ANGLE 0.05
double graph_axis_spread(const ptcal_real (*axes)[3], const double *w, int n);

#endif
