#include <pybind11/pybind11.h>

#include "reenact/selftest.hpp"

namespace py = pybind11;

void wrap_foundation(py::module_& m) {
  m.def("selftest_residual", &reenact::selftest_residual,
        "Eigen solve + OpenCV blur check; ~0 when the native core works.");
  m.def("build_info", &reenact::build_info);
}
