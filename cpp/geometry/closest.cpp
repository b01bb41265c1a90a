#include "geometry/closest.hpp"

#include <cmath>

namespace pneuform {

namespace {
inline double dot3(const double* u, const double* v) { return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]; }
inline double clip01(double x, double y) {  // x / y clipped to [0, 1], 0 when y == 0
  const double r = y != 0.0 ? x / y : 0.0;
  return r < 0.0 ? 0.0 : (r > 1.0 ? 1.0 : r);
}
}  // namespace

double distance3(const double p[3], const double q[3]) {
  const double u = q[0] - p[0], v = q[1] - p[1], w = q[2] - p[2];
  return std::sqrt(u * u + v * v + w * w);
}

int closest_point_triangle(const double p[3], const double a[3], const double b[3], const double c[3], double q[3]) {
  double ab[3], ac[3], ap[3], bp[3], cp[3];
  for (int k = 0; k < 3; ++k) {
    ab[k] = b[k] - a[k];
    ac[k] = c[k] - a[k];
    ap[k] = p[k] - a[k];
    bp[k] = p[k] - b[k];
    cp[k] = p[k] - c[k];
  }
  const double d1 = dot3(ab, ap), d2 = dot3(ac, ap), d3 = dot3(ab, bp), d4 = dot3(ac, bp);
  const double d5 = dot3(ab, cp), d6 = dot3(ac, cp);
  const double va = d3 * d6 - d5 * d4, vb = d5 * d2 - d1 * d6, vc = d1 * d4 - d3 * d2;
  auto set = [&](const double* o, double s, const double* dir) {
    for (int k = 0; k < 3; ++k) q[k] = o[k] + s * dir[k];
  };
  if (d1 <= 0 && d2 <= 0) {
    set(a, 0.0, ab);
    return 1;
  }
  if (d3 >= 0 && d4 <= d3) {
    set(b, 0.0, ab);
    return 2;
  }
  if (d6 >= 0 && d5 <= d6) {
    set(c, 0.0, ab);
    return 3;
  }
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    set(a, clip01(d1, d1 - d3), ab);
    return 4;
  }
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    set(a, clip01(d2, d2 - d6), ac);
    return 5;
  }
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {
    double bc[3] = {c[0] - b[0], c[1] - b[1], c[2] - b[2]};
    set(b, clip01(d4 - d3, (d4 - d3) + (d5 - d6)), bc);
    return 6;
  }
  const double denom = va + vb + vc, v = vb / denom, w = vc / denom;
  for (int k = 0; k < 3; ++k) q[k] = a[k] + v * ab[k] + w * ac[k];
  if (!(std::isfinite(q[0]) && std::isfinite(q[1]) && std::isfinite(q[2]))) {
    set(a, 0.0, ab);
    return 1;
  }
  return 0;
}

void closest_near(int m, const double* p, const std::int64_t* hint, const double* tri, const double* centroids,
                  const double* bounds, const std::int64_t* indptr, const std::int64_t* indices, double reach,
                  std::uint8_t* served, double* q, double* d, std::int64_t* face, std::int64_t* region) {
  for (int i = 0; i < m; ++i) {
    const double* pi = p + 3 * i;
    const std::int64_t h = hint[i];
    double qh[3];
    const double* t = tri + 9 * h;
    closest_point_triangle(pi, t, t + 3, t + 6, qh);
    const double dh = distance3(pi, qh);
    served[i] = 2.0 * dh <= reach * (1 - 1e-9);
    if (!served[i]) continue;
    double best = INFINITY;
    std::int64_t bf = -1, br = 0;
    double bq[3] = {0.0, 0.0, 0.0};
    for (std::int64_t s = indptr[h]; s < indptr[h + 1]; ++s) {
      const std::int64_t f = indices[s];
      // a triangle whose bounding sphere is farther than dh cannot be (as) close
      const double r = dh * (1 + 1e-9) + bounds[f];
      const double g[3] = {pi[0] - centroids[3 * f], pi[1] - centroids[3 * f + 1], pi[2] - centroids[3 * f + 2]};
      if (!(dot3(g, g) <= r * r)) continue;
      double qf[3];
      const double* tf = tri + 9 * f;
      const int reg = closest_point_triangle(pi, tf, tf + 3, tf + 6, qf);
      const double df = distance3(pi, qf);
      if (df < best || (df == best && f < bf)) {
        best = df;
        bf = f;
        br = reg;
        bq[0] = qf[0], bq[1] = qf[1], bq[2] = qf[2];
      }
    }
    d[i] = best;
    face[i] = bf;
    region[i] = br;
    for (int k = 0; k < 3; ++k) q[3 * i + k] = bq[k];
  }
}

}  // namespace pneuform
