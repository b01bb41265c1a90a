#include "geometry/closest.hpp"

#include <cmath>

namespace pneuform {

namespace {
// The summation orders of numpy's einsum("ij,ij->i") and norm(axis=1) for rows of 3, which the
// kernels had before they were C++: the same roundings, the same closest points and distances.
inline double dot3(const double* u, const double* v) { return (u[0] * v[0] + u[2] * v[2]) + u[1] * v[1]; }
inline double norm3(const double* u, const double* v) {  // |u - v|
  const double a = u[0] - v[0], b = u[1] - v[1], c = u[2] - v[2];
  return std::sqrt((a * a + b * b) + c * c);
}
// x / y clipped to [0, 1], 0 when y = 0
inline double ratio(double x, double y) {
  const double r = y != 0.0 ? x / y : 0.0;
  return r < 0.0 ? 0.0 : (r > 1.0 ? 1.0 : r);
}
}  // namespace

void closest_point_triangle(const double* p, const double* a, const double* b, const double* c, double* out,
                            std::int64_t& region) {
  double ab[3], ac[3], ap[3], bp[3], cp[3];
  for (int k = 0; k < 3; ++k) {
    ab[k] = b[k] - a[k];
    ac[k] = c[k] - a[k];
    ap[k] = p[k] - a[k];
    bp[k] = p[k] - b[k];
    cp[k] = p[k] - c[k];
  }
  const double d1 = dot3(ab, ap), d2 = dot3(ac, ap), d3 = dot3(ab, bp), d4 = dot3(ac, bp), d5 = dot3(ab, cp),
               d6 = dot3(ac, cp);
  const double va = d3 * d6 - d5 * d4, vb = d5 * d2 - d1 * d6, vc = d1 * d4 - d3 * d2;
  auto put = [&](const double* base, const double* dir, double t, std::int64_t code) {
    for (int k = 0; k < 3; ++k) out[k] = base[k] + t * dir[k];
    region = code;
  };
  if (d1 <= 0.0 && d2 <= 0.0) return put(a, ab, 0.0, 1);
  if (d3 >= 0.0 && d4 <= d3) return put(b, ab, 0.0, 2);
  if (d6 >= 0.0 && d5 <= d6) return put(c, ab, 0.0, 3);
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return put(a, ab, ratio(d1, d1 - d3), 4);
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return put(a, ac, ratio(d2, d2 - d6), 5);
  if (va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0) {
    const double bc[3] = {c[0] - b[0], c[1] - b[1], c[2] - b[2]};
    return put(b, bc, ratio(d4 - d3, (d4 - d3) + (d5 - d6)), 6);
  }
  const double denom = va + vb + vc, v = vb / denom, w = vc / denom;  // barycentric (1 - v - w, v, w)
  for (int k = 0; k < 3; ++k) out[k] = a[k] + v * ab[k] + w * ac[k];
  region = 0;
  if (!(std::isfinite(out[0]) && std::isfinite(out[1]) && std::isfinite(out[2]))) put(a, ab, 0.0, 1);
}

void closest_near(int m, const double* P, const std::int64_t* hint, const std::int64_t* indptr,
                  const std::int64_t* indices, const double* A, const double* B, const double* C,
                  const double* centroids, const double* bounds, double reach, std::uint8_t* served, double* out,
                  double* dist, std::int64_t* face, std::int64_t* region) {
  double q[3];
  std::int64_t rq;
  for (int i = 0; i < m; ++i) {
    const double* p = P + 3 * i;
    const std::int64_t h = hint[i];
    closest_point_triangle(p, A + 3 * h, B + 3 * h, C + 3 * h, q, rq);
    const double dh = norm3(q, p);
    served[i] = 2.0 * dh <= reach * (1.0 - 1e-9);
    if (!served[i]) continue;
    double best = INFINITY;
    std::int64_t bf = -1;
    for (std::int64_t j = indptr[h]; j < indptr[h + 1]; ++j) {
      const std::int64_t t = indices[j];
      const double* g = centroids + 3 * t;
      const double gap[3] = {p[0] - g[0], p[1] - g[1], p[2] - g[2]};
      const double gap2 = dot3(gap, gap);
      const double r = dh * (1.0 + 1e-9) + bounds[t];  // a triangle whose bounding sphere is farther cannot be as close
      if (!(gap2 <= r * r)) continue;
      closest_point_triangle(p, A + 3 * t, B + 3 * t, C + 3 * t, q, rq);
      const double d = norm3(q, p);
      if (d < best || (d == best && t < bf)) {
        best = d;
        bf = t;
        for (int k = 0; k < 3; ++k) out[3 * i + k] = q[k];
        region[i] = rq;
      }
    }
    dist[i] = best;
    face[i] = bf;
  }
}

}  // namespace pneuform
