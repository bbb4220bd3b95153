/*
 * masks.c — the silhouette of a mask as sampled contour points with their
 * image tangents (io/image.h, vsiimg_contours), for `vsi import colmap
 * --masks` (io/colmap.c; docs/photographs.md, "Masks and contours").
 *
 * The mask, blurred by a small Gaussian (a binary mask's staircase would
 * otherwise tilt the tangents by degrees), is sampled at the pixel centres;
 * its 0.5 iso-contour is traced cell by cell (marching squares, linear
 * interpolation on the cell edges, saddles resolved by the cell's mean) into
 * polylines, which are sampled every `step` pixels of arc length. The
 * tangent there is the principal direction of the polyline over +-8 pixels
 * of arc (on a circle, exactly the tangent at the middle; the residual
 * wiggles of a binary mask averaged), oriented by the mask's gradient so
 * that (tv, -tu) points out of the object.
 */
#include "io/image.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct pts {
    double *xy; /* u, v pairs */
    size_t n, cap;
} pts;

static int pts_push(pts *p, double u, double v) {
    if (p->n == p->cap) {
        size_t nc = p->cap ? p->cap * 2 : 256;
        double *nx = realloc(p->xy, nc * 2 * sizeof *nx);
        if (!nx) return 0;
        p->xy = nx;
        p->cap = nc;
    }
    p->xy[2 * p->n] = u;
    p->xy[2 * p->n + 1] = v;
    p->n++;
    return 1;
}

/* Separable Gaussian blur with edge clamping; f receives blur(m) - 0.5. */
static int blurred(const vsiimg *m, double sigma, float *f) {
    const int w = m->w, h = m->h;
    const size_t np = (size_t)w * h;
    if (!(sigma > 0)) {
        for (size_t i = 0; i < np; i++) f[i] = m->v[i] - 0.5f;
        return 1;
    }
    int r = (int)ceil(3 * sigma);
    double *k = malloc((size_t)(2 * r + 1) * sizeof *k);
    float *tmp = malloc(np * sizeof *tmp);
    if (!k || !tmp) {
        free(k);
        free(tmp);
        return 0;
    }
    double ks = 0;
    for (int i = -r; i <= r; i++) ks += k[i + r] = exp(-0.5 * i * i / (sigma * sigma));
    for (int i = 0; i <= 2 * r; i++) k[i] /= ks;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double s = 0;
            for (int i = -r; i <= r; i++) {
                int xx = x + i < 0 ? 0 : x + i >= w ? w - 1 : x + i;
                s += k[i + r] * m->v[(size_t)y * w + xx];
            }
            tmp[(size_t)y * w + x] = (float)s;
        }
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            double s = 0;
            for (int i = -r; i <= r; i++) {
                int yy = y + i < 0 ? 0 : y + i >= h ? h - 1 : y + i;
                s += k[i + r] * tmp[(size_t)yy * w + x];
            }
            f[(size_t)y * w + x] = (float)(s - 0.5);
        }
    free(k);
    free(tmp);
    return 1;
}

/* Edges of the grid of pixel centres: horizontal H(i, j) joins nodes (i, j)
 * and (i+1, j); vertical V(i, j) joins (i, j) and (i, j+1). One id space:
 * H first ((w-1) h of them), then V. */
typedef struct grid {
    int w, h;
    const float *f;
    size_t nh;
} grid;

static int inside(const grid *g, int i, int j) { return g->f[(size_t)j * g->w + i] > 0; }

static size_t edge_h(const grid *g, int i, int j) { return (size_t)j * (g->w - 1) + i; }
static size_t edge_v(const grid *g, int i, int j) { return g->nh + (size_t)j * g->w + i; }

static int crossed(const grid *g, size_t e) {
    if (e < g->nh) {
        int i = (int)(e % (g->w - 1)), j = (int)(e / (g->w - 1));
        return inside(g, i, j) != inside(g, i + 1, j);
    }
    e -= g->nh;
    int i = (int)(e % g->w), j = (int)(e / g->w);
    return inside(g, i, j) != inside(g, i, j + 1);
}

/* The crossing point on edge e (COLMAP pixels: node (i, j) at (i+.5, j+.5)). */
static void edge_point(const grid *g, size_t e, double *u, double *v) {
    int i, j, di = 0, dj = 0;
    if (e < g->nh)
        i = (int)(e % (g->w - 1)), j = (int)(e / (g->w - 1)), di = 1;
    else
        e -= g->nh, i = (int)(e % g->w), j = (int)(e / g->w), dj = 1;
    double f0 = g->f[(size_t)j * g->w + i], f1 = g->f[(size_t)(j + dj) * g->w + i + di];
    double t = f0 / (f0 - f1);
    *u = i + 0.5 + t * di;
    *v = j + 0.5 + t * dj;
}

/* The edge the contour leaves cell (ci, cj) by when it enters by edge e;
 * (size_t)-1 if the cell is outside the grid. */
static size_t cell_exit(const grid *g, int ci, int cj, size_t e) {
    if (ci < 0 || cj < 0 || ci >= g->w - 1 || cj >= g->h - 1) return (size_t)-1;
    size_t top = edge_h(g, ci, cj), bottom = edge_h(g, ci, cj + 1), left = edge_v(g, ci, cj),
           right = edge_v(g, ci + 1, cj);
    int a = inside(g, ci, cj), b = inside(g, ci + 1, cj), c = inside(g, ci + 1, cj + 1),
        d = inside(g, ci, cj + 1);
    size_t cand[4] = {top, right, bottom, left};
    int cr[4] = {a != b, b != c, c != d, d != a};
    int ncross = cr[0] + cr[1] + cr[2] + cr[3];
    if (ncross == 4) {
        double mean =
            (g->f[(size_t)cj * g->w + ci] + g->f[(size_t)cj * g->w + ci + 1] +
             g->f[(size_t)(cj + 1) * g->w + ci + 1] + g->f[(size_t)(cj + 1) * g->w + ci]) /
            4;
        int ac_joined = a == (mean > 0);
        /* ac joined: the contour cuts off corners b (top-right) and d (bottom-left) */
        if (ac_joined) {
            if (e == top) return right;
            if (e == right) return top;
            if (e == bottom) return left;
            return bottom;
        }
        if (e == left) return top;
        if (e == top) return left;
        if (e == right) return bottom;
        return right;
    }
    for (int k = 0; k < 4; k++)
        if (cr[k] && cand[k] != e) return cand[k];
    return (size_t)-1;
}

/* The two cells beside edge e: (ci, cj) pairs. */
static void edge_cells(const grid *g, size_t e, int c[4]) {
    if (e < g->nh) {
        int i = (int)(e % (g->w - 1)), j = (int)(e / (g->w - 1));
        c[0] = i, c[1] = j - 1, c[2] = i, c[3] = j;
    } else {
        e -= g->nh;
        int i = (int)(e % g->w), j = (int)(e / g->w);
        c[0] = i - 1, c[1] = j, c[2] = i, c[3] = j;
    }
}

/* The cell on the other side of edge e from cell (ci, cj). */
static void next_cell(const grid *g, size_t e, int *ci, int *cj) {
    int c[4];
    edge_cells(g, e, c);
    if (c[0] == *ci && c[1] == *cj)
        *ci = c[2], *cj = c[3];
    else
        *ci = c[0], *cj = c[1];
}

/* Follows the contour from edge e into cell (ci, cj), appending the points
 * of the edges crossed after e; 1 if it came back to e (a loop). */
static int follow(const grid *g, unsigned char *seen, size_t e0, int ci, int cj, pts *p, int *oom) {
    size_t e = e0;
    for (;;) {
        size_t x = cell_exit(g, ci, cj, e);
        if (x == (size_t)-1) return 0;
        if (x == e0) return 1;
        if (seen[x]) return 0;
        seen[x] = 1;
        double u, v;
        edge_point(g, x, &u, &v);
        if (!pts_push(p, u, v)) {
            *oom = 1;
            return 0;
        }
        next_cell(g, x, &ci, &cj);
        e = x;
    }
}

/* The point at arc length s of the polyline (cumulative lengths cum). */
static void at_length(const pts *p, const double *cum, int closed, double s, double *u, double *v) {
    const double L = cum[p->n - 1 + (closed ? 1 : 0)];
    if (closed) {
        s = fmod(s, L);
        if (s < 0) s += L;
    } else {
        s = s < 0 ? 0 : s > L ? L : s;
    }
    size_t lo = 0, hi = p->n - 1 + (closed ? 1 : 0);
    while (hi - lo > 1) {
        size_t mid = (lo + hi) / 2;
        if (cum[mid] <= s)
            lo = mid;
        else
            hi = mid;
    }
    size_t a = lo, b = hi % p->n;
    double seg = cum[hi] - cum[lo], t = seg > 0 ? (s - cum[lo]) / seg : 0;
    *u = p->xy[2 * a] + t * (p->xy[2 * b] - p->xy[2 * a]);
    *v = p->xy[2 * a + 1] + t * (p->xy[2 * b + 1] - p->xy[2 * a + 1]);
}

/* The mask's gradient at (u, v), bilinear over the central differences of
 * the four nodes around it. */
static void gradient(const grid *g, double u, double v, double *gx, double *gy) {
    double x = u - 0.5, y = v - 0.5;
    int i0 = (int)floor(x), j0 = (int)floor(y);
    double fx = x - i0, fy = y - j0;
    *gx = *gy = 0;
    for (int dj = 0; dj <= 1; dj++)
        for (int di = 0; di <= 1; di++) {
            int i = i0 + di, j = j0 + dj;
            i = i < 0 ? 0 : i >= g->w ? g->w - 1 : i;
            j = j < 0 ? 0 : j >= g->h ? g->h - 1 : j;
            int il = i > 0 ? i - 1 : i, ir = i < g->w - 1 ? i + 1 : i;
            int ju = j > 0 ? j - 1 : j, jd = j < g->h - 1 ? j + 1 : j;
            double wgt = (di ? fx : 1 - fx) * (dj ? fy : 1 - fy);
            *gx += wgt * (g->f[(size_t)j * g->w + ir] - g->f[(size_t)j * g->w + il]) / (ir - il);
            *gy += wgt * (g->f[(size_t)jd * g->w + i] - g->f[(size_t)ju * g->w + i]) / (jd - ju);
        }
}

/* The tangent's window: +-HALF_WINDOW pixels of arc, NQ samples each side. */
enum { HALF_WINDOW = 8, NQ = 16 };
static int sample(const grid *g, const pts *p, int closed, double step, double border,
                  vsiimg_contour_point **out, size_t *n, size_t *cap) {
    if (p->n < 2) return 1;
    size_t nseg = p->n - 1 + (closed ? 1 : 0);
    double *cum = malloc((nseg + 1) * sizeof *cum);
    if (!cum) return 0;
    cum[0] = 0;
    for (size_t k = 0; k < nseg; k++) {
        size_t a = k, b = (k + 1) % p->n;
        cum[k + 1] =
            cum[k] + hypot(p->xy[2 * b] - p->xy[2 * a], p->xy[2 * b + 1] - p->xy[2 * a + 1]);
    }
    const double L = cum[nseg];
    const size_t m = (size_t)floor(L / step);
    int ok = 1;
    for (size_t k = 0; L >= 3 * step && k < m && ok; k++) {
        const double s = (k + 0.5) * L / m, hw = HALF_WINDOW;
        double u, v, ua, va;
        at_length(p, cum, closed, s, &u, &v);
        if (u < border || v < border || u > g->w - border || v > g->h - border) continue;
        if (!closed && (s < hw || s > L - hw)) continue;
        /* the principal direction of the polyline over [s - hw, s + hw]: the
         * chord's direction on a circle, the wiggles of a binary mask averaged */
        double su = 0, sv = 0, suu = 0, suv = 0, svv = 0, sw = 0;
        for (int q = 0; q <= 2 * NQ; q++) {
            at_length(p, cum, closed, s + hw * (q - NQ) / NQ, &ua, &va);
            su += ua, sv += va, suu += ua * ua, suv += ua * va, svv += va * va, sw += 1;
        }
        su /= sw, sv /= sw;
        double cuu = suu / sw - su * su, cuv = suv / sw - su * sv, cvv = svv / sw - sv * sv;
        double ang = 0.5 * atan2(2 * cuv, cuu - cvv);
        double tu = cos(ang), tv = sin(ang);
        double gx, gy;
        gradient(g, u, v, &gx, &gy);
        /* outward is -grad: (tv, -tu) . (-grad) must be positive */
        if (-(tv * gx - tu * gy) < 0) tu = -tu, tv = -tv;
        if (*n == *cap) {
            size_t nc = *cap ? *cap * 2 : 64;
            vsiimg_contour_point *no = realloc(*out, nc * sizeof *no);
            if (!no) {
                ok = 0;
                break;
            }
            *out = no;
            *cap = nc;
        }
        vsiimg_contour_point c = {u, v, tu, tv};
        (*out)[(*n)++] = c;
    }
    free(cum);
    return ok;
}

int vsiimg_contours(const vsiimg *m, double blur, double step, double border,
                    vsiimg_contour_point **out, size_t *n) {
    *out = NULL;
    *n = 0;
    if (m->w < 2 || m->h < 2 || !(step > 0)) return 0;
    const size_t np = (size_t)m->w * m->h;
    float *f = malloc(np * sizeof *f);
    grid g = {m->w, m->h, f, (size_t)(m->w - 1) * m->h};
    const size_t ne = g.nh + (size_t)m->w * (m->h - 1);
    unsigned char *seen = calloc(ne, 1);
    if (!f || !seen || !blurred(m, blur, f)) {
        free(f);
        free(seen);
        return -2;
    }
    size_t cap = 0;
    pts p = {NULL, 0, 0}, back = {NULL, 0, 0};
    int oom = 0;
    for (size_t e = 0; e < ne && !oom; e++) {
        if (seen[e] || !crossed(&g, e)) continue;
        seen[e] = 1;
        int c[4];
        edge_cells(&g, e, c);
        p.n = back.n = 0;
        double u, v;
        edge_point(&g, e, &u, &v);
        if (!pts_push(&p, u, v)) {
            oom = 1;
            break;
        }
        int closed = follow(&g, seen, e, c[2], c[3], &p, &oom);
        if (!closed && !oom) {
            /* an open chain (it meets the frame): the other way from e, prepended */
            follow(&g, seen, e, c[0], c[1], &back, &oom);
            if (!oom && back.n) {
                pts all = {NULL, 0, 0};
                for (size_t k = back.n; k-- > 0 && !oom;)
                    if (!pts_push(&all, back.xy[2 * k], back.xy[2 * k + 1])) oom = 1;
                for (size_t k = 0; k < p.n && !oom; k++)
                    if (!pts_push(&all, p.xy[2 * k], p.xy[2 * k + 1])) oom = 1;
                free(p.xy);
                p = all;
            }
        }
        if (!oom && !sample(&g, &p, closed, step, border, out, n, &cap)) oom = 1;
    }
    free(p.xy);
    free(back.xy);
    free(f);
    free(seen);
    if (oom) {
        free(*out);
        *out = NULL;
        *n = 0;
        return -2;
    }
    return 0;
}
