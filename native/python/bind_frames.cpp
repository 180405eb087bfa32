// Python face of the frames layer (frames.hpp): Clip, its grey frames and pyramid levels.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "args.hpp"
#include <cstring>

#include "reenact/frames.hpp"

namespace py = pybind11;
using namespace reenact;
using namespace reenact_py;

namespace {

ClipOptions clip_options(const py::handle& crop, double scale, int levels, int cache_frames, bool normalize,
                         bool foreground = false, int plate_frames = 60) {
  ClipOptions o;
  o.normalize = normalize;
  o.foreground = foreground;
  o.plate_frames = plate_frames;
  if (!crop.is_none()) {
    const std::vector<int> c = crop.cast<std::vector<int>>();
    if (c.size() != 4) throw py::value_error("argument 'crop' must be (x, y, width, height)");
    o.crop = cv::Rect(c[0], c[1], c[2], c[3]);
  }
  if (!(scale > 0)) throw py::value_error("argument 'scale' must be > 0");
  if (levels < 1) throw py::value_error("argument 'levels' must be >= 1");
  if (cache_frames < 2) throw py::value_error("argument 'cache_frames' must be >= 2");
  o.scale = scale;
  o.levels = levels;
  o.cache_frames = std::size_t(cache_frames);
  return o;
}

py::array_t<float> mat_to_numpy(const cv::Mat& m) {
  const int ch = m.channels();
  std::vector<py::ssize_t> shape = {m.rows, m.cols};
  if (ch > 1) shape.push_back(ch);
  py::array_t<float> out(shape);
  for (int y = 0; y < m.rows; ++y)
    std::memcpy(out.mutable_data() + std::size_t(y) * m.cols * ch, m.ptr<float>(y), sizeof(float) * m.cols * ch);
  return out;
}

}  // namespace

void wrap_frames(py::module_& m) {
  py::class_<Clip>(m, "Clip", py::module_local(),
                   "A film clip read by frame number (0-based): grey float frames, image pyramids with gradients, "
                   "decoded once and kept in a bounded cache. `path`: video file, image-sequence pattern "
                   "('img_%04d.png') or the first file of a numbered sequence.")
      .def(py::init([](const std::string& path, const py::object& crop, double scale, int levels, int cache_frames,
                       bool normalize, bool foreground, int plate_frames) {
             if (foreground && plate_frames < 3) throw py::value_error("argument 'plate_frames' must be >= 3");
             const ClipOptions o = clip_options(crop, scale, levels, cache_frames, normalize, foreground, plate_frames);
             py::gil_scoped_release release;  // a clean plate decodes plate_frames frames
             return new Clip(path, o);
           }),
           py::arg("path"), py::arg("crop") = py::none(), py::arg("scale") = 1.0, py::arg("levels") = 4,
           py::arg("cache_frames") = 48, py::arg("normalize") = true, py::arg("foreground") = false,
           py::arg("plate_frames") = 60,
           "foreground=True (a static camera): frames are the probability of showing something in front of the "
           "clean plate, the per-pixel median of plate_frames frames spread over the clip; for track(silhouette=...)")
      .def("plate", [](const Clip& c) {
             if (c.plate().empty()) throw py::value_error("the clip was not opened with foreground=True");
             return mat_to_numpy(c.plate());
           }, "the clean plate (grey float, output size) of a foreground clip")
      .def_property_readonly("path", &Clip::path)
      .def_property_readonly("frame_count", &Clip::frame_count)
      .def_property_readonly("width", &Clip::width)
      .def_property_readonly("height", &Clip::height)
      .def_property_readonly("fps", &Clip::fps)
      .def_property_readonly("decoded", &Clip::decoded, "frames decoded from the file so far")
      .def("__len__", &Clip::frame_count)
      .def("grey", [](Clip& c, int i) { return mat_to_numpy(c.grey(i)); }, py::arg("frame"),
           "(H, W) float32 after crop and scale: [0, 1], or mean 0.45 / spread 0.2 when normalize=True")
      .def("level", [](Clip& c, int i, int level) {
             auto p = c.frame(i);
             if (level < 0 || level >= int(p->levels.size()))
               throw py::value_error("argument 'level' must be in 0.." + std::to_string(p->levels.size() - 1));
             return mat_to_numpy(p->levels[level].data);
           }, py::arg("frame"), py::arg("level") = 0,
           "(H_l, W_l, 3) float32: intensity, E_X, E_Y of one pyramid level")
      .def("decode_all", [](Clip& c, int first, int last) {
             if (last < 0) last = c.frame_count() - 1;
             py::gil_scoped_release release;
             for (int i = first; i <= last; ++i) c.frame(i);
             return last - first + 1;
           }, py::arg("first") = 0, py::arg("last") = -1,
           "decode and build pyramids for a range (the decoding-speed baseline); returns the count");
}
