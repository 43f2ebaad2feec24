/* SPDX-License-Identifier: MIT */
/*
 * The one JSON writer of the CLI (host code).  Every command prints its
 * result through it, so that every byte of output is valid JSON (RFC 8259):
 *  - strings are escaped: quote, backslash and control bytes, and a byte
 *    that is not part of valid UTF-8 becomes U+FFFD (a file name is any
 *    byte string; JSON text must be UTF-8);
 *  - a number that is not finite is written as null (documented in the
 *    README), never as nan or inf;
 *  - commas and nesting are the writer's, not the caller's.
 * Layout: a "block" container puts each member on its own line, an
 * "inline" one keeps them on one line (so do all containers inside it).
 * Write errors are left in the stream's error flag: the caller's exit
 * status checks stdout once at the end.
 */
#ifndef PTCAL_HOST_JSON_H
#define PTCAL_HOST_JSON_H

#include <stdio.h>

#define JSON_MAX_DEPTH 8

typedef struct json_out {
    FILE *f;
    int depth;
    int skip;                              /* containers opened past JSON_MAX_DEPTH, left out */
    unsigned char members[JSON_MAX_DEPTH]; /* 0 until the first member */
    unsigned char inl[JSON_MAX_DEPTH];
    char close[JSON_MAX_DEPTH]; /* '}' or ']' */
} json_out;

void json_begin(json_out *j, FILE *f);

/* Containers.  key is the member name inside an object, NULL inside an
 * array or at the top.  Deeper than JSON_MAX_DEPTH is a programming error:
 * that container, its key and everything in it up to its json_end are
 * left out, and the text stays valid. */
void json_object(json_out *j, const char *key);
void json_object_inline(json_out *j, const char *key);
void json_array(json_out *j, const char *key);
void json_array_inline(json_out *j, const char *key);
/* Close the innermost container (at the top: also the final newline). */
void json_end(json_out *j);

/* Values.  json_num writes 10 significant digits, json_num_p prec. */
void json_num(json_out *j, const char *key, double v);
void json_num_p(json_out *j, const char *key, double v, int prec);
void json_int(json_out *j, const char *key, long long v);
void json_bool(json_out *j, const char *key, int v);
void json_null(json_out *j, const char *key);
void json_str(json_out *j, const char *key, const char *s);
/* n numbers as one inline array. */
void json_nums(json_out *j, const char *key, const double *v, int n, int prec);

/* The fields every command reports for a camera, with the same names:
 * fx, fy, skew, cx, cy, K (3x3 rows), distortion (OpenCV's k1 k2 p1 p2 k3;
 * null when dist is NULL: not estimated), width and height (null when 0:
 * not known). */
void json_camera(json_out *j, const double K[9], const double *dist, double width, double height);

/* What a refinement adds: sigma (1-sigma of fx fy skew cx cy k1 k2),
 * rms_px, inliers and iterations.  r is a ptcal_refine_result. */
struct ptcal_refine_result;
void json_refined(json_out *j, const struct ptcal_refine_result *r);
/* The linear (closed-form) K the refinement started from, as an inline
 * object "linear" (method NULL: left out). */
void json_linear(json_out *j, const char *method, double fx, double fy, double skew, double cx, double cy);

/* s as a JSON string, quotes included (the escaping above). */
void json_string(FILE *f, const char *s);

#endif
