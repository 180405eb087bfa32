// Python face of the visibility layer (visibility.hpp): surface samples, visible points, the z-buffer.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "args.hpp"
#include <algorithm>
#include <limits>

#include "reenact/visibility.hpp"

namespace py = pybind11;
using namespace reenact;
using namespace reenact_py;

namespace {

py::dict samples_dict(const std::vector<SurfaceSample>& v) {
  const py::ssize_t n = static_cast<py::ssize_t>(v.size());
  py::array_t<int> seg(n);
  py::array_t<double> p({n, py::ssize_t(3)}), nn({n, py::ssize_t(3)});
  auto rs = seg.mutable_unchecked<1>();
  auto rp = p.mutable_unchecked<2>();
  auto rn = nn.mutable_unchecked<2>();
  for (py::ssize_t i = 0; i < n; ++i) {
    rs(i) = v[i].segment;
    for (int a = 0; a < 3; ++a) {
      rp(i, a) = v[i].p_segment[a];
      rn(i, a) = v[i].n_segment[a];
    }
  }
  py::dict d;
  d["segments"] = seg;
  d["p_segment"] = p;
  d["normals"] = nn;
  return d;
}

}  // namespace

void wrap_visibility(py::module_& m) {
  m.def("sample_surface",
        [](const Model& mo, const Pose& p, const Camera& c, double ppp) {
          if (!(ppp > 0)) throw py::value_error("argument 'points_per_pixel' must be > 0");
          const Data d = evaluated(mo, p);
          std::vector<SurfaceSample> out;
          sample_surface(mo, d, c, ppp, out);
          return samples_dict(out);
        },
        py::arg("model"), py::arg("pose"), py::arg("camera"), py::arg("points_per_pixel") = 1.0,
        "points over the solids, about points_per_pixel per pixel of projected area: "
        "dict(segments (N,), p_segment (N,3), normals (N,3)) in segment frames");
  m.def("visible_points",
        [](const Model& mo, const Pose& p, const Camera& c, double ppp, double depth_tolerance, int silhouette_margin,
           double depth_jump, double grazing_cos, bool drop_silhouette) {
          if (!(ppp > 0)) throw py::value_error("argument 'points_per_pixel' must be > 0");
          if (!(depth_tolerance >= 0) || !std::isfinite(depth_tolerance))
            throw py::value_error("argument 'depth_tolerance' must be finite and >= 0");
          if (!(depth_jump >= 0) || !std::isfinite(depth_jump))
            throw py::value_error("argument 'depth_jump' must be finite and >= 0");
          check_finite(grazing_cos, "grazing_cos");
          if (silhouette_margin < 0 || silhouette_margin > 64)
            throw py::value_error("argument 'silhouette_margin' must be 0..64 pixels");
          const Data d = evaluated(mo, p);
          std::vector<SurfaceSample> samples;
          sample_surface(mo, d, c, ppp, samples);
          BodyRaster raster(mo);
          std::vector<VisiblePoint> vis;
          {
            py::gil_scoped_release release;
            raster.render(mo, d, c);
            VisibilityOptions o;
            o.depth_tolerance = depth_tolerance;
            o.silhouette_margin = silhouette_margin;
            o.depth_jump = depth_jump;
            o.grazing_cos = grazing_cos;
            o.drop_silhouette = drop_silhouette;
            visible_points(mo, d, c, samples, raster, o, vis);
          }
          const py::ssize_t n = static_cast<py::ssize_t>(vis.size());
          py::array_t<int> seg(n);
          py::array_t<double> ps({n, py::ssize_t(3)}), pw({n, py::ssize_t(3)}), px({n, py::ssize_t(2)}), dep(n);
          py::array_t<bool> sil(n);
          auto a = seg.mutable_unchecked<1>();
          auto b = ps.mutable_unchecked<2>();
          auto e = pw.mutable_unchecked<2>();
          auto f = px.mutable_unchecked<2>();
          auto g = dep.mutable_unchecked<1>();
          auto h = sil.mutable_unchecked<1>();
          for (py::ssize_t i = 0; i < n; ++i) {
            a(i) = vis[i].segment;
            for (int k = 0; k < 3; ++k) {
              b(i, k) = vis[i].p_segment[k];
              e(i, k) = vis[i].p_world[k];
            }
            f(i, 0) = vis[i].pixel.x();
            f(i, 1) = vis[i].pixel.y();
            g(i) = vis[i].depth;
            h(i) = vis[i].near_silhouette;
          }
          py::dict out;
          out["segments"] = seg;
          out["p_segment"] = ps;
          out["p_world"] = pw;
          out["pixels"] = px;
          out["depth"] = dep;
          out["near_silhouette"] = sil;
          return out;
        },
        py::arg("model"), py::arg("pose"), py::arg("camera"), py::arg("points_per_pixel") = 1.0,
        py::arg("depth_tolerance") = 0.01, py::arg("silhouette_margin") = 2, py::arg("depth_jump") = 0.05,
        py::arg("grazing_cos") = 0.15, py::arg("drop_silhouette") = false,
        "visible surface samples: dict(segments, p_segment, p_world, pixels, depth, near_silhouette)");
  m.def("render_labels",
        [](const Model& mo, const Pose& p, const Camera& c, bool with_surface) {
          const Data d = evaluated(mo, p);
          BodyRaster raster(mo);
          {
            py::gil_scoped_release release;
            raster.render(mo, d, c);
          }
          const py::ssize_t h = c.height, w = c.width;
          py::array_t<std::int16_t> label({h, w});
          py::array_t<float> depth({h, w});
          std::copy(raster.label().begin(), raster.label().end(), label.mutable_data());
          std::copy(raster.depth().begin(), raster.depth().end(), depth.mutable_data());
          if (!with_surface) return py::make_tuple(label, depth);
          py::array_t<float> surf({h, w, py::ssize_t(3)});
          float* out = surf.mutable_data();
          std::fill(out, out + h * w * 3, std::numeric_limits<float>::quiet_NaN());
          for (int y = raster.y0; y < raster.y1; ++y)
            for (int x = raster.x0; x < raster.x1; ++x) {
              int seg;
              Vec3 ps;
              double z;
              if (raster.surface_at(d, c, x, y, seg, ps, z))
                for (int k = 0; k < 3; ++k) out[(static_cast<py::ssize_t>(y) * w + x) * 3 + k] = static_cast<float>(ps[k]);
            }
          return py::make_tuple(label, depth, surf);
        },
        py::arg("model"), py::arg("pose"), py::arg("camera"), py::arg("with_surface") = false,
        "(label (h,w) int16 segment or -1, depth (h,w) float32 camera z or inf[, p_segment (h,w,3) float32, NaN "
        "on background]) from the z-buffer of the solids");
}
