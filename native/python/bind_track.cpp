// Python face of the tracker (track.hpp): track (the whole clip: per-frame estimate, keyframe
// intervals, scene constraints, 2D joint tracks), its settings, and interpolate_keyframes (the
// no-image baseline). numpy in and out; bad shapes or NaN -> ValueError naming the argument.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "args.hpp"
#include <algorithm>
#include <cmath>
#include <optional>

#include "reenact/track.hpp"

namespace py = pybind11;
using namespace reenact;
using namespace reenact_py;

namespace {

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

// Settings from a dict of field names, through the one table (track_input.hpp): unknown names
// and values out of range are a ValueError naming the setting.
TrackSettings settings_arg(const py::handle& obj) {
  TrackSettings s;
  if (obj.is_none()) return s;
  for (auto item : obj.cast<py::dict>()) {
    const std::string k = item.first.cast<std::string>();
    try {
      const SettingField& f = setting_field(k);
      if (f.kind == SettingField::Kind::Choice) f.set(s, item.second.cast<std::string>());
      else f.set(s, item.second.cast<double>());
    } catch (const std::invalid_argument& e) {
      throw py::value_error(e.what());
    }
  }
  return s;
}

py::dict settings_dict(const TrackSettings& s) {
  py::dict d;
  for (const SettingField& f : setting_fields()) {
    if (f.kind == SettingField::Kind::Choice) d[f.name] = f.choices[std::size_t(f.get_choice(s))];
    else if (f.kind == SettingField::Kind::Int) d[f.name] = s.*f.int_member;
    else d[f.name] = s.*f.real_member;
  }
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

// A keypoint network's joints: as joint_track_arg plus 'confidence' (K,) in [0, 1]; the
// left/right partners are paired by their names (left_X <-> right_X).
std::vector<JointTrack2D> detections_arg(const Model& m, const py::object& seq) {
  std::vector<JointTrack2D> out;
  std::vector<std::string> names;
  std::size_t i = 0;
  for (const py::handle& obj : seq.cast<py::sequence>()) {
    const std::string who = "detections[" + std::to_string(i) + "]";
    JointTrack2D t = joint_track_arg(m, obj, i++);
    py::dict d = obj.cast<py::dict>();
    if (d.contains("confidence")) {
      const std::vector<int> frames = d["frames"].cast<std::vector<int>>();
      Array C = array_arg(d["confidence"], who + "['confidence']", {py::ssize_t(frames.size())}, "(K,) matching frames");
      for (std::size_t k = 0; k < frames.size(); ++k) {
        const double c = C.at(k);
        if (!(c >= 0 && c <= 1)) throw py::value_error(who + "['confidence'] must be in [0, 1]");
        t.confidence[frames[k]] = c;
      }
    }
    names.push_back(py::isinstance<py::str>(d["point"]) ? d["point"].cast<std::string>() : std::string());
    out.push_back(std::move(t));
  }
  auto other = [](const std::string& n) {
    if (n.rfind("left_", 0) == 0) return "right_" + n.substr(5);
    if (n.rfind("right_", 0) == 0) return "left_" + n.substr(6);
    return std::string();
  };
  for (std::size_t a = 0; a < names.size(); ++a)
    for (std::size_t b = 0; b < names.size(); ++b)
      if (a != b && !names[a].empty() && other(names[a]) == names[b]) out[a].mirror = int(b);
  return out;
}

}  // namespace

void wrap_track(py::module_& m) {
  m.def("default_track_settings", []() { return settings_dict(TrackSettings()); },
        "the tracker's settings with their defaults (keys accepted by track(settings=...))");

  m.def("track",
        [](const Model& model, Clip& clip, const py::object& cameras, const py::dict& keyframes,
           const py::object& scene_constraints, const py::object& joint_tracks, const py::object& settings,
           int first_frame, int last_frame, const py::object& progress, const py::object& silhouette,
           const py::object& detections) {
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
          if (!detections.is_none()) in.detections = detections_arg(model, detections);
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
        py::arg("progress") = py::none(), py::arg("silhouette") = py::none(), py::arg("detections") = py::none(),
        "Track the model through the clip. See /work/notes/API.md (tracker) for the arguments and the "
        "returned dict {first_frame, poses (F, 3+4n), solved, residual, confidence, points, frames_done, "
        "status, error, warnings}.");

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
          return poses_array(interpolate_keyframes(model, keys, first_frame, last_frame), model.size());
        },
        py::arg("model"), py::arg("keyframes"), py::arg("first_frame") = -1, py::arg("last_frame") = -1,
        "The no-image baseline: keyframe poses interpolated per joint (geodesic), held outside them; "
        "(F, 3+4n).");
}
