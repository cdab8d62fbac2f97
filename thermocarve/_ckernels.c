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
#include <string.h>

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

/* floor(x) of a finite x below 2**62 in magnitude, as an integer (without a call of
 * libm's floor, which the baseline x86-64 target cannot inline) */
static inline int64_t floor_i64(double x)
{
    const int64_t t = (int64_t)x;
    return t - ((double)t > x);
}

static inline double fmin2(double a, double b)
{
    return a < b ? a : b;
}

static inline double fmax2(double a, double b)
{
    return a > b ? a : b;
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
 * between fragments of equal depth). Vertex i's u, v and z are u[i * stride] ... (stride 1:
 * three arrays; 3: one array of (u, v, z) rows). Returns the number of triangles rasterised. */
int64_t tc_rasterise(const double *u, const double *v, const double *z, int64_t stride, const int64_t *tri, int64_t ntri,
                     int64_t width, int64_t height, const double *values, int cull, int64_t max_pixels,
                     double *depth, double *value)
{
    const double eps = -1e-9;
    int64_t drawn = 0;
    /* the depth alone does not depend on the order: one pass */
    for (int pass = 0; pass < (values ? 2 : 1); ++pass) {
        for (int64_t t = 0; t < ntri; ++t) {
            const int64_t i0 = tri[3 * t], i1 = tri[3 * t + 1], i2 = tri[3 * t + 2];
            const int64_t s0 = i0 * stride, s1 = i1 * stride, s2 = i2 * stride;
            const double za = z[s0], zb = z[s1], zc = z[s2];
            const double ax = u[s0], bx = u[s1], cx = u[s2];
            const double ay = v[s0], by = v[s1], cy = v[s2];
            if (!(za > 1e-9 && zb > 1e-9 && zc > 1e-9))
                continue;
            /* (the tests in any order: the cheaper and more selective first) */
            if (cull && !((bx - ax) * (cy - ay) - (by - ay) * (cx - ax) < 0))
                continue;
            /* all six finite: each one's product by zero a zero then, else NaN (six calls
             * of isfinite took a tenth of the rasteriser's time) */
            if (!((ax * 0.0 + bx * 0.0) + (cx * 0.0 + ay * 0.0) + (by * 0.0 + cy * 0.0) == 0.0))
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
                   const double *z, int64_t stride, int64_t width, int64_t height, double border_margin, double min_cosine, int two_sided, double focal,
                   double edge, double tol, const double *zbuf, const uint8_t *edges, const float *dist, double sil_margin,
                   int64_t *out_idx, double *out_w)
{
    const double umax = (double)(width - 1) - border_margin, vmax = (double)(height - 1) - border_margin;
    const float sil = (float)sil_margin;
    int64_t k = 0;
    for (int64_t i = 0; i < n; ++i) {
        const double zi = z[i * stride], ui = u[i * stride], vi = v[i * stride];
        if (!(zi > 0 && isfinite(ui) && ui >= border_margin && ui <= umax && vi >= border_margin && vi <= vmax))
            continue;
        const double d0 = points[3 * i] - centre[0], d1 = points[3 * i + 1] - centre[1], d2 = points[3 * i + 2] - centre[2];
        const double dot = normals[3 * i] * d0 + normals[3 * i + 1] * d1 + normals[3 * i + 2] * d2;
        if (!two_sided && dot >= 0)
            continue; /* facing away: the cosine is not positive (min_cosine is) */
        const double dd = d0 * d0 + d1 * d1 + d2 * d2;
        double c = -dot / sqrt(dd);
        if (two_sided)
            c = fabs(c);
        if (!(c >= min_cosine))
            continue;
        int64_t iu = floor_i64(ui + 0.5), iv = floor_i64(vi + 0.5);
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

/* filters/fusion.py: _bilinear() of one channel (height*width of T: double, or float taken
 * as the double each pixel is) at the k points. */
#define BILINEAR(NAME, T)                                                                                                                 \
    void NAME(const T *image, int64_t height, int64_t width, const double *u, const double *v, int64_t k, double *out)                   \
    {                                                                                                                                     \
        for (int64_t i = 0; i < k; ++i) {                                                                                                 \
            int64_t x0 = floor_i64(u[i]), y0 = floor_i64(v[i]);                                                                           \
            x0 = x0 < 0 ? 0 : (x0 > width - 2 ? width - 2 : x0);                                                                          \
            y0 = y0 < 0 ? 0 : (y0 > height - 2 ? height - 2 : y0);                                                                        \
            double fx = u[i] - (double)x0, fy = v[i] - (double)y0;                                                                        \
            fx = fx < 0.0 ? 0.0 : (fx > 1.0 ? 1.0 : fx);                                                                                  \
            fy = fy < 0.0 ? 0.0 : (fy > 1.0 ? 1.0 : fy);                                                                                  \
            const T *row = image + y0 * width + x0;                                                                                       \
            const double top = (double)row[0] * (1.0 - fx) + (double)row[1] * fx;                                                         \
            const double bottom = (double)row[width] * (1.0 - fx) + (double)row[width + 1] * fx;                                          \
            out[i] = top * (1.0 - fy) + bottom * fy;                                                                                      \
        }                                                                                                                                 \
    }

BILINEAR(tc_bilinear, double)
BILINEAR(tc_bilinear_f32, float)

/* filters/fusion.py: fuse_temperatures()'s sums of one view's k samples (vertex idx[s],
 * weight w[s], temperature temp[s]; the view's time): wsum += w, wt += w T, wt2 += w T T,
 * wtime += w time, count += 1 at each sample's vertex (numpy's a[idx] += b of distinct
 * indices). */
void tc_accumulate(int64_t k, const int64_t *idx, const double *w, const double *temp, double time, double *wsum, double *wt, double *wt2,
                   double *wtime, int32_t *count)
{
    for (int64_t s = 0; s < k; ++s) {
        const int64_t i = idx[s];
        const double ws = w[s], wT = ws * temp[s];
        wsum[i] += ws;
        wt[i] += wT;
        wt2[i] += wT * temp[s];
        wtime[i] += ws * time;
        count[i] += 1;
    }
}

/* the offsets (world to homogeneous image) of a cube's eight corners from its centre: half
 * side half, P = [M | p4] */
static void corner_offsets(double half, const double *M, double off[8][3])
{
    for (int k = 0; k < 8; ++k) {
        const double sx = (k & 4) ? 1.0 : -1.0, sy = (k & 2) ? 1.0 : -1.0, sz = (k & 1) ? 1.0 : -1.0;
        for (int a = 0; a < 3; ++a)
            off[k][a] = half * sx * M[3 * a] + half * sy * M[3 * a + 1] + half * sz * M[3 * a + 2];
    }
}

/* the tail of classify_box(): the class of the image box of corner extents umin..umax,
 * vmin..vmax (pixels) with the nearest corner's depth zmin */
static inline int8_t classify_extent(double umin, double umax, double vmin, double vmax, double zmin, int64_t width, int64_t height,
                                     const int32_t *sat, const int64_t *box, int keep_outside)
{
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
    const int64_t iu0 = floor_i64(umin + 0.5), iu1 = floor_i64(umax + 0.5);
    const int64_t iv0 = floor_i64(vmin + 0.5), iv1 = floor_i64(vmax + 0.5);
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

/* filters/carving.py: _View.classify_boxes() of one cube (centre, half side) for an
 * undistorted camera: the bounding box of its eight projected corners (P = [M | p4]) widened by
 * 1e-6 px, rounded to pixels; 1 (outside: no silhouette pixel in the box), 2 (inside:
 * only silhouette pixels) or 0 (ambiguous, or not wholly in front of the camera), by the
 * summed-area table sat of the mask's bounding box of silhouette pixels (box: u0, v0, w, h;
 * the table (h+1) x (w+1)). keep_outside: the box's pixels beyond the image count as
 * silhouette. off: the corners' offsets, from corner_offsets(). */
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
    return classify_extent(umin, umax, vmin, vmax, zmin, width, height, sat, box, keep_outside);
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
    const int64_t iu = floor_i64(uu + 0.5), iv = floor_i64(vv + 0.5);
    if (h2 > 1e-9 && iu >= 0 && iu < width && iv >= 0 && iv < height)
        return !mask[iv * width + iu];
    return !keep_outside;
}

/* one view's tests of a family of cubes: the 8 children of a parent (centre pc, the
 * children's side h) or one cube (family of 1, centre pc, side h). Every child still
 * alive is tested; at the leaves by its centre (centres: the children's centres,
 * computed as the numpy path computes them), above them by the bounding box of its
 * projected corners, which the children share: the 27 points of the parent's 3x3x3
 * grid, each projected once. Returns the number of children this view calls outside
 * and updates pend (the children's pending bit of this view), outs and alive. */
static int family_view(int nc, const double *pc, const double *centres, double h, const double *M, const double *p4, int64_t width,
                       int64_t height, const int32_t *sat, const int64_t *box, const uint8_t *mask, int keep, int leaf, int conservative,
                       uint8_t *pend, int16_t *outs, int64_t k_out, uint8_t *alive)
{
    int8_t cls[8];
    if (leaf && !conservative) {
        for (int c = 0; c < nc; ++c)
            cls[c] = alive[c] ? (centre_outside(centres + 3 * c, M, p4, width, height, mask, keep) ? 1 : 0) : 0;
    } else if (nc == 1) {
        double off[8][3];
        corner_offsets(0.5 * h, M, off);
        for (int c = 0; c < nc; ++c)
            cls[c] = alive[c] ? classify_box(centres + 3 * c, off, M, p4, width, height, sat, box, keep) : 0;
    } else {
        double hp[3], e[3][3];
        for (int a = 0; a < 3; ++a) {
            hp[a] = M[3 * a] * pc[0] + M[3 * a + 1] * pc[1] + M[3 * a + 2] * pc[2] + p4[a];
            for (int d = 0; d < 3; ++d)
                e[d][a] = h * M[3 * a + d];
        }
        double gu[3][3][3], gv[3][3][3], gz[3][3][3]; /* [k][j][i]: grid point pc + ((i, j, k) - 1) h */
        double ax[3][3], by[3][3], cz[3][3]; /* hp + (i - 1) e0, (j - 1) e1, (k - 1) e2 */
        for (int a = 0; a < 3; ++a) {
            ax[0][a] = hp[a] - e[0][a], ax[1][a] = hp[a], ax[2][a] = hp[a] + e[0][a];
            by[0][a] = -e[1][a], by[1][a] = 0.0, by[2][a] = e[1][a];
            cz[0][a] = -e[2][a], cz[1][a] = 0.0, cz[2][a] = e[2][a];
        }
        for (int k = 0; k < 3; ++k)
            for (int j = 0; j < 3; ++j)
                for (int i = 0; i < 3; ++i) {
                    double q[3];
                    for (int a = 0; a < 3; ++a)
                        q[a] = ax[i][a] + by[j][a] + cz[k][a];
                    const double r = 1.0 / (q[2] > 1e-12 ? q[2] : 1.0);
                    gu[k][j][i] = q[0] * r;
                    gv[k][j][i] = q[1] * r;
                    gz[k][j][i] = q[2];
                }
        /* each child's extents from its 2x2x2 block of grid points: along x, y, then z */
        double xu[3][3][2], xU[3][3][2], xv[3][3][2], xV[3][3][2], xz[3][3][2];
        for (int k = 0; k < 3; ++k)
            for (int j = 0; j < 3; ++j)
                for (int i = 0; i < 2; ++i) {
                    const double a0 = gu[k][j][i], a1 = gu[k][j][i + 1], b0 = gv[k][j][i], b1 = gv[k][j][i + 1];
                    const double z0 = gz[k][j][i], z1 = gz[k][j][i + 1];
                    xu[k][j][i] = a0 < a1 ? a0 : a1;
                    xU[k][j][i] = a0 > a1 ? a0 : a1;
                    xv[k][j][i] = b0 < b1 ? b0 : b1;
                    xV[k][j][i] = b0 > b1 ? b0 : b1;
                    xz[k][j][i] = z0 < z1 ? z0 : z1;
                }
        double yu[3][2][2], yU[3][2][2], yv[3][2][2], yV[3][2][2], yz[3][2][2];
        for (int k = 0; k < 3; ++k)
            for (int j = 0; j < 2; ++j)
                for (int i = 0; i < 2; ++i) {
                    yu[k][j][i] = fmin2(xu[k][j][i], xu[k][j + 1][i]);
                    yU[k][j][i] = fmax2(xU[k][j][i], xU[k][j + 1][i]);
                    yv[k][j][i] = fmin2(xv[k][j][i], xv[k][j + 1][i]);
                    yV[k][j][i] = fmax2(xV[k][j][i], xV[k][j + 1][i]);
                    yz[k][j][i] = fmin2(xz[k][j][i], xz[k][j + 1][i]);
                }
        for (int c = 0; c < 8; ++c) {
            cls[c] = 0;
            if (!alive[c])
                continue;
            const int i = c & 1, j = (c >> 1) & 1, k = c >> 2;
            cls[c] = classify_extent(fmin2(yu[k][j][i], yu[k + 1][j][i]), fmax2(yU[k][j][i], yU[k + 1][j][i]), fmin2(yv[k][j][i], yv[k + 1][j][i]),
                                     fmax2(yV[k][j][i], yV[k + 1][j][i]), fmin2(yz[k][j][i], yz[k + 1][j][i]), width, height, sat, box, keep);
        }
    }
    int killed = 0;
    for (int c = 0; c < nc; ++c) {
        if (!alive[c])
            continue;
        if (!leaf && cls[c] != 0)
            pend[c] = 0;
        if (cls[c] == 1 && ++outs[c] >= k_out) {
            alive[c] = 0;
            ++killed;
        }
    }
    return killed;
}

/* filters/carving.py: one level of octree_carve() with every view undistorted (the
 * numpy path: _level_numpy()). The level's cubes are the 8 children of each of the n
 * parents (expand; children in CHILDREN's order) or the n cubes themselves, of side h on
 * the grid whose corner is origin. Parents: ijk (n x 3), pending (n x V: views yet to
 * decide), outs (views that said outside). Views: P (V x 12, row-major 3x4), sizes,
 * summed-area tables and their boxes (V x 4), masks, keep_outside. A cube whose centre
 * range misses the bounds bmin..bmax goes untested (the leaves: whose centre lies
 * outside them); a view that decides a cube above the leaves (inside or outside) is no
 * longer pending for it; a cube goes when k_out views call it outside. The views are
 * tried from the one that last removed a cube (the decisions do not depend on the
 * order). Out: the kept cubes (kept, in order), the ambiguous ones with their pending
 * views and outs (next level's parents, in order; above the leaves), status (one a
 * cube, or NULL: 0 gone, 1 kept, 2 ambiguous) and counts[0..1] = kept, ambiguous.
 * Returns the number of cubes tested, or -1 when out of memory. */
int64_t tc_carve_level(int64_t n, const int32_t *ijk, const uint8_t *pending, const int16_t *outs_in, int expand, const double *origin,
                       double h, const double *bmin, const double *bmax, int64_t nviews, const double *P, const int64_t *widths,
                       const int64_t *heights, const int32_t *const *sats, const int64_t *boxes, const uint8_t *const *masks,
                       const uint8_t *keep, int leaf, int conservative, int64_t k_out, int32_t *kept, int32_t *amb_ijk,
                       uint8_t *amb_pending, int16_t *amb_outs, uint8_t *status, int64_t *counts)
{
    double(*M)[9] = malloc(sizeof(double[9]) * (size_t)nviews);
    double(*p4)[3] = malloc(sizeof(double[3]) * (size_t)nviews);
    uint8_t *pend = malloc((size_t)nviews * 8);
    if (!M || !p4 || !pend) {
        free(M);
        free(p4);
        free(pend);
        return -1;
    }
    for (int64_t vi = 0; vi < nviews; ++vi)
        for (int a = 0; a < 3; ++a) {
            for (int b = 0; b < 3; ++b)
                M[vi][3 * a + b] = P[12 * vi + 4 * a + b];
            p4[vi][a] = P[12 * vi + 4 * a + 3];
        }
    const int nc = expand ? 8 : 1;
    const double hh = 0.5 * h;
    int64_t n_kept = 0, n_amb = 0, tested = 0, hint = 0;
    for (int64_t p = 0; p < n; ++p) {
        int32_t cijk[8][3];
        double centres[8][3], pc[3];
        uint8_t alive[8], partial[8];
        int16_t outs[8];
        int live = 0;
        for (int c = 0; c < nc; ++c) {
            alive[c] = 1;
            partial[c] = 0;
            outs[c] = outs_in[p];
            for (int a = 0; a < 3; ++a) {
                cijk[c][a] = expand ? 2 * ijk[3 * p + a] + ((c >> a) & 1) : ijk[3 * p + a];
                const double x = origin[a] + ((double)cijk[c][a] + 0.5) * h;
                centres[c][a] = x;
                if (leaf) {
                    alive[c] &= x >= bmin[a] && x <= bmax[a];
                } else {
                    const double lo = x - hh, hi = x + hh;
                    alive[c] &= hi > bmin[a] && lo < bmax[a];
                    partial[c] |= lo < bmin[a] || hi > bmax[a];
                }
            }
            live += alive[c];
        }
        for (int a = 0; a < 3; ++a)
            pc[a] = expand ? origin[a] + ((double)ijk[3 * p + a] + 0.5) * (2.0 * h) : centres[0][a];
        if (!leaf) /* (at the leaves no view's pending bit changes, nor is it passed on) */
            for (int64_t vi = 0; vi < nviews; ++vi)
                for (int c = 0; c < nc; ++c)
                    pend[vi * 8 + c] = pending[p * nviews + vi];
        const int64_t start = hint;
        for (int64_t t = 0, vi = start; t < nviews && live > 0; ++t, vi = vi + 1 < nviews ? vi + 1 : 0) {
            if (!pending[p * nviews + vi])
                continue;
            const int killed = family_view(nc, pc, &centres[0][0], h, M[vi], p4[vi], widths[vi], heights[vi], sats[vi], boxes + 4 * vi,
                                           masks[vi], keep[vi], leaf, conservative, pend + vi * 8, outs, k_out, alive);
            if (killed) {
                live -= killed;
                hint = vi;
            }
        }
        for (int c = 0; c < nc; ++c) {
            int st = 0;
            if (alive[c]) {
                int amb = partial[c];
                if (!leaf)
                    for (int64_t vi = 0; vi < nviews && !amb; ++vi)
                        amb = pend[vi * 8 + c];
                st = amb ? 2 : 1;
            }
            if (st == 1) {
                for (int a = 0; a < 3; ++a)
                    kept[3 * n_kept + a] = cijk[c][a];
                ++n_kept;
            } else if (st == 2) {
                for (int a = 0; a < 3; ++a)
                    amb_ijk[3 * n_amb + a] = cijk[c][a];
                for (int64_t vi = 0; vi < nviews; ++vi)
                    amb_pending[n_amb * nviews + vi] = pend[vi * 8 + c];
                amb_outs[n_amb] = outs[c];
                ++n_amb;
            }
            if (status)
                status[tested + c] = (uint8_t)st;
        }
        tested += nc;
    }
    free(M);
    free(p4);
    free(pend);
    counts[0] = n_kept;
    counts[1] = n_amb;
    return tested;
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

/* filters/cooling.py: compensate_newton()'s solve(tau) but its trimmed mean (the vertex and view
 * numbers int32: a build with the int64 ones of before lacks this name). Samples s
 * (n): vertex local[s] (of m), view view[s] (decay g = g_view[view[s]]), weight w[s],
 * excess excess[s]. theta (m) = sum w g excess / sum w g g over each vertex's samples (in
 * sample order, as numpy's bincount adds them; NaN for none); r2[s] = (excess - theta
 * g)^2. num and den (m) are scratch. */
void tc_newton_residuals32(int64_t n, int64_t m, const int32_t *local, const int32_t *view, const double *g_view, const double *w,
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

/* filters/fusion.py: _project() of an undistorted camera: world points (n*3) into the
 * camera frame, xc[a] = R[a][0] x + R[a][1] y + R[a][2] z + t[a] (R row-major, summed in
 * that order), and on through the pinhole (Camera.project's arithmetic): uvz (n*3) rows
 * of u, v (NaN behind the camera) and the depth z. k: K[0,0], K[0,1], K[0,2], K[1,1],
 * K[1,2]. */
void tc_project_pinhole(int64_t n, const double *points, const double *R, const double *t, const double *k, double *uvz)
{
    for (int64_t i = 0; i < n; ++i) {
        const double px = points[3 * i], py = points[3 * i + 1], pz = points[3 * i + 2];
        const double xc = R[0] * px + R[1] * py + R[2] * pz + t[0];
        const double yc = R[3] * px + R[4] * py + R[5] * pz + t[1];
        const double zi = R[6] * px + R[7] * py + R[8] * pz + t[2];
        const double x = zi > 0 ? xc / zi : NAN, y = zi > 0 ? yc / zi : NAN;
        uvz[3 * i] = k[0] * x + k[1] * y + k[2];
        uvz[3 * i + 1] = k[3] * y + k[4];
        uvz[3 * i + 2] = zi;
    }
}

/* filters/surface.py: _signed_volume() of a triangle mesh: the sum over triangles (a, b, c;
 * tri n*3 into pts) of a . (b x c), over 6; positive when the triangles wind outwards. */
double tc_signed_volume(int64_t n, const double *pts, const int64_t *tri)
{
    double s = 0.0;
    for (int64_t t = 0; t < n; ++t) {
        const double *a = pts + 3 * tri[3 * t], *b = pts + 3 * tri[3 * t + 1], *c = pts + 3 * tri[3 * t + 2];
        s += a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    return s / 6.0;
}

/* filters/surface.py: mesh_volume_area()'s area of a triangle mesh: the sum over triangles
 * (a, b, c; tri n*3 into pts) of |(b - a) x (c - a)|, over 2. */
double tc_mesh_area(int64_t n, const double *pts, const int64_t *tri)
{
    double s = 0.0;
    for (int64_t t = 0; t < n; ++t) {
        const double *a = pts + 3 * tri[3 * t], *b = pts + 3 * tri[3 * t + 1], *c = pts + 3 * tri[3 * t + 2];
        double u0 = b[0] - a[0], u1 = b[1] - a[1], u2 = b[2] - a[2];
        double v0 = c[0] - a[0], v1 = c[1] - a[1], v2 = c[2] - a[2];
        double x = u1 * v2 - u2 * v1, y = u2 * v0 - u0 * v2, z = u0 * v1 - u1 * v0;
        s += sqrt(x * x + y * y + z * z);
    }
    return s / 2.0;
}

/* filters/surface.py: smooth_windowed_sinc(), vtkWindowedSincPolyDataFilter's smoothing
 * (VTK 9.2 and later) of a mesh of triangles only, with NonManifoldSmoothing and
 * WeightNonManifoldEdges on, FeatureEdgeSmoothing off: the same stencils, coefficients and
 * arithmetic (points stored in the points' own precision between iterations, differences
 * of two stored coordinates taken in it), so that both give the same bits; the tests
 * compare them. */

/* The Chebyshev coefficients c (niters + 1) of the windowed sinc low-pass filter of pass
 * band passband: window 0 Nuttall, 1 Blackman, 2 Hanning, 3 Hamming (VTK's numbering);
 * sigma found by Newton-Raphson. Returns 0, or 1 where no offset within 1e-3 was found. */
int tc_sinc_coefficients(int niters, double passband, int window, double *c)
{
    const double pi = 3.14159265358979323846;
    double *w = malloc(sizeof(double) * (size_t)(niters + 1));
    double *cprime = malloc(sizeof(double) * (size_t)(niters + 1));
    if (!w || !cprime) {
        free(w);
        free(cprime);
        return -1;
    }
    const double k_pb = passband;
    const double theta_pb = acos(1.0 - 0.5 * k_pb);
    for (int i = 0; i <= niters; i++) {
        const double a = ((double)i) * pi;
        switch (window) {
        case 0:
            w[i] = 0.355768 + 0.487396 * cos(a / (niters + 1)) + 0.144232 * cos(2.0 * ((double)i) * pi / (niters + 1))
                   + 0.012604 * cos(3.0 * ((double)i) * pi / (niters + 1));
            break;
        case 1:
            w[i] = 0.42 + 0.5 * cos(a / (niters + 1)) + 0.08 * cos(2.0 * ((double)i) * pi / (niters + 1));
            break;
        case 2:
            w[i] = 0.5 + 0.5 * cos(a / (double)(niters + 1));
            break;
        default:
            w[i] = 0.54 + 0.46 * cos(a / (double)(niters + 1));
        }
    }
    double f_kpb = 0.0, fprime_kpb, sigma = 0.0;
    int done = 0;
    for (int j = 0; !done && j < 500; j++) {
        c[0] = w[0] * (theta_pb + sigma) / pi;
        for (int i = 1; i <= niters; i++)
            c[i] = 2.0 * w[i] * sin(((double)i) * (theta_pb + sigma)) / (((double)i) * pi);
        cprime[niters] = 0.0;
        cprime[niters - 1] = 0.0;
        if (niters > 1)
            cprime[niters - 2] = 2.0 * (niters - 1) * c[niters - 1];
        for (int i = niters - 3; i >= 0; i--)
            cprime[i] = cprime[i + 2] + 2.0 * (i + 1) * c[i + 1];
        f_kpb = 0.0;
        fprime_kpb = 0.0;
        f_kpb += c[0];
        fprime_kpb += cprime[0];
        for (int i = 1; i <= niters; i++) {
            if (i == 1) {
                f_kpb += c[i] * (1.0 - 0.5 * k_pb);
                fprime_kpb += cprime[i] * (1.0 - 0.5 * k_pb);
            } else {
                f_kpb += c[i] * cos(((double)i) * acos(1.0 - 0.5 * k_pb));
                fprime_kpb += cprime[i] * cos(((double)i) * acos(1.0 - 0.5 * k_pb));
            }
        }
        if (niters > 1) {
            if (fabs(f_kpb - 1.0) >= 1e-3)
                sigma -= (f_kpb - 1.0) / fprime_kpb;
            else
                done = 1;
        } else {
            done = 1;
            sigma = 0.0;
        }
    }
    free(w);
    free(cprime);
    return fabs(f_kpb - 1.0) >= 1e-3;
}

static int exceeds_edge_angle(const double *pts, int64_t p, int64_t a, int64_t b, double cos_edge_angle)
{
    double l1[3], l2[3];
    for (int k = 0; k < 3; k++) {
        l1[k] = pts[3 * p + k] - pts[3 * a + k];
        l2[k] = pts[3 * b + k] - pts[3 * p + k];
    }
    const double n1 = sqrt(l1[0] * l1[0] + l1[1] * l1[1] + l1[2] * l1[2]);
    if (n1 != 0.0)
        for (int k = 0; k < 3; k++)
            l1[k] /= n1;
    const double n2 = sqrt(l2[0] * l2[0] + l2[1] * l2[1] + l2[2] * l2[2]);
    if (n2 != 0.0)
        for (int k = 0; k < 3; k++)
            l2[k] /= n2;
    return n1 >= 0.0 && n2 >= 0.0 && l1[0] * l2[0] + l1[1] * l2[1] + l1[2] * l2[2] < cos_edge_angle;
}

/* The smoothing stencils of npts points of ntri triangles (tri ntri*3), in two steps.
 * tc_sinc_edges: offsets (npts+1) into edges (6*ntri), each point's incident edges (the
 * other end, twice for an edge of two triangles); returns 0, or -1 where it could not
 * allocate. tc_sinc_classify, for the points lo <= p < hi (ranges may run side by side):
 * the edges sorted, the stencil written at the start of the point's edges, count[p] its
 * length (0: the point stays); pts (npts*3, double) for the angle between two boundary
 * edges; and the stencil as runs of one id for the passes, from offsets[p] on: the run's
 * id in ids (int32: npts < 2^31), its length in reps, runs[p] runs (a stencil lists each
 * neighbour once or, in a closed mesh, twice in a row: the runs hold a third of the bytes
 * the stencil does). */
int tc_sinc_edges(int64_t npts, int64_t ntri, const int64_t *tri, int64_t *offsets, int64_t *edges)
{
    for (int64_t p = 0; p <= npts; p++)
        offsets[p] = 0;
    for (int64_t t = 0; t < 3 * ntri; t++)
        offsets[tri[t] + 1] += 2;
    for (int64_t p = 0; p < npts; p++)
        offsets[p + 1] += offsets[p];
    int64_t *fill = malloc(sizeof(int64_t) * (size_t)(npts > 0 ? npts : 1));
    if (!fill)
        return -1;
    for (int64_t p = 0; p < npts; p++)
        fill[p] = offsets[p];
    for (int64_t t = 0; t < ntri; t++) {
        const int64_t a = tri[3 * t], b = tri[3 * t + 1], c = tri[3 * t + 2];
        edges[fill[a]++] = c;
        edges[fill[a]++] = b;
        edges[fill[b]++] = a;
        edges[fill[b]++] = c;
        edges[fill[c]++] = b;
        edges[fill[c]++] = a;
    }
    free(fill);
    return 0;
}

/* point p's stencil (tc_sinc_classify) written at the start of its edges; returns its
 * length (0: the point stays) */
static uint8_t sinc_stencil(int64_t p, const double *pts, double cos_edge_angle, const int64_t *offsets, int64_t *edges)
{
    int64_t *e = edges + offsets[p];
    const int64_t n = offsets[p + 1] - offsets[p];
    for (int64_t i = 1; i < n; i++) { /* insertion sort: a point has a few edges */
        const int64_t v = e[i];
        int64_t j = i - 1;
        while (j >= 0 && e[j] > v) {
            e[j + 1] = e[j];
            j--;
        }
        e[j + 1] = v;
    }
    if (n <= 0 || n >= 2 * 255 || n == 1)
        return 0;
    int64_t total = 0, nb = 0, nnm = 0, bedge[2] = {0, 0}, start = 0, end = 1;
    int fixed = 0;
    for (;;) {
        while (end < n && e[end] == e[start])
            ++end;
        const int64_t num = end - start;
        if (num == 1) {
            if (nb == 2) {
                fixed = 1;
                break;
            }
            bedge[nb++] = e[start];
        } else if (num > 2) {
            nnm++;
        }
        const int64_t id = e[start];
        e[total++] = id;
        for (int64_t i = 0; i < num - 1; i++)
            e[total++] = id;
        if (end >= n)
            break;
        start = end++;
    }
    if (fixed)
        return 0;
    if (nb == 0)
        return (uint8_t)total;
    if (nb == 2 && nnm == 0 && !exceeds_edge_angle(pts, p, bedge[0], bedge[1], cos_edge_angle)) {
        e[0] = bedge[0];
        e[1] = bedge[1];
        return 2;
    }
    return 0;
}

void tc_sinc_classify(int64_t lo, int64_t hi, const double *pts, double cos_edge_angle, const int64_t *offsets, int64_t *edges, uint8_t *count,
                      int32_t *ids, uint8_t *reps, uint8_t *runs)
{
    for (int64_t p = lo; p < hi; p++) {
        const int m = count[p] = sinc_stencil(p, pts, cos_edge_angle, offsets, edges);
        const int64_t *e = edges + offsets[p];
        int32_t *id_out = ids + offsets[p];
        uint8_t *rep_out = reps + offsets[p];
        int u = 0, j = 0;
        while (j < m) {
            const int64_t id = e[j];
            int r = 0;
            do {
                r++;
                j++;
            } while (j < m && e[j] == id);
            id_out[u] = (int32_t)id;
            rep_out[u++] = (uint8_t)r;
        }
        runs[p] = (uint8_t)u;
    }
}

/* d += (xp - y) / m over the stencil's runs (u runs: ids e, lengths r) into x, m the
 * stencil's length (the difference in T, the quotient in double, added in the stencil's
 * order, a run's quotient divided once and added as often). The passes are bound by the
 * divisions: with GCC's or clang's vectors two quotients go in one division (two runs'
 * six in three; the quotients are those of one at a time), which is what gives the
 * passes their speed (1.3-1.4x on one thread). */
#if defined(__GNUC__) || defined(__clang__)
typedef double sinc_v2d __attribute__((vector_size(16)));
#define SINC_LAPLACIAN(T)                                                                                                                 \
    static inline void sinc_laplacian_##T(const T *xp, const T *x, const int32_t *e, const uint8_t *r, int u, int m, double *d)         \
    {                                                                                                                                     \
        const double dm = (double)m;                                                                                                      \
        const sinc_v2d vm = {dm, dm};                                                                                                     \
        sinc_v2d d01 = {d[0], d[1]};                                                                                                      \
        double d2 = d[2];                                                                                                                 \
        int j = 0;                                                                                                                        \
        for (; j + 1 < u; j += 2) {                                                                                                       \
            const T *ya = x + 3 * (int64_t)e[j], *yb = x + 3 * (int64_t)e[j + 1];                                                         \
            const sinc_v2d n1 = {(T)(xp[0] - ya[0]), (T)(xp[1] - ya[1])};                                                                 \
            const sinc_v2d n2 = {(T)(xp[2] - ya[2]), (T)(xp[0] - yb[0])};                                                                 \
            const sinc_v2d n3 = {(T)(xp[1] - yb[1]), (T)(xp[2] - yb[2])};                                                                 \
            const sinc_v2d qa01 = n1 / vm, q2 = n2 / vm, q3 = n3 / vm;                                                                   \
            const sinc_v2d qb01 = {q2[1], q3[0]};                                                                                         \
            for (int k = r[j]; k > 0; k--) {                                                                                              \
                d01 += qa01;                                                                                                              \
                d2 += q2[0];                                                                                                              \
            }                                                                                                                             \
            for (int k = r[j + 1]; k > 0; k--) {                                                                                          \
                d01 += qb01;                                                                                                              \
                d2 += q3[1];                                                                                                              \
            }                                                                                                                             \
        }                                                                                                                                 \
        if (j < u) {                                                                                                                      \
            const T *y = x + 3 * (int64_t)e[j];                                                                                           \
            const sinc_v2d n1 = {(T)(xp[0] - y[0]), (T)(xp[1] - y[1])};                                                                   \
            const sinc_v2d q01 = n1 / vm;                                                                                                 \
            const double q2 = (T)(xp[2] - y[2]) / dm;                                                                                     \
            for (int k = r[j]; k > 0; k--) {                                                                                              \
                d01 += q01;                                                                                                               \
                d2 += q2;                                                                                                                 \
            }                                                                                                                             \
        }                                                                                                                                 \
        d[0] = d01[0];                                                                                                                    \
        d[1] = d01[1];                                                                                                                    \
        d[2] = d2;                                                                                                                        \
    }
#else
#define SINC_LAPLACIAN(T)                                                                                                                 \
    static inline void sinc_laplacian_##T(const T *xp, const T *x, const int32_t *e, const uint8_t *r, int u, int m, double *d)         \
    {                                                                                                                                     \
        const double dm = (double)m;                                                                                                      \
        for (int j = 0; j < u; j++) {                                                                                                     \
            const T *y = x + 3 * (int64_t)e[j];                                                                                           \
            const double q0 = (T)(xp[0] - y[0]) / dm, q1 = (T)(xp[1] - y[1]) / dm, q2 = (T)(xp[2] - y[2]) / dm;                         \
            for (int k = r[j]; k > 0; k--) {                                                                                              \
                d[0] += q0;                                                                                                               \
                d[1] += q1;                                                                                                               \
                d[2] += q2;                                                                                                               \
            }                                                                                                                             \
        }                                                                                                                                 \
    }
#endif
SINC_LAPLACIAN(float)
SINC_LAPLACIAN(double)

/* One smoothing pass over the points lo <= p < hi (the passes of a range of points are
 * independent: ranges may run side by side). first: x1 = x0 - L(x0) / 2 and
 * s3 = ca x0 + cb x1 (L the stencil's Laplacian, the first iteration), else
 * x2 = (x1 - x0) + x1 - L(x1) and s3 += ca x2. The stencils' runs and lengths as
 * tc_sinc_classify gives them. All arrays npts*3 of T. */
#define SINC_PASS(NAME, T)                                                                                                                \
    void NAME(int64_t lo, int64_t hi, const int64_t *offsets, const int32_t *ids, const uint8_t *reps, const uint8_t *runs,              \
              const uint8_t *count, int first, double ca, double cb, const T *restrict x0, T *restrict x1, T *restrict x2, T *restrict s3) \
    {                                                                                                                                     \
        for (int64_t p = lo; p < hi; p++) {                                                                                               \
            const int32_t *e = ids + offsets[p];                                                                                          \
            const uint8_t *r = reps + offsets[p];                                                                                         \
            const int u = runs[p], m = count[p];                                                                                          \
            double d[3] = {0.0, 0.0, 0.0};                                                                                                \
            if (first) {                                                                                                                  \
                const T *xp = x0 + 3 * p;                                                                                                 \
                sinc_laplacian_##T(xp, x0, e, r, u, m, d);                                                                                \
                for (int k = 0; k < 3; k++) {                                                                                             \
                    d[k] = xp[k] - 0.5 * d[k];                                                                                            \
                    x1[3 * p + k] = (T)d[k];                                                                                              \
                    s3[3 * p + k] = (T)(ca * xp[k] + cb * d[k]);                                                                          \
                }                                                                                                                         \
            } else {                                                                                                                      \
                const T *p0 = x0 + 3 * p, *p1 = x1 + 3 * p;                                                                               \
                sinc_laplacian_##T(p1, x1, e, r, u, m, d);                                                                                \
                for (int k = 0; k < 3; k++) {                                                                                             \
                    const T a = (T)(p1[k] - p0[k]);                                                                                       \
                    d[k] = (T)(a + p1[k]) - d[k];                                                                                         \
                    x2[3 * p + k] = (T)d[k];                                                                                              \
                    s3[3 * p + k] = (T)(s3[3 * p + k] + ca * d[k]);                                                                       \
                }                                                                                                                         \
            }                                                                                                                             \
        }                                                                                                                                 \
    }

SINC_PASS(tc_sinc_pass_f32, float)
SINC_PASS(tc_sinc_pass_f64, double)

/* filters/surface.py: point_normals(), vtkPolyDataNormals' point normals (Splitting,
 * Consistency and AutoOrientNormals off) of a mesh of ntri triangles (tri ntri*3) of
 * npts points x (npts*3 of T): each triangle's normal, from VTK 9.3 (style 0)
 * (b - a) x (c - a) with the differences in T, in VTK 9.2 (style 1) (c - b) x (a - b)
 * with them in double; the cross product and its normalisation in double, kept as
 * float; each point's the sum of its triangles' in float, in the triangles' order,
 * normalised in float (the length's square root in double). out (npts*3 float) is
 * zeroed here. */
#define POINT_NORMALS(NAME, T)                                                                                                            \
    void NAME(int64_t npts, int64_t ntri, const T *x, const int64_t *tri, int style, float *out)                                          \
    {                                                                                                                                     \
        for (int64_t i = 0; i < 3 * npts; i++)                                                                                            \
            out[i] = 0.0f;                                                                                                                \
        for (int64_t t = 0; t < ntri; t++) {                                                                                              \
            const T *a = x + 3 * tri[3 * t], *b = x + 3 * tri[3 * t + 1], *c = x + 3 * tri[3 * t + 2];                                   \
            double v1[3], v2[3];                                                                                                          \
            for (int k = 0; k < 3; k++) {                                                                                                 \
                v1[k] = style ? (double)c[k] - (double)b[k] : (double)(T)(b[k] - a[k]);                                                   \
                v2[k] = style ? (double)a[k] - (double)b[k] : (double)(T)(c[k] - a[k]);                                                   \
            }                                                                                                                             \
            double n[3] = {v1[1] * v2[2] - v1[2] * v2[1], v1[2] * v2[0] - v1[0] * v2[2], v1[0] * v2[1] - v1[1] * v2[0]};                  \
            const double den = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);                                                             \
            if (den != 0.0)                                                                                                               \
                for (int k = 0; k < 3; k++)                                                                                               \
                    n[k] /= den;                                                                                                          \
            const float nf[3] = {(float)n[0], (float)n[1], (float)n[2]};                                                                  \
            for (int j = 0; j < 3; j++) {                                                                                                 \
                float *o = out + 3 * tri[3 * t + j];                                                                                      \
                o[0] = o[0] + nf[0];                                                                                                      \
                o[1] = o[1] + nf[1];                                                                                                      \
                o[2] = o[2] + nf[2];                                                                                                      \
            }                                                                                                                             \
        }                                                                                                                                 \
        for (int64_t p = 0; p < npts; p++) {                                                                                              \
            float *o = out + 3 * p;                                                                                                       \
            const float s = o[0] * o[0] + o[1] * o[1] + o[2] * o[2];                                                                      \
            const double length = (double)(float)sqrt((double)s);                                                                         \
            if (length != 0.0) {                                                                                                          \
                const float f = (float)(1.0 / length);                                                                                    \
                o[0] *= f;                                                                                                                \
                o[1] *= f;                                                                                                                \
                o[2] *= f;                                                                                                                \
            }                                                                                                                             \
        }                                                                                                                                 \
    }

POINT_NORMALS(tc_point_normals_f32, float)
POINT_NORMALS(tc_point_normals_f64, double)

/* calibration/subpixel.py: the blurred-corner model (_corner_model()) of one problem p (9: cx,
 * cy, a1, a2, sig, a, b, gx, gy) about its start (u, v): its per-problem terms once, then
 * per pixel (x, y) of value z the residual f (the model less z) and, where J is not NULL, the
 * model's derivatives J[0..8]. libm's erf. */
typedef struct {
    double cx, cy, c1, s1, c2, s2, k, dk, a, b, gx, gy, u, v;
} corner_terms;

static corner_terms corner_setup(const double *p, double u, double v)
{
    corner_terms t;
    t.cx = p[0], t.cy = p[1], t.a = p[5], t.b = p[6], t.gx = p[7], t.gy = p[8], t.u = u, t.v = v;
    t.c1 = cos(p[2]), t.s1 = sin(p[2]), t.c2 = cos(p[3]), t.s2 = sin(p[3]);
    const double sig = p[4], asig = fabs(sig);
    t.k = 1.0 / (sqrt(2.0) * (asig > 0.2 ? asig : 0.2));
    t.dk = asig > 0.2 ? -t.k / (sig == 0 ? 1.0 : sig) : 0.0;
    return t;
}

static inline double corner_pixel(const corner_terms *t, double x, double y, double z, double *J)
{
    const double two_over_sqrt_pi = 2.0 / sqrt(3.14159265358979323846);
    const double dx = x - t->cx, dy = y - t->cy;
    const double d1 = dx * t->c1 + dy * t->s1, d2 = dx * t->c2 + dy * t->s2;
    const double t1 = d1 * t->k, t2 = d2 * t->k;
    const double e1 = erf(t1), e2 = erf(t2);
    const double xu = x - t->u, yv = y - t->v;
    const double f = t->a + t->gx * xu + t->gy * yv + t->b * e1 * e2 - z;
    if (J) {
        const double g1 = t->b * e2 * two_over_sqrt_pi * exp(-(t1 * t1));
        const double g2 = t->b * e1 * two_over_sqrt_pi * exp(-(t2 * t2));
        J[0] = -(g1 * t->c1 + g2 * t->c2) * t->k;
        J[1] = -(g1 * t->s1 + g2 * t->s2) * t->k;
        J[2] = g1 * t->k * (-dx * t->s1 + dy * t->c1);
        J[3] = g2 * t->k * (-dx * t->s2 + dy * t->c2);
        J[4] = (g1 * d1 + g2 * d2) * t->dk;
        J[5] = 1.0;
        J[6] = e1 * e2;
        J[7] = xu;
        J[8] = yv;
    }
    return f;
}

/* fit_blurred_corners()' model and normal equations, for P problems of n pixels each: p
 * (P*9), the pixels x, y and their values z (P*n), the starts u, v (P). Writes per problem
 * the residuals' sum of squares cost (P), A = J J^T (P*81) and g = J f (P*9). Not the numpy
 * bits: libm's erf, and the sums taken pixel by pixel (the numpy reference's matrix
 * products sum in their own order); the same to rounding. */
void tc_corner_normal(int64_t P, int64_t n, const double *p, const double *x, const double *y, const double *z, const double *u,
                      const double *v, double *cost, double *A, double *g)
{
    for (int64_t q = 0; q < P; ++q) {
        const corner_terms t = corner_setup(p + 9 * q, u[q], v[q]);
        double acc[45] = {0.0}, gg[9] = {0.0}, ss = 0.0;
        const double *xq = x + n * q, *yq = y + n * q, *zq = z + n * q;
        for (int64_t i = 0; i < n; ++i) {
            double J[9];
            const double f = corner_pixel(&t, xq[i], yq[i], zq[i], J);
            int m = 0;
            for (int r = 0; r < 9; ++r) {
                gg[r] += J[r] * f;
                for (int c = r; c < 9; ++c)
                    acc[m++] += J[r] * J[c];
            }
            ss += f * f;
        }
        double *Aq = A + 81 * q;
        int m = 0;
        for (int r = 0; r < 9; ++r) {
            g[9 * q + r] = gg[r];
            for (int c = r; c < 9; ++c, ++m)
                Aq[9 * r + c] = Aq[9 * c + r] = acc[m];
        }
        cost[q] = ss;
    }
}

/* fit_blurred_corner()'s residuals and derivatives for MINPACK, one corner of n pixels: p
 * (9), the pixels x, y (n), their values z (n), the start (u, v). Writes f (n), the model
 * less z, and where J is not NULL the derivatives J (9*n, one row a parameter). */
void tc_corner_model(int64_t n, const double *p, const double *x, const double *y, const double *z, double u, double v, double *f, double *J)
{
    const corner_terms t = corner_setup(p, u, v);
    for (int64_t i = 0; i < n; ++i) {
        double Ji[9];
        f[i] = corner_pixel(&t, x[i], y[i], z[i], J ? Ji : NULL);
        if (J)
            for (int r = 0; r < 9; ++r)
                J[r * n + i] = Ji[r];
    }
}

/* filters/nearest.py: closest points of a triangle mesh (tri m*3 into pts) to many points,
 * over a uniform grid of cells (dims[3], origin[3], cell size h) in which each triangle is
 * listed in every cell its bounding box overlaps: cell_start (ncells + 1) and cell_tris.
 * tc_tri_grid_cells() counts (fill == 0) or lists (fill == 1: cell_start given, cursor a
 * scratch copy of it) the triangles per cell. */
static inline int64_t grid_index(double x, double o, double h, int64_t n)
{
    double f = (x - o) / h;
    if (!(f > 0))
        return 0;
    if (f >= (double)n)
        return n - 1;
    return (int64_t)f;
}

void tc_tri_grid_cells(const double *pts, const int64_t *tri, int64_t m, const int64_t *dims, const double *origin, double h, int fill,
                       int64_t *counts, int64_t *cursor, int64_t *cell_tris)
{
    for (int64_t t = 0; t < m; ++t) {
        int64_t lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
            const double x0 = pts[3 * tri[3 * t] + a], x1 = pts[3 * tri[3 * t + 1] + a], x2 = pts[3 * tri[3 * t + 2] + a];
            lo[a] = grid_index(min3(x0, x1, x2), origin[a], h, dims[a]);
            hi[a] = grid_index(max3(x0, x1, x2), origin[a], h, dims[a]);
        }
        for (int64_t i = lo[0]; i <= hi[0]; ++i)
            for (int64_t j = lo[1]; j <= hi[1]; ++j)
                for (int64_t k = lo[2]; k <= hi[2]; ++k) {
                    const int64_t c = (i * dims[1] + j) * dims[2] + k;
                    if (fill)
                        cell_tris[cursor[c]++] = t;
                    else
                        ++counts[c];
                }
    }
}

/* the closest point q of triangle (a, b, c) to p and its squared distance: the
 * projection onto the triangle's plane where it falls inside, else the nearest of the
 * three edges' closest points (a degenerate triangle has only its edges) */
static double closest_on_triangle(const double *p, const double *a, const double *b, const double *c, double *q)
{
    const double *ends[3][2] = {{a, b}, {b, c}, {c, a}};
    double best = INFINITY;
    for (int e = 0; e < 3; ++e) {
        const double *s = ends[e][0], *f = ends[e][1];
        const double d0 = f[0] - s[0], d1 = f[1] - s[1], d2 = f[2] - s[2];
        const double dd = d0 * d0 + d1 * d1 + d2 * d2;
        double t = dd > 0 ? ((p[0] - s[0]) * d0 + (p[1] - s[1]) * d1 + (p[2] - s[2]) * d2) / dd : 0.0;
        t = t < 0 ? 0.0 : (t > 1 ? 1.0 : t);
        const double x = s[0] + t * d0, y = s[1] + t * d1, z = s[2] + t * d2;
        const double r = (p[0] - x) * (p[0] - x) + (p[1] - y) * (p[1] - y) + (p[2] - z) * (p[2] - z);
        if (r < best) {
            best = r;
            q[0] = x, q[1] = y, q[2] = z;
        }
    }
    const double e0[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e1[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double w[3] = {p[0] - a[0], p[1] - a[1], p[2] - a[2]};
    const double d00 = e0[0] * e0[0] + e0[1] * e0[1] + e0[2] * e0[2], d01 = e0[0] * e1[0] + e0[1] * e1[1] + e0[2] * e1[2];
    const double d11 = e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2];
    const double d20 = w[0] * e0[0] + w[1] * e0[1] + w[2] * e0[2], d21 = w[0] * e1[0] + w[1] * e1[1] + w[2] * e1[2];
    const double det = d00 * d11 - d01 * d01;
    if (det > 1e-14 * d00 * d11) {
        const double v = (d11 * d20 - d01 * d21) / det, u = (d00 * d21 - d01 * d20) / det;
        if (v >= 0 && u >= 0 && u + v <= 1) {
            const double x = a[0] + v * e0[0] + u * e1[0], y = a[1] + v * e0[1] + u * e1[1], z = a[2] + v * e0[2] + u * e1[2];
            const double r = (p[0] - x) * (p[0] - x) + (p[1] - y) * (p[1] - y) + (p[2] - z) * (p[2] - z);
            if (r < best) {
                best = r;
                q[0] = x, q[1] = y, q[2] = z;
            }
        }
    }
    return best;
}

/* For each of the n points: its squared distance d2, closest point q (n*3) and triangle
 * cell (-1, d2 inf, q NaN where none is within sqrt(within2); within2 inf: no limit). The
 * cells are searched in growing shells about the point's cell until no unsearched cell
 * can hold a nearer point (each triangle lies wholly in the cells its box overlaps). */
void tc_closest_points(const double *pts, const int64_t *tri, const int64_t *dims, const double *origin, double h, const int64_t *cell_start,
                       const int64_t *cell_tris, int64_t n, const double *p, double within2, double *d2, double *q, int64_t *cell)
{
    const int64_t maxdim = dims[0] > dims[1] ? (dims[0] > dims[2] ? dims[0] : dims[2]) : (dims[1] > dims[2] ? dims[1] : dims[2]);
    for (int64_t s = 0; s < n; ++s) {
        const double *x = p + 3 * s;
        int64_t centre[3];
        for (int a = 0; a < 3; ++a)
            centre[a] = grid_index(x[a], origin[a], h, dims[a]);
        double best = INFINITY, bq[3] = {NAN, NAN, NAN};
        int64_t bc = -1;
        for (int64_t r = 0; r <= maxdim; ++r) {
            int64_t lo[3], hi[3];
            int whole = 1;
            for (int a = 0; a < 3; ++a) {
                lo[a] = centre[a] - r < 0 ? 0 : centre[a] - r;
                hi[a] = centre[a] + r > dims[a] - 1 ? dims[a] - 1 : centre[a] + r;
                whole &= lo[a] == 0 && hi[a] == dims[a] - 1;
            }
            for (int64_t i = lo[0]; i <= hi[0]; ++i)
                for (int64_t j = lo[1]; j <= hi[1]; ++j) {
                    /* the shell only: cells at Chebyshev distance r from the centre (all of a
                     * column on the shell's sides, its two ends elsewhere) */
                    const int side = i == centre[0] - r || i == centre[0] + r || j == centre[1] - r || j == centre[1] + r;
                    const int64_t kstep = side || r == 0 ? 1 : 2 * r;
                    for (int64_t k = side ? lo[2] : centre[2] - r; k <= hi[2]; k += kstep) {
                        if (k < lo[2])
                            continue;
                        const int64_t c = (i * dims[1] + j) * dims[2] + k;
                        if (cell_start[c] == cell_start[c + 1])
                            continue;
                        /* a cell no nearer than the best so far holds no nearer point */
                        const int64_t ijk[3] = {i, j, k};
                        double box = 0.0;
                        for (int a = 0; a < 3; ++a) {
                            const double c0 = origin[a] + (double)ijk[a] * h, c1 = c0 + h;
                            const double g = x[a] < c0 ? c0 - x[a] : (x[a] > c1 ? x[a] - c1 : 0.0);
                            box += g * g;
                        }
                        if (box > best || box > within2)
                            continue;
                        for (int64_t l = cell_start[c]; l < cell_start[c + 1]; ++l) {
                            const int64_t t = cell_tris[l];
                            const double *ta = pts + 3 * tri[3 * t], *tb = pts + 3 * tri[3 * t + 1], *tc = pts + 3 * tri[3 * t + 2];
                            double tbox = 0.0; /* the triangle's bounding box first */
                            for (int a = 0; a < 3; ++a) {
                                const double c0 = min3(ta[a], tb[a], tc[a]), c1 = max3(ta[a], tb[a], tc[a]);
                                const double g = x[a] < c0 ? c0 - x[a] : (x[a] > c1 ? x[a] - c1 : 0.0);
                                tbox += g * g;
                            }
                            if (tbox > best)
                                continue;
                            double qq[3];
                            const double dd = closest_on_triangle(x, ta, tb, tc, qq);
                            if (dd < best || (dd == best && t < bc)) {
                                best = dd, bc = t;
                                bq[0] = qq[0], bq[1] = qq[1], bq[2] = qq[2];
                            }
                        }
                    }
                }
            if (whole)
                break;
            /* the nearest an unsearched cell can be: the searched box's faces with cells beyond */
            double bound = INFINITY;
            for (int a = 0; a < 3; ++a) {
                if (lo[a] > 0) {
                    const double f = x[a] - (origin[a] + (double)lo[a] * h);
                    bound = f < bound ? f : bound;
                }
                if (hi[a] < dims[a] - 1) {
                    const double f = (origin[a] + (double)(hi[a] + 1) * h) - x[a];
                    bound = f < bound ? f : bound;
                }
            }
            if (bound > 0 && (bound * bound >= best || bound * bound > within2))
                break;
        }
        if (best <= within2) {
            d2[s] = best, cell[s] = bc;
            q[3 * s] = bq[0], q[3 * s + 1] = bq[1], q[3 * s + 2] = bq[2];
        } else {
            d2[s] = INFINITY, cell[s] = -1;
            q[3 * s] = q[3 * s + 1] = q[3 * s + 2] = NAN;
        }
    }
}

/* filters/flying_edges.py: VTK's vtkFlyingEdges3D of one contour value (no normals,
 * gradients, scalars or attributes) of a volume of uint8 scalars s (x fastest, nx x ny x
 * nz points, each at least 2): its points, in its order and to its bits, and its
 * triangles. cases (256 x 16: a voxel case's triangle count, then each triangle's three
 * voxel edges) and uses (256 x 12: which voxel edges a case cuts) are VTK's filter's own
 * table, read from the filter (flying_edges.py). A voxel case has bit v set where its
 * corner v (x + 2 y + 4 z) is at or above the value; edges 0-3 run along x (from corners
 * 0, 2, 4, 6), 4-7 along y (from 0, 1, 4, 5), 8-11 along z (from 0, 1, 2, 3).
 *
 * tc_fe_count: the x-edges' classes (xc, (nx-1) ny nz), and per grid row (j, k) six numbers
 * (meta, ny nz x 6): where its x-, y- and z-edge points start, where its triangles
 * start, and its trimmed range [lo, hi) of voxels; the points' and triangles' numbers
 * in totals[0], [1]. tc_fe_generate: the points (float: index space plus lo, through
 * the index-to-physical matrix m) and the triangles (ids, 3 a triangle). The voxels are
 * visited in VTK's order (rows j fastest, then slices k), which gives the ids. */
static const uint8_t FE_CORNERS[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3}, {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};

/* whether the eight bytes at p are all b */
static inline int fe_same8(const uint8_t *p, uint8_t b)
{
    uint64_t w;
    memcpy(&w, p, 8);
    return w == 0x0101010101010101ULL * b;
}

/* whether the eight voxels from i on, between the x-edge rows e[0..3], hold no contour:
 * every x-edge below the value, or every one above (the cases 0 and 255) */
static inline int fe_empty8(const uint8_t *const e[4], int64_t i)
{
    const uint8_t b = e[0][i];
    return (b == 0 || b == 3) && fe_same8(e[0] + i, b) && fe_same8(e[1] + i, b) && fe_same8(e[2] + i, b) && fe_same8(e[3] + i, b);
}

static inline uint8_t fe_voxel_case(const uint8_t *e0, const uint8_t *e1, const uint8_t *e2, const uint8_t *e3)
{
    return (uint8_t)(*e0 | (*e1 << 2) | (*e2 << 4) | (*e3 << 6));
}

int64_t tc_fe_count(int64_t nx, int64_t ny, int64_t nz, const uint8_t *s, double value, const uint8_t *cases, const uint8_t *uses,
                    uint8_t *xc, int64_t *meta, int64_t *totals)
{
    const int64_t ncx = nx - 1, slice_off = ncx * ny;
    /* pass 1: each grid row's x-edges (eight at a time where nine points have one value) */
    uint8_t above[256];
    for (int b = 0; b < 256; b++)
        above[b] = (double)b >= value;
    for (int64_t k = 0; k < nz; k++) {
        for (int64_t j = 0; j < ny; j++) {
            const uint8_t *row = s + (k * ny + j) * nx;
            uint8_t *e = xc + k * slice_off + j * ncx;
            int64_t *md = meta + (k * ny + j) * 6;
            int64_t lo = ncx, hi = 0, count = 0;
            int a0 = above[row[0]];
            int64_t i = 0;
            while (i < ncx) {
                if (i + 8 <= ncx && fe_same8(row + i + 1, row[i])) {
                    memset(e + i, a0 ? 3 : 0, 8);
                    i += 8;
                    continue;
                }
                const int a1 = above[row[i + 1]];
                e[i] = (uint8_t)(a0 | (a1 << 1));
                if (a0 != a1) {
                    count++;
                    if (i < lo)
                        lo = i;
                    hi = i + 1;
                }
                a0 = a1;
                i++;
            }
            md[0] = count;
            md[1] = md[2] = md[3] = 0;
            md[4] = lo;
            md[5] = hi;
        }
    }
    /* pass 2: each voxel row's y- and z-edge points and triangles */
    for (int64_t k = 0; k < nz - 1; k++) {
        for (int64_t j = 0; j < ny - 1; j++) {
            const uint8_t *ep[4];
            ep[0] = xc + k * slice_off + j * ncx;
            ep[1] = ep[0] + ncx;
            ep[2] = ep[0] + slice_off;
            ep[3] = ep[2] + ncx;
            int64_t *md[4];
            md[0] = meta + (k * ny + j) * 6;
            md[1] = md[0] + 6;
            md[2] = md[0] + ny * 6;
            md[3] = md[2] + 6;
            int x_ints = 1;
            if ((md[0][0] | md[1][0] | md[2][0] | md[3][0]) == 0) {
                if (*ep[0] == *ep[1] && *ep[1] == *ep[2] && *ep[2] == *ep[3])
                    continue;
                x_ints = 0;
            }
            const int yz = ((j >= ny - 2 ? 2 : 0) << 2) | ((k >= nz - 2 ? 2 : 0) << 4);
            int64_t xl = md[0][4], xr = md[0][5];
            if (x_ints) {
                for (int r = 1; r < 4; r++) {
                    xl = md[r][4] < xl ? md[r][4] : xl;
                    xr = md[r][5] > xr ? md[r][5] : xr;
                }
                if (xl > 0) {
                    const int a = ep[0][xl] & 1, b = ep[1][xl] & 1, c = ep[2][xl] & 1, d = ep[3][xl] & 1;
                    if (a != b || b != c || c != d)
                        xl = md[0][4] = 0;
                }
                if (xr < ncx) {
                    const int a = ep[0][xr] & 2, b = ep[1][xr] & 2, c = ep[2][xr] & 2, d = ep[3][xr] & 2;
                    if (a != b || b != c || c != d)
                        xr = md[0][5] = ncx;
                }
            } else {
                xl = md[0][4] = 0;
                xr = md[0][5] = ncx;
            }
            for (int64_t i = xl; i < xr; i++) {
                if (i + 8 <= xr && fe_empty8(ep, i)) {
                    i += 7;
                    continue;
                }
                const uint8_t vc = fe_voxel_case(ep[0] + i, ep[1] + i, ep[2] + i, ep[3] + i);
                const int nt = cases[16 * vc];
                if (nt == 0)
                    continue;
                const uint8_t *u = uses + 12 * vc;
                md[0][3] += nt;
                md[0][1] += u[4];
                md[0][2] += u[8];
                const int loc = yz | (i >= nx - 2 ? 2 : 0);
                if (loc & 2) { /* +x */
                    md[0][1] += u[5];
                    md[0][2] += u[9];
                }
                if (loc & 8) /* +y */
                    md[1][2] += u[10] + ((loc & 2) ? u[11] : 0);
                if (loc & 32) /* +z */
                    md[2][1] += u[6] + ((loc & 2) ? u[7] : 0);
            }
        }
    }
    /* pass 3: where each row's points and triangles start */
    int64_t nxp = 0, nyp = 0, nzp = 0, ntri = 0;
    for (int64_t k = 0; k < nz; k++) {
        for (int64_t j = 0; j < ny; j++) {
            int64_t *md = meta + (k * ny + j) * 6;
            const int64_t cx = md[0], cy = md[1], cz = md[2], ct = md[3];
            md[0] = nxp + nyp + nzp;
            md[1] = md[0] + cx;
            md[2] = md[1] + cy;
            md[3] = ntri;
            nxp += cx;
            nyp += cy;
            nzp += cz;
            ntri += ct;
        }
    }
    totals[0] = nxp + nyp + nzp;
    totals[1] = ntri;
    return 0;
}

/* a point on voxel edge e of the voxel at (i, j, k) (its corner 0's scalar at sp) */
static inline void fe_point(double value, const uint8_t *sp, const int64_t inc[3], int64_t i, int64_t j, int64_t k, int e, const int64_t lo[3],
                            const double *m, float *x)
{
    const uint8_t a = FE_CORNERS[e][0], b = FE_CORNERS[e][1];
    const int64_t a0 = i + (a & 1), a1 = j + ((a >> 1) & 1), a2 = k + ((a >> 2) & 1);
    const int64_t b0 = i + (b & 1), b1 = j + ((b >> 1) & 1), b2 = k + ((b >> 2) & 1);
    const double s0 = (double)sp[(a & 1) * inc[0] + ((a >> 1) & 1) * inc[1] + ((a >> 2) & 1) * inc[2]];
    const double s1 = (double)sp[(b & 1) * inc[0] + ((b >> 1) & 1) * inc[1] + ((b >> 2) & 1) * inc[2]];
    const double t = (value - s0) / (s1 - s0);
    const float p0 = (float)((double)a0 + t * (double)(b0 - a0) + (double)lo[0]);
    const float p1 = (float)((double)a1 + t * (double)(b1 - a1) + (double)lo[1]);
    const float p2 = (float)((double)a2 + t * (double)(b2 - a2) + (double)lo[2]);
    /* to the world as vtkImageTransform places them: its index-to-physical matrix m (4 x 4,
     * row by row; its identity and its translations give what VTK's shortcuts for them give) */
    for (int r = 0; r < 3; r++)
        x[r] = (float)(m[4 * r] * (double)p0 + m[4 * r + 1] * (double)p1 + m[4 * r + 2] * (double)p2 + m[4 * r + 3]);
}

int64_t tc_fe_generate(int64_t nx, int64_t ny, int64_t nz, const uint8_t *s, double value, const uint8_t *cases, const uint8_t *uses,
                       const uint8_t *xc, const int64_t *meta, const int64_t *lo, const double *m, float *pts, int64_t *tris)
{
    const int64_t ncx = nx - 1, slice_off = ncx * ny;
    const int64_t inc[3] = {1, nx, nx * ny};
    for (int64_t k = 0; k < nz - 1; k++) {
        const int64_t *s0 = meta + k * ny * 6, *s1 = s0 + ny * 6;
        if (!(s1[3] > s0[3]))
            continue; /* no triangles in this slice */
        for (int64_t j = 0; j < ny - 1; j++) {
            const int64_t *md[4];
            md[0] = meta + (k * ny + j) * 6;
            md[1] = md[0] + 6;
            md[2] = md[0] + ny * 6;
            md[3] = md[2] + 6;
            if (md[0][3] == md[1][3])
                continue;
            int64_t xl = md[0][4], xr = md[0][5];
            for (int r = 1; r < 4; r++) {
                xl = md[r][4] < xl ? md[r][4] : xl;
                xr = md[r][5] > xr ? md[r][5] : xr;
            }
            const uint8_t *ep[4];
            ep[0] = xc + k * slice_off + j * ncx;
            ep[1] = ep[0] + ncx;
            ep[2] = ep[0] + slice_off;
            ep[3] = ep[2] + ncx;
            int64_t tri = md[0][3];
            uint8_t vc = fe_voxel_case(ep[0] + xl, ep[1] + xl, ep[2] + xl, ep[3] + xl);
            const uint8_t *u = uses + 12 * vc;
            int64_t id[12];
            id[0] = md[0][0];
            id[1] = md[1][0];
            id[2] = md[2][0];
            id[3] = md[3][0];
            id[4] = md[0][1];
            id[5] = id[4] + u[4];
            id[6] = md[2][1];
            id[7] = id[6] + u[6];
            id[8] = md[0][2];
            id[9] = id[8] + u[8];
            id[10] = md[1][2];
            id[11] = id[10] + u[10];
            /* which +x, +y, +z volume faces the voxel touches (bits 1, 2, 4) */
            const int yz = (j >= ny - 2 ? 2 : 0) | (k >= nz - 2 ? 4 : 0);
            const uint8_t *row = s + (k * ny + j) * nx;
            for (int64_t i = xl; i < xr; i++) {
                if (i + 8 <= xr && fe_empty8(ep, i)) { /* (no triangles, no points: the ids stay) */
                    i += 7;
                    continue;
                }
                vc = fe_voxel_case(ep[0] + i, ep[1] + i, ep[2] + i, ep[3] + i);
                const uint8_t *sp = row + i;
                const uint8_t *c = cases + 16 * vc;
                const int nt = c[0];
                if (nt > 0) {
                    u = uses + 12 * vc;
                    for (int t = 0; t < nt; t++, tri++) {
                        tris[3 * tri] = id[c[1 + 3 * t]];
                        tris[3 * tri + 1] = id[c[2 + 3 * t]];
                        tris[3 * tri + 2] = id[c[3 + 3 * t]];
                    }
                    const int faces = yz | (i >= nx - 2 ? 1 : 0);
                    /* the voxel's own axes (edges 0, 4, 8) */
                    for (int a = 0; a < 3; a++)
                        if (u[4 * a])
                            fe_point(value, sp, inc, i, j, k, 4 * a, lo, m, pts + 3 * id[4 * a]);
                    /* on the +x, +y, +z faces the edges that no voxel has as its axes */
                    static const int8_t extra[8][10] = {
                        {-1}, {5, 9, -1}, {1, 10, -1}, {1, 5, 9, 10, 11, -1}, {2, 6, -1}, {2, 5, 9, 6, 7, -1}, {1, 2, 3, 6, 10, -1},
                        {1, 2, 3, 5, 9, 10, 11, 6, 7, -1},
                    };
                    const int8_t *ex = extra[faces];
                    for (int q = 0; ex[q] >= 0; q++)
                        if (u[ex[q]])
                            fe_point(value, sp, inc, i, j, k, ex[q], lo, m, pts + 3 * id[ex[q]]);
                    id[0] += u[0];
                    id[1] += u[1];
                    id[2] += u[2];
                    id[3] += u[3];
                    id[4] += u[4];
                    id[5] = id[4] + u[5];
                    id[6] += u[6];
                    id[7] = id[6] + u[7];
                    id[8] += u[8];
                    id[9] = id[8] + u[9];
                    id[10] += u[10];
                    id[11] = id[10] + u[11];
                }
            }
        }
    }
    return 0;
}
