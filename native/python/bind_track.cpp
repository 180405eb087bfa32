#include <pybind11/pybind11.h>

namespace py = pybind11;

// Filled in by the track area.
void wrap_track(py::module_& m) { (void)m; }
