// Closest points on triangles (Ericson, Real-Time Collision Detection, 5.1.5), one point and one
// triangle at a time, and the nearest of a list of candidate triangles per point. Plain C++, no
// Python: the kernels of compas_pneuform.discrete.surface, with the roundings of the numpy code
// they replaced (closest.cpp; compiled without fused multiply-adds, CMakeLists.txt).
#pragma once
#include <cstdint>

namespace pneuform {

// Closest point `out` (3) on the triangle (a, b, c) to `p` (each 3 doubles); `region` names the
// feature that holds it: 0 interior, 1/2/3 vertex a/b/c, 4/5/6 edge ab/ac/bc. The tests run in
// that order (vertices, then edges, else the interior); a degenerate triangle whose interior
// formula is not finite gives vertex a.
void closest_point_triangle(const double* p, const double* a, const double* b, const double* c, double* out,
                            std::int64_t& region);

// The fast path of repeated queries: point i (of m, rows of P) is served when it lies within
// reach / 2 of its hint triangle (distance d_i); then every triangle closer than d_i is among the
// neighbours of the hint (CSR: indptr, indices) whose bounding sphere (centroid, radius bound)
// comes within d_i, and the closest of those is taken (the smallest distance, of equal ones the
// lowest triangle index). A, B, C: (nt, 3) row-major corners. Writes served[i] (0/1) and, for served
// points, out (3 per point), dist, face and region.
void closest_near(int m, const double* P, const std::int64_t* hint, const std::int64_t* indptr,
                  const std::int64_t* indices, const double* A, const double* B, const double* C,
                  const double* centroids, const double* bounds, double reach, std::uint8_t* served, double* out,
                  double* dist, std::int64_t* face, std::int64_t* region);

}  // namespace pneuform
