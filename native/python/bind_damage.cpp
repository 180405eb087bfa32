// Python face of the damage analysis: analyse_damage(clip, ...) -> dict of per-frame arrays, and
// the kept-frames view of a Clip (Clip.keep_frames) that bridging uses.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>

#include "reenact/damage.hpp"

namespace py = pybind11;
using namespace reenact;

namespace {

// One list of the options: the binding reads and reports them from it.
template <typename F>
void for_each_option(DamageOptions& o, F&& f) {
  f("level", o.level);
  f("shift_level", o.shift_level);
  f("flatten_sigma", o.flatten_sigma);
  f("duplicate_ratio", o.duplicate_ratio);
  f("duplicate_level", o.duplicate_level);
  f("duplicate_change", o.duplicate_change);
  f("duplicate_max_changed", o.duplicate_max_changed);
  f("motion_sigmas", o.motion_sigmas);
  f("blank_ratio", o.blank_ratio);
  f("blank_min_stddev", o.blank_min_stddev);
  f("ghost_ratio", o.ghost_ratio);
  f("ghost_min_mix", o.ghost_min_mix);
  f("ghost_min_change", o.ghost_min_change);
  f("splice_mads", o.splice_mads);
  f("splice_min", o.splice_min);
  f("flicker_tolerance", o.flicker_tolerance);
  f("jitter_window", o.jitter_window);
}

DamageOptions options_arg(const py::object& obj) {
  DamageOptions o;
  if (obj.is_none()) return o;
  py::dict d = obj.cast<py::dict>();
  std::size_t used = 0;
  for_each_option(o, [&](const char* name, auto& field) {
    if (!d.contains(name)) return;
    ++used;
    try {
      field = d[name].cast<std::decay_t<decltype(field)>>();
    } catch (const py::cast_error&) {
      throw py::value_error(std::string("damage option '") + name + "' has the wrong type");
    }
  });
  if (used != d.size()) {
    for (auto kv : d) {
      const std::string k = py::str(kv.first);
      bool known = false;
      for_each_option(o, [&](const char* name, auto&) { known = known || k == name; });
      if (!known) throw py::value_error("unknown damage option '" + k + "'");
    }
  }
  return o;
}

py::dict options_dict(DamageOptions o) {
  py::dict d;
  for_each_option(o, [&](const char* name, auto& field) { d[name] = field; });
  return d;
}

py::dict report_dict(const DamageReport& r, const DamageOptions& o) {
  const py::ssize_t n = py::ssize_t(r.frames.size());
  py::array_t<int> frame(n), dup(n);
  py::array_t<double> shift({n, py::ssize_t(2)}), offset({n, py::ssize_t(2)});
  py::array_t<bool> blank(n), ghost(n), splice(n), foreign(n), flicker(n);
  py::array_t<double> mix(n), gain(n), contrast(n), same(n), motion(n), changed(n), dis(n), mean(n), sd(n);
  for (py::ssize_t k = 0; k < n; ++k) {
    const FrameDamage& f = r.frames[std::size_t(k)];
    frame.mutable_at(k) = f.frame;
    dup.mutable_at(k) = f.duplicate_of;
    shift.mutable_at(k, 0) = f.shift_px.x();
    shift.mutable_at(k, 1) = f.shift_px.y();
    offset.mutable_at(k, 0) = f.offset_px.x();
    offset.mutable_at(k, 1) = f.offset_px.y();
    blank.mutable_at(k) = f.blank;
    ghost.mutable_at(k) = f.ghost;
    splice.mutable_at(k) = f.splice;
    foreign.mutable_at(k) = f.foreign;
    flicker.mutable_at(k) = f.flicker;
    mix.mutable_at(k) = f.ghost_mix;
    gain.mutable_at(k) = f.gain;
    contrast.mutable_at(k) = f.contrast;
    same.mutable_at(k) = f.sameness;
    motion.mutable_at(k) = f.motion;
    changed.mutable_at(k) = f.changed;
    dis.mutable_at(k) = f.dissimilarity;
    mean.mutable_at(k) = f.raw_mean;
    sd.mutable_at(k) = f.raw_stddev;
  }
  py::dict d;
  d["first"] = r.first;
  d["last"] = r.last;
  d["frame"] = frame;
  d["duplicate_of"] = dup;
  d["shift_px"] = shift;
  d["offset_px"] = offset;
  d["blank"] = blank;
  d["ghost"] = ghost;
  d["ghost_mix"] = mix;
  d["splice"] = splice;
  d["foreign"] = foreign;
  d["gain"] = gain;
  d["contrast"] = contrast;
  d["flicker"] = flicker;
  d["sameness"] = same;
  d["motion"] = motion;
  d["changed"] = changed;
  d["dissimilarity"] = dis;
  d["raw_mean"] = mean;
  d["raw_stddev"] = sd;
  d["noise_floor"] = r.noise_floor;
  d["median_dissimilarity"] = r.median_dissimilarity;
  d["mad_dissimilarity"] = r.mad_dissimilarity;
  d["median_stddev"] = r.median_stddev;
  d["level"] = r.level;
  d["shift_level"] = r.shift_level;
  d["seconds"] = r.seconds;
  d["options"] = options_dict(o);
  return d;
}

}  // namespace

void wrap_damage(py::module_& m) {
  m.def("default_damage_options", []() { return options_dict(DamageOptions()); },
        "the damage analysis' options with their defaults (keys accepted by analyse_damage(options=...))");
  m.def("analyse_damage",
        [](Clip& clip, int first, int last, const py::object& options) {
          const DamageOptions o = options_arg(options);
          DamageReport r;
          {
            py::gil_scoped_release release;
            r = analyse_damage(clip, first, last, o);
          }
          return report_dict(r, o);
        },
        py::arg("clip"), py::arg("first") = 0, py::arg("last") = -1, py::arg("options") = py::none(),
        "Old-film damage of clip frames first..last (0-based, inclusive; last=-1: to the end): a dict of "
        "per-frame arrays (frame, duplicate_of, shift_px (N, 2), offset_px (N, 2), blank, ghost, ghost_mix, "
        "splice, foreign, gain, contrast, flicker, sameness, motion, changed, dissimilarity, raw_mean, raw_stddev) and "
        "the clip-wide floors.");

  // Methods of the Clip class registered by wrap_track: the kept-frames view.
  py::object cls = m.attr("Clip");
  cls.attr("keep_frames") = py::cpp_function(
      [](Clip& c, const std::vector<int>& frames) { c.keep_frames(frames); }, py::is_method(cls), py::arg("frames"),
      "present only these video frames (0-based, increasing) as frames 0..len-1; [] presents all again");
  cls.attr("kept_frames") = py::cpp_function([](const Clip& c) { return c.kept_frames(); }, py::is_method(cls),
                                             "the video frames the clip presents ([]: all)");
  cls.attr("video_frame") = py::cpp_function([](const Clip& c, int i) { return c.video_frame(i); },
                                             py::is_method(cls), py::arg("frame"),
                                             "video frame (0-based) shown as this clip frame");
  cls.attr("raw_stats") = py::cpp_function(
      [](Clip& c, int i) {
        const Clip::RawStats s = c.raw_stats(i);
        return py::make_tuple(s.mean, s.stddev);
      },
      py::is_method(cls), py::arg("frame"), "(mean, spread) of the frame before normalisation, in [0, 1]");
}
