// Python face of the 2D alignment (align.hpp): named 2D joints at one frame -> a pose.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "args.hpp"
#include <cmath>

#include "reenact/align.hpp"

namespace py = pybind11;
using namespace reenact;
using namespace reenact_py;

void wrap_align(py::module_& m) {
  m.def("align_2d",
        [](const Model& model, const Camera& camera, const py::object& start, const py::dict& joints,
           const py::object& weights, double prior_weight, int iterations, bool fix_root_translation) {
          const Pose p0 = pose_arg(model, start, "start");
          std::vector<JointObservation> obs;
          std::vector<std::string> names;
          for (auto kv : joints) {
            const std::string name = kv.first.cast<std::string>();
            JointObservation o;
            const int l = model.landmark_index(name);
            if (l < 0) throw py::value_error("argument 'joints': the model has no joint named '" + name + "'");
            o.segment = model.landmarks[l].segment;
            o.p_segment = model.landmarks[l].p_segment;
            Array a = array_arg(kv.second, "joints['" + name + "']", {2}, "(2,)");
            o.pixel = Eigen::Vector2d(a.at(0), a.at(1));
            if (!weights.is_none()) {
              py::dict w = weights.cast<py::dict>();
              if (w.contains(name.c_str())) o.weight = w[name.c_str()].cast<double>();
            }
            obs.push_back(o);
            names.push_back(name);
          }
          if (!(prior_weight >= 0) || !std::isfinite(prior_weight))
            throw py::value_error("argument 'prior_weight' must be finite and >= 0");
          if (iterations < 1) throw py::value_error("argument 'iterations' must be >= 1");
          AlignSettings s;
          s.prior_weight = prior_weight;
          s.iterations = iterations;
          s.fix_root_translation = fix_root_translation;
          AlignResult r;
          try {
            py::gil_scoped_release release;
            r = align_to_2d(model, camera, p0, obs, s);
          } catch (const std::invalid_argument& e) {
            throw py::value_error(e.what());
          }
          py::dict out;
          out["pose"] = r.pose;
          out["rms_px"] = r.rms_px;
          out["iterations"] = r.iterations;
          return out;
        },
        py::arg("model"), py::arg("camera"), py::arg("start"), py::arg("joints"), py::arg("weights") = py::none(),
        py::arg("prior_weight") = AlignSettings().prior_weight, py::arg("iterations") = 100,
        py::arg("fix_root_translation") = false,
        "3D pose from named 2D joints {landmark name: (x, y) pixel} at one frame, by Levenberg-Marquardt from "
        "`start` (Pose or (3+4n,) array). Returns {pose: Pose, rms_px, iterations}.");
}
