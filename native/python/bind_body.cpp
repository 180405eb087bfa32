#include <pybind11/pybind11.h>

namespace py = pybind11;

// Filled in by the body area.
void wrap_body(py::module_& m) { (void)m; }
