// Bindings of the closest points on triangles and the near-query (cpp/geometry/closest.hpp) of
// discrete/surface.py.
#include <cstdint>

#include "bindings/common.hpp"
#include "geometry/closest.hpp"

namespace pneuform_bindings {

using I64 = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;
using F64 = py::array_t<double, py::array::c_style | py::array::forcecast>;

void bind_geometry(py::module_& m) {
  m.def(
      "closest_point_triangles",
      [](F64 p, F64 a, F64 b, F64 c) {
        const py::ssize_t n = p.size() / 3;
        require(p.ndim() == 2 && p.shape(1) == 3, "closest_point_triangles: p must have shape (k, 3)");
        for (const F64* x : {&a, &b, &c})
          require(x->ndim() == 2 && x->shape(0) == n && x->shape(1) == 3,
                  "closest_point_triangles: a, b and c must have the shape of p");
        py::array_t<double> q({n, py::ssize_t(3)});
        py::array_t<double> d(n);
        py::array_t<std::int64_t> region(n);
        const double *P = p.data(), *A = a.data(), *B = b.data(), *C = c.data();
        double* Q = q.mutable_data();
        double* D = d.mutable_data();
        std::int64_t* R = region.mutable_data();
        {
          py::gil_scoped_release release;
          for (py::ssize_t i = 0; i < n; ++i) {
            R[i] = closest_point_triangle(P + 3 * i, A + 3 * i, B + 3 * i, C + 3 * i, Q + 3 * i);
            D[i] = distance3(P + 3 * i, Q + 3 * i);
          }
        }
        return py::make_tuple(q, d, region);
      },
      py::arg("p"), py::arg("a"), py::arg("b"), py::arg("c"),
      "Closest points q (k, 3) on the triangles (a, b, c) to the points p (all (k, 3), row-wise), their "
      "distances (k,) and regions (k,): 0 interior, 1/2/3 vertex a/b/c, 4/5/6 edge ab/ac/bc.");
  m.def(
      "closest_near",
      [](F64 p, I64 hint, F64 tri, F64 centroids, F64 bounds, I64 indptr, I64 indices, double reach) {
        const py::ssize_t n = p.size() / 3, t = bounds.size();
        require(p.ndim() == 2 && p.shape(1) == 3, "closest_near: p must have shape (m, 3)");
        require(hint.size() == n, "closest_near: hint must have one triangle per point");
        require(tri.size() == 9 * t && centroids.size() == 3 * t, "closest_near: tri (t, 9) and centroids (t, 3) of t triangles");
        require(indptr.size() == t + 1, "closest_near: indptr must have t + 1 entries");
        const std::int64_t* h = hint.data();
        const std::int64_t* ip = indptr.data();
        for (py::ssize_t i = 0; i < n; ++i) require(h[i] >= 0 && h[i] < t, "closest_near: a hint is not a triangle index");
        for (py::ssize_t i = 0; i < t; ++i)
          require(ip[i] >= 0 && ip[i] <= ip[i + 1] && ip[i + 1] <= indices.size(), "closest_near: indptr is not a CSR row pointer");
        const std::int64_t* ind = indices.data();
        for (py::ssize_t i = 0; i < indices.size(); ++i) require(ind[i] >= 0 && ind[i] < t, "closest_near: a neighbour is not a triangle index");
        py::array_t<bool> served(n);
        py::array_t<double> q({n, py::ssize_t(3)});
        py::array_t<double> d(n);
        py::array_t<std::int64_t> face(n), region(n);
        {
          py::gil_scoped_release release;
          closest_near(int(n), p.data(), h, tri.data(), centroids.data(), bounds.data(), ip, ind, reach,
                       reinterpret_cast<std::uint8_t*>(served.mutable_data()), q.mutable_data(), d.mutable_data(),
                       face.mutable_data(), region.mutable_data());
        }
        return py::make_tuple(served, q, d, face, region);
      },
      py::arg("p"), py::arg("hint"), py::arg("tri"), py::arg("centroids"), py::arg("bounds"), py::arg("indptr"),
      py::arg("indices"), py::arg("reach"),
      "Near-query of TriangleSurface (discrete/surface.py): (served, q, d, face, region) per point; q, d, face and "
      "region are defined where served.");
}

}  // namespace pneuform_bindings
