#include <pybind11/pybind11.h>

namespace py = pybind11;

// Filled in by the motion area.
void wrap_motion(py::module_& m) { (void)m; }
