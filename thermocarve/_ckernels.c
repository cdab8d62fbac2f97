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
