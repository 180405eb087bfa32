// Argument checks shared by the bindings: numpy arrays of a given shape, finite, with a
// ValueError that names the argument ("argument 'p' must have shape (3,), got (4,)").
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <initializer_list>
#include <sstream>
#include <string>

#include "reenact/body.hpp"

namespace reenact_py {

namespace py = pybind11;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

inline std::string shape_str(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  if (a.ndim() == 1) s << ",";
  s << ")";
  return s.str();
}

// Checks ndim and the fixed sizes (-1 = any) and that every value is finite; returns the array.
// `expect` is the shape as the message shows it.
inline Array array_arg(const py::handle& obj, const std::string& name, std::initializer_list<py::ssize_t> shape,
                       const char* expect) {
  Array a;
  try {
    a = Array::ensure(obj);
  } catch (...) {
  }
  if (!a) throw py::value_error("argument '" + name + "' must be a float array of shape " + expect);
  bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
  py::ssize_t i = 0;
  for (py::ssize_t s : shape) {
    if (ok && s >= 0 && a.shape(i) != s) ok = false;
    ++i;
  }
  if (!ok) throw py::value_error("argument '" + name + "' must have shape " + expect + ", got " + shape_str(a));
  for (py::ssize_t k = 0; k < a.size(); ++k)
    if (!std::isfinite(a.data()[k])) throw py::value_error("argument '" + name + "' contains NaN or inf");
  return a;
}

inline reenact::Vec3 vec3_arg(const py::handle& obj, const std::string& name) {
  Array a = array_arg(obj, name, {3}, "(3,)");
  return reenact::Vec3(a.at(0), a.at(1), a.at(2));
}

}  // namespace reenact_py
