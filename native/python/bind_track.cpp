// Python face of the tracker: Clip (frames), track (per-frame estimate + keyframe and scene
// constraints + 2D joint tracks), align_2d (2D joints -> pose), interpolate_keyframes (the
// no-image baseline). numpy in and out; bad shapes or NaN -> ValueError naming the argument.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <optional>
#include <sstream>

#include "args.hpp"
#include "reenact/align.hpp"
#include "reenact/frames.hpp"
#include "reenact/keyframe.hpp"
#include "reenact/track.hpp"

namespace py = pybind11;
using namespace reenact;

namespace {

using reenact_py::Array;
using reenact_py::array_arg;
using reenact_py::shape_str;
using reenact_py::vec3_arg;

int segment_arg(const Model& m, const py::handle& obj, const std::string& name) {
  if (py::isinstance<py::str>(obj)) {
    const std::string s = obj.cast<std::string>();
    const int k = m.segment_index(s);
    if (k < 0) throw py::value_error("argument '" + name + "': no segment named '" + s + "'");
    return k;
  }
  const int k = obj.cast<int>();
  if (k < 0 || k >= int(m.size())) throw py::value_error("argument '" + name + "': segment index out of range");
  return k;
}

// A model point: a landmark name ("left_wrist"), or (segment, p_segment).
void point_arg(const Model& m, const py::handle& obj, const std::string& name, int& seg, Vec3& p) {
  if (py::isinstance<py::str>(obj)) {
    const std::string s = obj.cast<std::string>();
    const int l = m.landmark_index(s);
    if (l >= 0) {
      seg = m.landmarks[l].segment;
      p = m.landmarks[l].p_segment;
      return;
    }
    const int k = m.segment_index(s);
    if (k < 0) throw py::value_error("argument '" + name + "': no landmark or segment named '" + s + "'");
    seg = k;
    p = Vec3::Zero();
    return;
  }
  py::sequence t = obj.cast<py::sequence>();
  if (t.size() != 2) throw py::value_error("argument '" + name + "' must be a landmark name or (segment, point (3,))");
  seg = segment_arg(m, t[0], name);
  p = vec3_arg(t[1], name);
}

Pose pose_arg(const Model& m, const py::handle& obj, const std::string& name) {
  Pose p;
  if (py::isinstance<Pose>(obj)) {
    p = obj.cast<Pose>();
  } else {
    Array a = array_arg(obj, name, {py::ssize_t(3 + 4 * m.size())}, "(3 + 4 n,) = [t, wxyz per segment]");
    p.root_translation = Vec3(a.at(0), a.at(1), a.at(2));
    for (std::size_t k = 0; k < m.size(); ++k) {
      Quat q(a.at(3 + 4 * k), a.at(4 + 4 * k), a.at(5 + 4 * k), a.at(6 + 4 * k));
      if (!(q.norm() > 1e-9)) throw py::value_error("argument '" + name + "': quaternion " + std::to_string(k) + " is zero");
      p.rotations.push_back(q.normalized());
    }
  }
  if (p.rotations.size() != m.size())
    throw py::value_error("argument '" + name + "' has " + std::to_string(p.rotations.size()) + " rotations, model has " +
                          std::to_string(m.size()) + " segments");
  return p;
}

py::array_t<double> poses_array(const std::vector<Pose>& poses, std::size_t n) {
  py::array_t<double> out({py::ssize_t(poses.size()), py::ssize_t(3 + 4 * n)});
  auto a = out.mutable_unchecked<2>();
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const Pose& p = poses[i];
    for (int c = 0; c < 3; ++c) a(i, c) = p.root_translation[c];
    for (std::size_t k = 0; k < n; ++k) {
      const Quat& q = p.rotations[k];
      a(i, 3 + 4 * k) = q.w();
      a(i, 4 + 4 * k) = q.x();
      a(i, 5 + 4 * k) = q.y();
      a(i, 6 + 4 * k) = q.z();
    }
  }
  return out;
}

// Settings from a dict of field names; unknown names are an error (typos must not pass silently).
TrackSettings settings_arg(const py::handle& obj) {
  TrackSettings s;
  if (obj.is_none()) return s;
  py::dict d = obj.cast<py::dict>();
  for (auto item : d) {
    const std::string k = item.first.cast<std::string>();
    const py::handle v = item.second;
    auto num = [&]() {
      const double x = v.cast<double>();
      if (!std::isfinite(x)) throw py::value_error("settings['" + k + "'] is not finite");
      return x;
    };
    if (k == "mode") {
      std::string m = v.cast<std::string>();
      for (auto& c : m) c = char(std::tolower(c));
      if (m == "full") s.mode = KeyframeMode::Full;
      else if (m == "paper") s.mode = KeyframeMode::Paper;
      else throw py::value_error("settings['mode'] must be 'full' or 'paper', got '" + m + "'");
    } else if (k == "pyramid_levels") s.pyramid_levels = int(num());
    else if (k == "iterations") s.iterations = int(num());
    else if (k == "max_points") s.max_points = int(num());
    else if (k == "points_per_pixel") s.points_per_pixel = num();
    else if (k == "raster_width") s.raster_width = int(num());
    else if (k == "min_gradient") s.min_gradient = num();
    else if (k == "min_facing") s.min_facing = num();
    else if (k == "robust_scale") s.robust_scale = num();
    else if (k == "robust_floor") s.robust_floor = num();
    else if (k == "prior_weight") s.prior_weight = num();
    else if (k == "damping") s.damping = num();
    else if (k == "velocity_decay") s.velocity_decay = num();
    else if (k == "full_iterations") s.full_iterations = int(num());
    else if (k == "full_level") s.full_level = int(num());
    else if (k == "full_coarse_levels") s.full_coarse_levels = int(num());
    else if (k == "interval_start") {
      std::string m = v.cast<std::string>();
      for (auto& c : m) c = char(std::tolower(c));
      if (m == "track") s.interval_start = IntervalStart::Track;
      else if (m == "interpolate") s.interval_start = IntervalStart::Interpolate;
      else if (m == "auto") s.interval_start = IntervalStart::Auto;
      else throw py::value_error("settings['interval_start'] must be 'track', 'interpolate' or 'auto', got '" + m + "'");
    }
    else if (k == "init_level") s.init_level = int(num());
    else if (k == "init_iterations") s.init_iterations = int(num());
    else if (k == "smoothness") s.smoothness = num();
    else if (k == "anchor_weight") s.anchor_weight = num();
    else if (k == "keyframe_weight") s.keyframe_weight = num();
    else if (k == "paper_lambda") s.paper_lambda = num();
    else if (k == "joint_track_weight") s.joint_track_weight = num();
    else if (k == "silhouette_weight") s.silhouette_weight = num();
    else if (k == "silhouette_points") s.silhouette_points = int(num());
    else if (k == "joint_track_sigma") s.joint_track_sigma = num();
    else if (k == "divergence_factor") s.divergence_factor = num();
    else if (k == "max_root_step") s.max_root_step = num();
    else if (k == "max_joint_step") s.max_joint_step = num();
    else throw py::value_error("settings: unknown key '" + k + "'");
  }
  if (s.pyramid_levels < 1 || s.iterations < 1 || s.max_points < 8 || !(s.points_per_pixel > 0))
    throw py::value_error("settings: pyramid_levels and iterations must be >= 1, max_points >= 8, points_per_pixel > 0");
  return s;
}

py::dict settings_dict(const TrackSettings& s) {
  py::dict d;
  d["mode"] = s.mode == KeyframeMode::Full ? "full" : "paper";
  d["pyramid_levels"] = s.pyramid_levels;
  d["iterations"] = s.iterations;
  d["max_points"] = s.max_points;
  d["points_per_pixel"] = s.points_per_pixel;
  d["raster_width"] = s.raster_width;
  d["min_gradient"] = s.min_gradient;
  d["min_facing"] = s.min_facing;
  d["robust_scale"] = s.robust_scale;
  d["robust_floor"] = s.robust_floor;
  d["prior_weight"] = s.prior_weight;
  d["damping"] = s.damping;
  d["velocity_decay"] = s.velocity_decay;
  d["full_iterations"] = s.full_iterations;
  d["full_level"] = s.full_level;
  d["full_coarse_levels"] = s.full_coarse_levels;
  d["interval_start"] = s.interval_start == IntervalStart::Track       ? "track"
                        : s.interval_start == IntervalStart::Interpolate ? "interpolate"
                                                                         : "auto";
  d["init_level"] = s.init_level;
  d["init_iterations"] = s.init_iterations;
  d["smoothness"] = s.smoothness;
  d["anchor_weight"] = s.anchor_weight;
  d["keyframe_weight"] = s.keyframe_weight;
  d["paper_lambda"] = s.paper_lambda;
  d["joint_track_weight"] = s.joint_track_weight;
  d["silhouette_weight"] = s.silhouette_weight;
  d["silhouette_points"] = s.silhouette_points;
  d["joint_track_sigma"] = s.joint_track_sigma;
  d["divergence_factor"] = s.divergence_factor;
  d["max_root_step"] = s.max_root_step;
  d["max_joint_step"] = s.max_joint_step;
  return d;
}

std::vector<Camera> cameras_arg(const py::handle& obj) {
  std::vector<Camera> cams;
  if (py::isinstance<Camera>(obj)) {
    cams.push_back(obj.cast<Camera>());
  } else {
    for (const py::handle& c : obj.cast<py::sequence>()) {
      if (!py::isinstance<Camera>(c)) throw py::value_error("argument 'cameras' must be a Camera or a list of Cameras");
      cams.push_back(c.cast<Camera>());
    }
  }
  if (cams.empty()) throw py::value_error("argument 'cameras' is empty");
  for (std::size_t i = 0; i < cams.size(); ++i) {
    try {
      cams[i].validate();
    } catch (const std::invalid_argument& e) {
      throw py::value_error("argument 'cameras'[" + std::to_string(i) + "]: " + e.what());
    }
  }
  return cams;
}

SceneConstraint constraint_arg(const Model& m, const py::handle& obj, std::size_t index) {
  const std::string who = "scene_constraints[" + std::to_string(index) + "]";
  py::dict d = obj.cast<py::dict>();
  SceneConstraint c;
  c.name = d.contains("name") ? d["name"].cast<std::string>() : who;
  if (!d.contains("point")) throw py::value_error(who + ": needs 'point' (landmark name or (segment, (3,)))");
  point_arg(m, d["point"], who + "['point']", c.segment, c.p_segment);
  const std::string q = d.contains("quantity") ? d["quantity"].cast<std::string>() : "position";
  if (q == "position") c.quantity = SceneQuantity::Position;
  else if (q == "velocity") c.quantity = SceneQuantity::Velocity;
  else if (q == "acceleration") c.quantity = SceneQuantity::Acceleration;
  else throw py::value_error(who + "['quantity'] must be 'position', 'velocity' or 'acceleration'");
  if (d.contains("normal")) c.normal = vec3_arg(d["normal"], who + "['normal']");
  if (c.normal.norm() < 1e-9) throw py::value_error(who + "['normal'] is zero");
  c.normal.normalize();
  if (d.contains("offset")) c.offset = d["offset"].cast<double>();
  if (d.contains("frames") && !d["frames"].is_none()) {
    py::sequence f = d["frames"].cast<py::sequence>();
    if (f.size() != 2) throw py::value_error(who + "['frames'] must be (first, last)");
    c.first_frame = f[0].cast<int>();
    c.last_frame = f[1].cast<int>();
  }
  if (d.contains("weight")) c.weight = d["weight"].cast<double>();
  // Per-frame planes (moving surfaces): normals (F, 3) and offsets (F,) from frame `first`.
  if (d.contains("normals") || d.contains("offsets")) {
    if (!d.contains("normals") || !d.contains("offsets") || !d.contains("frames"))
      throw py::value_error(who + ": per-frame planes need 'normals' (F, 3), 'offsets' (F,) and 'frames'");
    Array N = array_arg(d["normals"], who + "['normals']", {-1, 3}, "(F, 3)");
    Array H = array_arg(d["offsets"], who + "['offsets']", {N.shape(0)}, "(F,) matching normals");
    const int first = c.first_frame;
    std::vector<Vec3> ns(N.shape(0));
    std::vector<double> hs(N.shape(0));
    for (py::ssize_t i = 0; i < N.shape(0); ++i) {
      ns[i] = Vec3(N.at(i, 0), N.at(i, 1), N.at(i, 2));
      hs[i] = H.at(i);
    }
    c.surface = [ns, hs, first](const Vec3&, int frame, Vec3& n, double& h) {
      const int i = std::clamp(frame - first, 0, int(ns.size()) - 1);
      n = ns[i];
      h = hs[i];
    };
  }
  try {
    validate(c, m);
  } catch (const std::invalid_argument& e) {
    throw py::value_error(who + ": " + e.what());
  }
  return c;
}

JointTrack2D joint_track_arg(const Model& m, const py::handle& obj, std::size_t index) {
  const std::string who = "joint_tracks[" + std::to_string(index) + "]";
  py::dict d = obj.cast<py::dict>();
  JointTrack2D t;
  if (!d.contains("point") || !d.contains("frames") || !d.contains("pixels"))
    throw py::value_error(who + ": needs 'point', 'frames' (K,) and 'pixels' (K, 2)");
  point_arg(m, d["point"], who + "['point']", t.segment, t.p_segment);
  const std::vector<int> frames = d["frames"].cast<std::vector<int>>();
  Array P = array_arg(d["pixels"], who + "['pixels']", {py::ssize_t(frames.size()), 2}, "(K, 2) matching frames");
  for (std::size_t i = 0; i < frames.size(); ++i) t.pixels[frames[i]] = Eigen::Vector2d(P.at(i, 0), P.at(i, 1));
  if (d.contains("weight")) t.weight = d["weight"].cast<double>();
  if (!(t.weight >= 0) || !std::isfinite(t.weight)) throw py::value_error(who + "['weight'] must be finite and >= 0");
  return t;
}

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

void wrap_track(py::module_& m) {
  py::class_<Clip>(m, "Clip",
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

  m.def("default_track_settings", []() { return settings_dict(TrackSettings()); },
        "the tracker's settings with their defaults (keys accepted by track(settings=...))");

  m.def("track",
        [](const Model& model, Clip& clip, const py::object& cameras, const py::dict& keyframes,
           const py::object& scene_constraints, const py::object& joint_tracks, const py::object& settings,
           int first_frame, int last_frame, const py::object& progress, const py::object& silhouette) {
          TrackInput in;
          in.model = &model;
          in.clip = &clip;
          if (!silhouette.is_none()) {
            if (!py::isinstance<Clip>(silhouette)) throw py::value_error("argument 'silhouette' must be a Clip");
            in.silhouette = &silhouette.cast<Clip&>();
          }
          in.cameras = cameras_arg(cameras);
          for (auto kv : keyframes) {
            const int f = kv.first.cast<int>();
            in.keyframes[f] = pose_arg(model, kv.second, "keyframes[" + std::to_string(f) + "]");
          }
          if (!scene_constraints.is_none()) {
            std::size_t i = 0;
            for (const py::handle& c : scene_constraints.cast<py::sequence>())
              in.scene_constraints.push_back(constraint_arg(model, c, i++));
          }
          if (!joint_tracks.is_none()) {
            std::size_t i = 0;
            for (const py::handle& t : joint_tracks.cast<py::sequence>()) in.joint_tracks.push_back(joint_track_arg(model, t, i++));
          }
          in.first_frame = first_frame;
          in.last_frame = last_frame;
          const TrackSettings s = settings_arg(settings);
          try {
            validate(in, s);
          } catch (const std::invalid_argument& e) {
            throw py::value_error(e.what());
          }
          // The callback runs with the GIL taken back; an exception in it cancels the run and is
          // raised once the native side has returned.
          std::optional<py::error_already_set> callback_error;
          ProgressFn fn;
          if (!progress.is_none()) {
            fn = [&](int frame, double residual) {
              py::gil_scoped_acquire gil;
              try {
                py::object r = progress(frame, residual);
                return r.is_none() || r.cast<bool>();
              } catch (py::error_already_set& e) {
                callback_error.emplace(std::move(e));
                return false;
              }
            };
          }
          TrackResult r;
          {
            py::gil_scoped_release release;
            r = track(in, s, fn);
          }
          if (callback_error) throw std::move(*callback_error);
          py::dict out;
          out["first_frame"] = r.first_frame;
          out["poses"] = poses_array(r.poses, model.size());
          py::array_t<bool> solved(py::ssize_t(r.solved.size()));
          for (std::size_t i = 0; i < r.solved.size(); ++i) solved.mutable_at(i) = r.solved[i] != 0;
          out["solved"] = solved;
          out["residual"] = VecX(r.residual);
          out["confidence"] = VecX(r.confidence);
          out["points"] = Eigen::VectorXi(r.points);
          out["frames_done"] = r.frames_done;
          out["status"] = status_name(r.status);
          out["error"] = r.error;
          out["warnings"] = r.warnings;
          return out;
        },
        py::arg("model"), py::arg("clip"), py::arg("cameras"), py::arg("keyframes"),
        py::arg("scene_constraints") = py::none(), py::arg("joint_tracks") = py::none(),
        py::arg("settings") = py::none(), py::arg("first_frame") = -1, py::arg("last_frame") = -1,
        py::arg("progress") = py::none(), py::arg("silhouette") = py::none(),
        "Track the model through the clip. See /work/notes/API.md (tracker) for the arguments and the "
        "returned dict {first_frame, poses (F, 3+4n), solved, residual, confidence, points, frames_done, "
        "status, error, warnings}.");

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

  m.def("interpolate_keyframes",
        [](const Model& model, const py::dict& keyframes, int first_frame, int last_frame) {
          std::map<int, Pose> keys;
          for (auto kv : keyframes) {
            const int f = kv.first.cast<int>();
            keys[f] = pose_arg(model, kv.second, "keyframes[" + std::to_string(f) + "]");
          }
          if (keys.empty()) throw py::value_error("argument 'keyframes' is empty");
          if (first_frame < 0) first_frame = keys.begin()->first;
          if (last_frame < 0) last_frame = keys.rbegin()->first;
          if (last_frame < first_frame) throw py::value_error("last_frame < first_frame");
          if (last_frame - first_frame >= 10000000)  // ~10^7 poses would fill the memory
            throw py::value_error("frames " + std::to_string(first_frame) + ".." + std::to_string(last_frame) +
                                  ": the range is too long");
          std::vector<Pose> out;
          for (int f = first_frame; f <= last_frame; ++f) {
            auto hi = keys.lower_bound(f);
            if (hi == keys.end()) out.push_back(std::prev(hi)->second);
            else if (hi->first == f || hi == keys.begin()) out.push_back(hi->second);
            else {
              auto lo = std::prev(hi);
              const double w = double(f - lo->first) / (hi->first - lo->first);
              out.push_back(integrate(model, lo->second, w * difference(model, lo->second, hi->second)));
            }
          }
          return poses_array(out, model.size());
        },
        py::arg("model"), py::arg("keyframes"), py::arg("first_frame") = -1, py::arg("last_frame") = -1,
        "The no-image baseline: keyframe poses interpolated per joint (geodesic), held outside them; "
        "(F, 3+4n).");
}
