/* ThermoCarve's compiled kernels, loaded with ctypes (thermocarve/kernels.py).
 *
 * Plain C99 without Python's or numpy's headers, so that one build serves the PyPI
 * Python and Debian's (ParaView's) alike. Every kernel does, operation for operation,
 * what its numpy reference in the Python module does, in IEEE double precision
 * (built with -ffp-contract=off: no fused multiply-adds), so that both give the same
 * bits; the tests compare them.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

static inline double min3(double a, double b, double c)
{
    double m = a < b ? a : b;
    return m < c ? m : c;
}

static inline double max3(double a, double b, double c)
{
    double m = a > b ? a : b;
    return m > c ? m : c;
}

/* max(ceil(x), 0) for a finite x below 2**62 */
static inline int64_t ceil_clamped(double x)
{
    if (!(x > 0))
        return 0;
    const int64_t t = (int64_t)x;
    return t + ((double)t < x);
}

/* filters/rasterise.py: rasterise() and _fill(). depth (height*width) holds +inf and
 * value (or NULL) NaN on entry. pass 0 rasterises the triangles that cover at most
 * max_pixels pixels, pass 1 the others (the numpy version's order, which decides
 * between fragments of equal depth). Returns the number of triangles rasterised. */
int64_t tc_rasterise(const double *u, const double *v, const double *z, const int64_t *tri, int64_t ntri,
                     int64_t width, int64_t height, const double *values, int cull, int64_t max_pixels,
                     double *depth, double *value)
{
    const double eps = -1e-9;
    int64_t drawn = 0;
    /* the depth alone does not depend on the order: one pass */
    for (int pass = 0; pass < (values ? 2 : 1); ++pass) {
        for (int64_t t = 0; t < ntri; ++t) {
            const int64_t i0 = tri[3 * t], i1 = tri[3 * t + 1], i2 = tri[3 * t + 2];
            const double za = z[i0], zb = z[i1], zc = z[i2];
            const double ax = u[i0], bx = u[i1], cx = u[i2];
            const double ay = v[i0], by = v[i1], cy = v[i2];
            if (!(za > 1e-9 && zb > 1e-9 && zc > 1e-9))
                continue;
            if (!(isfinite(ax) && isfinite(bx) && isfinite(cx) && isfinite(ay) && isfinite(by) && isfinite(cy)))
                continue;
            if (cull && !((bx - ax) * (cy - ay) - (by - ay) * (cx - ax) < 0))
                continue;
            /* the pixel box [u0, u1] x [v0, v1]: ceil of the lowest, floor of the highest
             * coordinate, clamped to the image (an empty box where it misses the image) */
            const double ulo = min3(ax, bx, cx), uhi = max3(ax, bx, cx);
            const double vlo = min3(ay, by, cy), vhi = max3(ay, by, cy);
            if (!(ulo < (double)width && vlo < (double)height && uhi >= 0 && vhi >= 0))
                continue;
            const int64_t u0 = ceil_clamped(ulo), v0 = ceil_clamped(vlo);
            const int64_t u1 = uhi >= (double)(width - 1) ? width - 1 : (int64_t)uhi;
            const int64_t v1 = vhi >= (double)(height - 1) ? height - 1 : (int64_t)vhi;
            const int64_t w = u1 - u0 + 1;
            const int64_t count = (w > 0 && v1 >= v0) ? w * (v1 - v0 + 1) : 0;
            if (count == 0 || (values && (count > max_pixels) != (pass == 1)))
                continue;
            ++drawn;
            const double area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
            if (!(fabs(area) > 1e-12))
                continue;
            const double inv = 1.0 / area;
            const double va = values ? values[i0] : 0.0, vb = values ? values[i1] : 0.0, vc = values ? values[i2] : 0.0;
            for (int64_t iy = v0; iy <= v1; ++iy) {
                const double py = (double)iy;
                for (int64_t ix = u0; ix <= u1; ++ix) {
                    const double px = (double)ix;
                    const double l0 = ((bx - px) * (cy - py) - (by - py) * (cx - px)) * inv;
                    const double l1 = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) * inv;
                    const double l2 = 1.0 - l0 - l1;
                    if (!(l0 >= eps && l1 >= eps && l2 >= eps))
                        continue;
                    const double iz = l0 / za + l1 / zb + l2 / zc;
                    const double d = 1.0 / iz;
                    const int64_t pix = iy * width + ix;
                    const double cur = depth[pix];
                    if (!values) {
                        /* np.minimum.at: a NaN, once there, stays */
                        if (!isnan(cur) && !(d >= cur))
                            depth[pix] = d;
                    } else if (d < cur) {
                        depth[pix] = d;
                        value[pix] = d * (l0 * va / za + l1 * vb / zb + l2 * vc / zc);
                    }
                }
            }
        }
    }
    return drawn;
}

/* filters/fusion.py: _depth_edges() before its dilation. zbuf (h*w) depths (+inf where
 * empty); edges (h*w) zeroed on entry, set to 1 on both pixels of each horizontal or
 * vertical pair that is a step: one of them empty, or their depths more than
 * jump * min(a, b) / focal apart. */
void tc_depth_steps(const double *zbuf, int64_t h, int64_t w, double focal, double jump, uint8_t *edges)
{
    for (int64_t y = 0; y < h; ++y) {
        for (int64_t x = 0; x < w; ++x) {
            const int64_t p = y * w + x;
            const double a = zbuf[p];
            const int fa = isfinite(a);
            if (x + 1 < w) {
                const double b = zbuf[p + 1];
                const int fb = isfinite(b);
                const double m = a < b ? a : b;
                if (fa != fb || (fa && fb && fabs(a - b) > jump * m / focal))
                    edges[p] = edges[p + 1] = 1;
            }
            if (y + 1 < h) {
                const double b = zbuf[p + w];
                const int fb = isfinite(b);
                const double m = a < b ? a : b;
                if (fa != fb || (fa && fb && fabs(a - b) > jump * m / focal))
                    edges[p] = edges[p + w] = 1;
            }
        }
    }
}

/* filters/fusion.py: _view_samples() after the depth buffer. Per vertex i (in order):
 * the cosine -n.d/|d| (d from the camera centre to the vertex; its absolute value for a
 * two-sided shell), then the tests: in front, inside the image by border_margin, cosine at
 * least min_cosine, within the depth tolerance of the depth buffer at its pixel (tol > 0:
 * that tolerance; else 2 edge + 1.5 z / focal / max(cosine, 0.1)), not on a depth step
 * (edges, or NULL), at least sil_margin inside the silhouette (dist, float32, or NULL).
 * Writes the vertices that pass and their cosines; returns how many. */
int64_t tc_visible(int64_t n, const double *points, const double *normals, const double *centre, const double *u, const double *v,
                   const double *z, int64_t width, int64_t height, double border_margin, double min_cosine, int two_sided, double focal,
                   double edge, double tol, const double *zbuf, const uint8_t *edges, const float *dist, double sil_margin,
                   int64_t *out_idx, double *out_w)
{
    const double umax = (double)(width - 1) - border_margin, vmax = (double)(height - 1) - border_margin;
    const float sil = (float)sil_margin;
    int64_t k = 0;
    for (int64_t i = 0; i < n; ++i) {
        const double zi = z[i], ui = u[i], vi = v[i];
        if (!(zi > 0 && isfinite(ui) && ui >= border_margin && ui <= umax && vi >= border_margin && vi <= vmax))
            continue;
        const double d0 = points[3 * i] - centre[0], d1 = points[3 * i + 1] - centre[1], d2 = points[3 * i + 2] - centre[2];
        const double dot = normals[3 * i] * d0 + normals[3 * i + 1] * d1 + normals[3 * i + 2] * d2;
        const double dd = d0 * d0 + d1 * d1 + d2 * d2;
        double c = -dot / sqrt(dd);
        if (two_sided)
            c = fabs(c);
        if (!(c >= min_cosine))
            continue;
        int64_t iu = (int64_t)floor(ui + 0.5), iv = (int64_t)floor(vi + 0.5);
        iu = iu < 0 ? 0 : (iu > width - 1 ? width - 1 : iu);
        iv = iv < 0 ? 0 : (iv > height - 1 ? height - 1 : iv);
        const int64_t pix = iv * width + iu;
        const double t = tol > 0 ? tol : 2.0 * edge + 1.5 * (zi / focal) / (c > 0.1 ? c : 0.1);
        if (!(zi <= zbuf[pix] + t))
            continue;
        if (edges && edges[pix])
            continue;
        if (dist && !(dist[pix] > sil))
            continue;
        out_idx[k] = i;
        out_w[k] = c;
        ++k;
    }
    return k;
}

/* filters/fusion.py: _bilinear() of one channel (height*width doubles) at the k points. */
void tc_bilinear(const double *image, int64_t height, int64_t width, const double *u, const double *v, int64_t k, double *out)
{
    for (int64_t i = 0; i < k; ++i) {
        int64_t x0 = (int64_t)floor(u[i]), y0 = (int64_t)floor(v[i]);
        x0 = x0 < 0 ? 0 : (x0 > width - 2 ? width - 2 : x0);
        y0 = y0 < 0 ? 0 : (y0 > height - 2 ? height - 2 : y0);
        double fx = u[i] - (double)x0, fy = v[i] - (double)y0;
        fx = fx < 0.0 ? 0.0 : (fx > 1.0 ? 1.0 : fx);
        fy = fy < 0.0 ? 0.0 : (fy > 1.0 ? 1.0 : fy);
        const double *row = image + y0 * width + x0;
        const double top = row[0] * (1.0 - fx) + row[1] * fx;
        const double bottom = row[width] * (1.0 - fx) + row[width + 1] * fx;
        out[i] = top * (1.0 - fy) + bottom * fy;
    }
}

/* filters/carving.py: _View.classify_boxes() of one cube (centre, half side) for an
 * undistorted camera: the bounding box of its eight projected corners (P = [M | p4]) widened by
 * 1e-6 px, rounded to pixels; 1 (outside: no silhouette pixel in the box), 2 (inside:
 * only silhouette pixels) or 0 (ambiguous, or not wholly in front of the camera), by the
 * summed-area table sat of the mask's bounding box of silhouette pixels (box: u0, v0, w, h;
 * the table (h+1) x (w+1)). keep_outside: the box's pixels beyond the image count as
 * silhouette. off: the corners' offsets, from corner_offsets(). */
static void corner_offsets(double half, const double *M, double off[8][3])
{
    for (int k = 0; k < 8; ++k) {
        const double sx = (k & 4) ? 1.0 : -1.0, sy = (k & 2) ? 1.0 : -1.0, sz = (k & 1) ? 1.0 : -1.0;
        for (int a = 0; a < 3; ++a)
            off[k][a] = half * sx * M[3 * a] + half * sy * M[3 * a + 1] + half * sz * M[3 * a + 2];
    }
}

static inline int8_t classify_box(const double *centre, const double off[8][3], const double *M, const double *p4, int64_t width,
                                  int64_t height, const int32_t *sat, const int64_t *box, int keep_outside)
{
    const double x = centre[0], y = centre[1], zc = centre[2];
    double hc[3];
    for (int a = 0; a < 3; ++a)
        hc[a] = M[3 * a] * x + M[3 * a + 1] * y + M[3 * a + 2] * zc + p4[a];
    double umin = INFINITY, umax = -INFINITY, vmin = INFINITY, vmax = -INFINITY, zmin = INFINITY;
    for (int k = 0; k < 8; ++k) {
        const double h0 = hc[0] + off[k][0], h1 = hc[1] + off[k][1], h2 = hc[2] + off[k][2];
        const double r = 1.0 / (h2 > 1e-12 ? h2 : 1.0); /* (one division a corner: the box has a 1e-6 px margin) */
        const double uu = h0 * r, vv = h1 * r;
        umin = uu < umin ? uu : umin;
        umax = uu > umax ? uu : umax;
        vmin = vv < vmin ? vv : vmin;
        vmax = vv > vmax ? vv : vmax;
        zmin = h2 < zmin ? h2 : zmin;
    }
    if (!(zmin > 1e-9))
        return 0;
    const double lim = 1e7, eps = 1e-6;
    umin -= eps;
    umax += eps;
    vmin -= eps;
    vmax += eps;
    umin = umin < -lim ? -lim : (umin > lim ? lim : umin);
    umax = umax < -lim ? -lim : (umax > lim ? lim : umax);
    vmin = vmin < -lim ? -lim : (vmin > lim ? lim : vmin);
    vmax = vmax < -lim ? -lim : (vmax > lim ? lim : vmax);
    const int64_t iu0 = (int64_t)floor(umin + 0.5), iu1 = (int64_t)floor(umax + 0.5);
    const int64_t iv0 = (int64_t)floor(vmin + 0.5), iv1 = (int64_t)floor(vmax + 0.5);
    const int64_t total = (iu1 - iu0 + 1) * (iv1 - iv0 + 1);
    const int visible = iu1 >= 0 && iu0 <= width - 1 && iv1 >= 0 && iv0 <= height - 1;
    int64_t s = 0;
    if (visible) {
        const int64_t cu0 = iu0 < 0 ? 0 : iu0, cu1 = iu1 > width - 1 ? width - 1 : iu1;
        const int64_t cv0 = iv0 < 0 ? 0 : iv0, cv1 = iv1 > height - 1 ? height - 1 : iv1;
        /* the image box within the silhouette's box: outside it there is no silhouette pixel */
        int64_t x0 = cu0 - box[0], x1 = cu1 - box[0], y0 = cv0 - box[1], y1 = cv1 - box[1];
        x0 = x0 < 0 ? 0 : x0;
        y0 = y0 < 0 ? 0 : y0;
        x1 = x1 > box[2] - 1 ? box[2] - 1 : x1;
        y1 = y1 > box[3] - 1 ? box[3] - 1 : y1;
        if (x0 <= x1 && y0 <= y1) {
            const int64_t sw = box[2] + 1;
            s = (int64_t)sat[(y1 + 1) * sw + x1 + 1] - sat[y0 * sw + x1 + 1] - sat[(y1 + 1) * sw + x0] + sat[y0 * sw + x0];
        }
        if (keep_outside)
            s += total - (cu1 - cu0 + 1) * (cv1 - cv0 + 1);
    } else if (keep_outside) {
        s = total;
    }
    return s == 0 ? 1 : (s == total ? 2 : 0);
}

/* filters/carving.py: _View.centre_outside() of one point for an undistorted camera: 1 where
 * the pixel of its projection is outside the silhouette (mask, height x width bytes), and
 * where it falls beyond the image (or behind the camera) unless keep_outside. */
static inline int centre_outside(const double *centre, const double *M, const double *p4, int64_t width, int64_t height, const uint8_t *mask,
                                 int keep_outside)
{
    const double x = centre[0], y = centre[1], zc = centre[2];
    const double h0 = M[0] * x + M[1] * y + M[2] * zc + p4[0];
    const double h1 = M[3] * x + M[4] * y + M[5] * zc + p4[1];
    const double h2 = M[6] * x + M[7] * y + M[8] * zc + p4[2];
    const double safe = h2 > 1e-12 ? h2 : 1.0;
    double uu = h0 / safe, vv = h1 / safe;
    uu = uu < -1e7 ? -1e7 : (uu > 1e7 ? 1e7 : uu);
    vv = vv < -1e7 ? -1e7 : (vv > 1e7 ? 1e7 : vv);
    const int64_t iu = (int64_t)floor(uu + 0.5), iv = (int64_t)floor(vv + 0.5);
    if (h2 > 1e-9 && iu >= 0 && iu < width && iv >= 0 && iv < height)
        return !mask[iv * width + iu];
    return !keep_outside;
}

/* filters/carving.py: _classify_cubes() (leaf 0) and _classify_leaves() (leaf 1) with every
 * view undistorted. Views: P (V x 12, row-major 3x4), sizes, summed-area tables and their
 * boxes (V x 4), masks,
 * keep_outside. pending (V x n) and outs (n) are updated; alive (n, in: inside the bounds)
 * ends 1 for the cubes no k_out views call outside. Above the leaves a view that decides
 * a cube (inside or outside) is no longer pending for it; at the leaves the centre's
 * pixel decides (conservative: only a whole box outside). Returns -1 when out of memory. */
int tc_carve_cubes(int64_t n, const double *centres, double half, int64_t nviews, const double *P, const int64_t *widths, const int64_t *heights,
                    const int32_t *const *sats, const int64_t *boxes, const uint8_t *const *masks, const uint8_t *keep, int leaf, int conservative,
                    uint8_t *pending, int16_t *outs, int64_t k_out, uint8_t *alive)
{
    double(*M)[9] = malloc(sizeof(double[9]) * (size_t)nviews);
    double(*p4)[3] = malloc(sizeof(double[3]) * (size_t)nviews);
    double(*off)[8][3] = malloc(sizeof(double[8][3]) * (size_t)nviews);
    if (!M || !p4 || !off) {
        free(M);
        free(p4);
        free(off);
        return -1;
    }
    for (int64_t vi = 0; vi < nviews; ++vi) {
        for (int a = 0; a < 3; ++a) {
            for (int b = 0; b < 3; ++b)
                M[vi][3 * a + b] = P[12 * vi + 4 * a + b];
            p4[vi][a] = P[12 * vi + 4 * a + 3];
        }
        corner_offsets(half, M[vi], off[vi]);
    }
    /* view by view (one view's table stays in the cache); each cube's decisions depend on
     * its own earlier views only */
    for (int64_t vi = 0; vi < nviews; ++vi) {
        uint8_t *pend = pending + vi * n;
        for (int64_t i = 0; i < n; ++i) {
            if (!alive[i] || !pend[i])
                continue;
            const double *c = centres + 3 * i;
            int out;
            if (leaf && !conservative) {
                out = centre_outside(c, M[vi], p4[vi], widths[vi], heights[vi], masks[vi], keep[vi]);
            } else {
                const int8_t cls = classify_box(c, off[vi], M[vi], p4[vi], widths[vi], heights[vi], sats[vi], boxes + 4 * vi, keep[vi]);
                if (!leaf && cls != 0)
                    pend[i] = 0;
                out = cls == 1;
            }
            if (out && ++outs[i] >= k_out)
                alive[i] = 0;
        }
    }
    free(M);
    free(p4);
    free(off);
    return 0;
}

/* filters/carving.py: _dense_occupancy() of one level's cubes. occ (nx*ny*nz bytes,
 * C order, the crop starting at the finest grid's voxel off) gets 1 in the scale^3
 * voxels of each cube ijk (n*3 int32, cube ijk covering voxels ijk*scale ..
 * ijk*scale + scale - 1), clipped to the crop. */
void tc_fill_cubes(int64_t n, const int32_t *ijk, int64_t scale, const int64_t *off, const int64_t *shape, uint8_t *occ)
{
    for (int64_t c = 0; c < n; ++c) {
        int64_t lo[3], hi[3];
        int empty = 0;
        for (int a = 0; a < 3; ++a) {
            lo[a] = (int64_t)ijk[3 * c + a] * scale - off[a];
            hi[a] = lo[a] + scale;
            lo[a] = lo[a] < 0 ? 0 : lo[a];
            hi[a] = hi[a] > shape[a] ? shape[a] : hi[a];
            empty |= hi[a] <= lo[a];
        }
        if (empty)
            continue;
        for (int64_t i = lo[0]; i < hi[0]; ++i)
            for (int64_t j = lo[1]; j < hi[1]; ++j) {
                uint8_t *row = occ + (i * shape[1] + j) * shape[2];
                for (int64_t k = lo[2]; k < hi[2]; ++k)
                    row[k] = 1;
            }
    }
}

/* filters/cooling.py: compensate_newton()'s solve(tau) but its trimmed mean. Samples s
 * (n): vertex local[s] (of m), view view[s] (decay g = g_view[view[s]]), weight w[s],
 * excess excess[s]. theta (m) = sum w g excess / sum w g g over each vertex's samples (in
 * sample order, as numpy's bincount adds them; NaN for none); r2[s] = (excess - theta
 * g)^2. num and den (m) are scratch. */
void tc_newton_residuals(int64_t n, int64_t m, const int64_t *local, const int64_t *view, const double *g_view, const double *w,
                         const double *excess, double *num, double *den, double *theta, double *r2)
{
    for (int64_t j = 0; j < m; ++j)
        num[j] = den[j] = 0.0;
    for (int64_t s = 0; s < n; ++s) {
        const double g = g_view[view[s]];
        const double wg = w[s] * g;
        num[local[s]] += wg * excess[s];
        den[local[s]] += wg * g;
    }
    for (int64_t j = 0; j < m; ++j)
        theta[j] = den[j] > 0 ? num[j] / den[j] : NAN;
    for (int64_t s = 0; s < n; ++s) {
        const double r = excess[s] - theta[local[s]] * g_view[view[s]];
        r2[s] = r * r;
    }
}

/* thermocarve/camera.py: Camera.project() of an undistorted camera after the rotation:
 * camera-frame points xc (n*3) to pixels u, v (NaN behind the camera) and depths z.
 * k: K[0,0], K[0,1], K[0,2], K[1,1], K[1,2]. */
void tc_pinhole(int64_t n, const double *xc, const double *k, double *u, double *v, double *z)
{
    for (int64_t i = 0; i < n; ++i) {
        const double zi = xc[3 * i + 2];
        const double x = zi > 0 ? xc[3 * i] / zi : NAN, y = zi > 0 ? xc[3 * i + 1] / zi : NAN;
        u[i] = k[0] * x + k[1] * y + k[2];
        v[i] = k[3] * y + k[4];
        z[i] = zi;
    }
}
