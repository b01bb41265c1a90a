// Bindings of the closest-point kernels (cpp/geometry/closest.hpp).
#include <cstdint>

#include "bindings/common.hpp"
#include "geometry/closest.hpp"

namespace pneuform_bindings {

namespace {
using Rows = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Index = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;

void check_points(const Rows& a, py::ssize_t n, const char* name) {
  require(a.ndim() == 2 && a.shape(1) == 3 && (n < 0 || a.shape(0) == n),
          std::string(name) + " must have shape (" + (n < 0 ? std::string("k") : std::to_string(n)) + ", 3)");
}
}  // namespace

void bind_geometry(py::module_& m) {
  m.def(
      "closest_point_triangles",
      [](const Rows& p, const Rows& a, const Rows& b, const Rows& c) {
        check_points(p, -1, "p");
        const py::ssize_t k = p.shape(0);
        check_points(a, k, "a");
        check_points(b, k, "b");
        check_points(c, k, "c");
        py::array_t<double> out({k, py::ssize_t(3)});
        py::array_t<std::int64_t> region(k);
        double* o = out.mutable_data();
        std::int64_t* r = region.mutable_data();
        const double *pp = p.data(), *pa = a.data(), *pb = b.data(), *pc = c.data();
        {
          py::gil_scoped_release release;
          for (py::ssize_t i = 0; i < k; ++i)
            closest_point_triangle(pp + 3 * i, pa + 3 * i, pb + 3 * i, pc + 3 * i, o + 3 * i, r[i]);
        }
        return py::make_tuple(out, region);
      },
      py::arg("p"), py::arg("a"), py::arg("b"), py::arg("c"),
      "Closest points (k, 3) on the triangles (a, b, c) to the points p (all (k, 3), row-wise) and the region of "
      "each (0 interior, 1/2/3 vertex a/b/c, 4/5/6 edge ab/ac/bc).");
  m.def(
      "closest_near",
      [](const Rows& p, const Index& hint, const Index& indptr, const Index& indices, const Rows& a, const Rows& b,
         const Rows& c, const Rows& centroids, py::array_t<double, py::array::c_style | py::array::forcecast> bounds,
         double reach) {
        check_points(p, -1, "p");
        const py::ssize_t m = p.shape(0), nt = a.shape(0);
        check_points(a, -1, "a");
        check_points(b, nt, "b");
        check_points(c, nt, "c");
        check_points(centroids, nt, "centroids");
        require(bounds.ndim() == 1 && bounds.shape(0) == nt, "bounds must have one value per triangle");
        require(hint.ndim() == 1 && hint.shape(0) == m, "hint must have one triangle per point");
        require(indptr.ndim() == 1 && indptr.shape(0) == nt + 1, "indptr must have one entry per triangle and one more");
        const std::int64_t* h = hint.data();
        const std::int64_t* ip = indptr.data();
        auto in_range = [nt](const std::int64_t* v, py::ssize_t n) {
          bool ok = true;
          for (py::ssize_t i = 0; i < n; ++i) ok &= v[i] >= 0 && v[i] < nt;
          return ok;
        };
        require(in_range(h, m), "hint: a triangle index out of range");
        require(ip[0] == 0 && ip[nt] == indices.shape(0), "indices must have indptr[-1] entries");
        const std::int64_t* ix = indices.data();
        require(in_range(ix, indices.shape(0)), "indices: a triangle index out of range");
        py::array_t<std::uint8_t> served(m);
        py::array_t<double> out({m, py::ssize_t(3)});
        py::array_t<double> dist(m);
        py::array_t<std::int64_t> face(m), region(m);
        {
          py::gil_scoped_release release;
          closest_near(int(m), p.data(), h, ip, ix, a.data(), b.data(), c.data(), centroids.data(), bounds.data(), reach,
                       served.mutable_data(), out.mutable_data(), dist.mutable_data(), face.mutable_data(),
                       region.mutable_data());
        }
        return py::make_tuple(served, out, dist, face, region);
      },
      py::arg("p"), py::arg("hint"), py::arg("indptr"), py::arg("indices"), py::arg("a"), py::arg("b"), py::arg("c"),
      py::arg("centroids"), py::arg("bounds"), py::arg("reach"),
      "The fast path of repeated closest-point queries (cpp/geometry/closest.hpp): (served (m,) uint8, closest "
      "points (m, 3), distances (m,), triangles (m,), regions (m,)); only the rows of served points are set.");
}

}  // namespace pneuform_bindings
