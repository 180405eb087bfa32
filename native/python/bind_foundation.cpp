#include <pybind11/pybind11.h>

#include <chrono>

#include "reenact/selftest.hpp"

namespace py = pybind11;

namespace {

// Busy-waits for `seconds` of wall time doing arithmetic the compiler cannot drop; returns the
// loop count. Test support only: the GIL test measures a Python thread's progress against it.
double spin(double seconds) {
  using clock = std::chrono::steady_clock;
  const auto end = clock::now() + std::chrono::duration<double>(seconds);
  volatile double x = 0.0;
  double n = 0.0;
  while (clock::now() < end) {
    for (int i = 0; i < 1000; ++i) x = x * 0.999999 + 1.0;
    n += 1.0;
  }
  return n;
}

}  // namespace

void wrap_foundation(py::module_& m) {
  m.def("selftest_residual", &reenact::selftest_residual,
        "Eigen solve + OpenCV blur check; ~0 when the native core works.");
  m.def("build_info", &reenact::build_info);
  // Test support (addon/tests/test_track.py): the same busy loop with the GIL held and released,
  // so the GIL test is seen to tell the two apart before it judges track().
  m.def("_spin_holding_gil", [](double seconds) { return spin(seconds); }, py::arg("seconds"),
        "Test support: busy loop in C++ for `seconds`, keeping the GIL.");
  m.def(
      "_spin_releasing_gil",
      [](double seconds) {
        py::gil_scoped_release release;
        return spin(seconds);
      },
      py::arg("seconds"), "Test support: busy loop in C++ for `seconds`, with the GIL released.");
}
