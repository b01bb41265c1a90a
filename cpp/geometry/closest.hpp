// Closest points on triangles (Ericson's region test, Real-Time Collision Detection 5.1.5) and the
// near-query of discrete/surface.py (TriangleSurface._closest_near): for points close to the
// triangle they had before, the exact closest feature among that triangle's neighbours. The same
// arithmetic, region order and tie rule (smallest distance, then lowest triangle index) as the
// vectorised numpy code it replaces. Plain C++, no Python. SI units.
#pragma once
#include <cstdint>

namespace pneuform {

// Closest point q on triangle (a, b, c) to p; returns the region: 0 interior, 1/2/3 vertex a/b/c,
// 4/5/6 edge ab/ac/bc (a degenerate triangle without a finite projection: vertex a).
int closest_point_triangle(const double p[3], const double a[3], const double b[3], const double c[3], double q[3]);

// Distance |p - q| of a point to its projection q.
double distance3(const double p[3], const double q[3]);

// For each of the m points p (m x 3, row-major) with its last triangle hint[i]: served[i] = 1 when
// twice its distance to hint[i] is within reach (1 - 1e-9); then the closest point q (m x 3), its
// distance d, triangle face and region among the neighbours indices[indptr[h] .. indptr[h + 1])
// of h = hint[i] whose bounding sphere (centroids, bounds) comes within that distance.
// tri: (t x 9) row-major corner coordinates a, b, c of each triangle.
void closest_near(int m, const double* p, const std::int64_t* hint, const double* tri, const double* centroids,
                  const double* bounds, const std::int64_t* indptr, const std::int64_t* indices, double reach,
                  std::uint8_t* served, double* q, double* d, std::int64_t* face, std::int64_t* region);

}  // namespace pneuform
