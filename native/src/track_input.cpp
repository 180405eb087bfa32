#include "reenact/track_input.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace reenact {

namespace {

using K = SettingField::Kind;
constexpr double kInf = 1e300;

SettingField field(const char* name, K kind) {
  SettingField f;
  f.name = name, f.kind = kind;
  return f;
}

SettingField integer(const char* name, int TrackSettings::*m, double lo, const char* doc) {
  SettingField f = field(name, K::Int);
  f.int_member = m, f.lo = lo, f.doc = doc;
  return f;
}
SettingField real(const char* name, double TrackSettings::*m, double lo, double hi, bool lo_open, const char* doc) {
  SettingField f = field(name, K::Real);
  f.real_member = m, f.lo = lo, f.hi = hi, f.lo_open = lo_open, f.doc = doc;
  return f;
}
SettingField at_least(const char* name, double TrackSettings::*m, double lo, const char* doc) {
  return real(name, m, lo, kInf, false, doc);
}
SettingField positive(const char* name, double TrackSettings::*m, const char* doc) {
  return real(name, m, 0.0, kInf, true, doc);
}

// The table, in the order Python's default_track_settings() lists them.
std::vector<SettingField> make_fields() {
  using S = TrackSettings;
  std::vector<SettingField> f;
  SettingField mode = field("mode", K::Choice);
  mode.choices = {"full", "paper"};
  mode.get_choice = [](const S& s) { return int(s.mode); };
  mode.set_choice = [](S& s, int i) { s.mode = KeyframeMode(i); };
  mode.doc = "keyframe intervals: 'full' (every pose of the interval solved jointly) or 'paper' (seed eq. 13)";
  f.push_back(mode);
  f.push_back(integer("pyramid_levels", &S::pyramid_levels, 1, "coarse-to-fine levels used (<= the clip's pyramid)"));
  f.push_back(integer("iterations", &S::iterations, 1, "Gauss-Newton iterations per level (per-frame estimate)"));
  f.push_back(integer("max_points", &S::max_points, 8, "visible sample points used per frame (finest level)"));
  f.push_back(positive("points_per_pixel", &S::points_per_pixel,
                       "surface samples per pixel of projected area (before culling)"));
  f.push_back(integer("min_segment_points", &S::min_segment_points, 0,
                      "...raised where a segment would get fewer surface samples facing the camera than this "
                      "(a small, far figure)"));
  f.push_back(integer("raster_width", &S::raster_width, 16, "the visibility z-buffer is rendered at most this wide"));
  f.push_back(at_least("min_gradient", &S::min_gradient, 0, "|grad E| per level-0 pixel below which a point is dropped"));
  f.push_back(real("min_facing", &S::min_facing, -1, 1, false,
                   "cos(normal, view) below which a point is too near the silhouette"));
  f.push_back(positive("robust_scale", &S::robust_scale, "Tukey biweight constant, in MAD-sigmas"));
  f.push_back(at_least("robust_floor", &S::robust_floor, 0,
                       "lower bound of that sigma (intensity, [0, 1]): a part moving faster than the rest "
                       "must not be rejected as an outlier"));
  f.push_back(at_least("prior_weight", &S::prior_weight, 0, "pull toward the predicted velocity (x mean diag of J^T W J)"));
  f.push_back(at_least("damping", &S::damping, 0, "Levenberg-Marquardt start (x diag)"));
  f.push_back(at_least("velocity_decay", &S::velocity_decay, 0, "predicted velocity = decay x previous velocity"));
  f.push_back(integer("full_iterations", &S::full_iterations, 0, "full mode: Gauss-Newton iterations over each interval"));
  f.push_back(integer("full_level", &S::full_level, 0, "full mode: finest level of the interval solve (coarser first)"));
  f.push_back(integer("full_coarse_levels", &S::full_coarse_levels, 0,
                      "full mode: ...starting this many levels coarser, one iteration each"));
  SettingField start = field("interval_start", K::Choice);
  start.choices = {"track", "interpolate", "auto"};
  start.get_choice = [](const S& s) { return int(s.interval_start); };
  start.set_choice = [](S& s, int i) { s.interval_start = IntervalStart(i); };
  start.doc = "where the interval solve starts: frame-to-frame tracking from both keyframes, the keyframes' "
              "interpolation (low frame rates), or both keeping the lower image cost (twice the work)";
  f.push_back(start);
  f.push_back(integer("init_level", &S::init_level, 0, "full mode: the starting passes stop at this level..."));
  f.push_back(integer("init_iterations", &S::init_iterations, 0,
                      "...with this many iterations per level (0: iterations)"));
  f.push_back(at_least("smoothness", &S::smoothness, 0,
                       "acceleration prior (x mean diag), keeps unobservable DOF calm"));
  f.push_back(at_least("anchor_weight", &S::anchor_weight, 0,
                       "each frame also compared with the keyframes' own images (no accumulated drift), "
                       "per point, fading with distance"));
  f.push_back(at_least("keyframe_weight", &S::keyframe_weight, 0, "0: keyframes hard (exact); > 0: weighted (x mean diag)"));
  f.push_back(at_least("depth_prior_weight", &S::depth_prior_weight, 0,
                       "full mode: pull of the root's depth (along its camera ray) toward the keyframes' "
                       "interpolation, as far as the image leaves that depth free (x mean diag)"));
  f.push_back(positive("depth_prior_sigma", &S::depth_prior_sigma,
                       "...a depth change of this many metres costs depth_prior_weight"));
  f.push_back(at_least("paper_lambda", &S::paper_lambda, 0,
                       "paper mode: lambda of eq. 13 (x mean diag of the per-frame normal matrices)"));
  f.push_back(at_least("joint_track_weight", &S::joint_track_weight, 0, "one 2D joint observation ~ this many sample points"));
  f.push_back(at_least("silhouette_weight", &S::silhouette_weight, 0,
                       "one outline point ~ this many photometric points of mean strength (with a silhouette clip)"));
  f.push_back(integer("silhouette_points", &S::silhouette_points, 8, "outline points per frame"));
  f.push_back(positive("joint_track_sigma", &S::joint_track_sigma, "2D joint track uncertainty, pixels"));
  f.push_back(at_least("detection_weight", &S::detection_weight, 0,
                       "one confident 2D detection ~ this many sample points (a keypoint network's joints)"));
  f.push_back(positive("detection_sigma", &S::detection_sigma,
                       "2D detection noise, pixels of the pyramid level (Tukey cutoff 4.685 x this)"));
  f.push_back(real("detection_min_confidence", &S::detection_min_confidence, 0, 1, false,
                       "detections below this confidence are ignored; above, weight = confidence"));
  SettingField robust = integer("detection_robust", &S::detection_robust, 0,
                                "1: Tukey loss on the detections' pixel error (outliers rejected); 0: plain quadratic");
  robust.hi = 1;
  f.push_back(robust);
  SettingField offsets = integer("detection_keyframe_offsets", &S::detection_keyframe_offsets, 0,
                                 "1: over an interval, the detections corrected by their offsets from the keyframe "
                                 "poses at both ends, interpolated (the network's joint convention and bias out)");
  offsets.hi = 1;
  f.push_back(offsets);
  f.push_back(at_least("detection_offset_max", &S::detection_offset_max, 0,
                       "...an offset above this fraction of the person's height in the image is a miss at "
                       "the keyframe and not used"));
  SettingField dstart = integer("detection_start", &S::detection_start, 0,
                                "1: with detections, the interval solve starts from each frame's pose fitted to "
                                "them (no frame-to-frame passes) and a frame ending far from them falls back to "
                                "that fit, frame by frame");
  dstart.hi = 1;
  f.push_back(dstart);
  f.push_back(at_least("detection_fallback_px", &S::detection_fallback_px, 0,
                       "...far: its median detection error (pixels) above the fit's by more than this"));
  f.push_back(positive("divergence_factor", &S::divergence_factor,
                       "divergence: a residual above this multiple of the running median (and above 0.08)"));
  f.push_back(positive("max_root_step", &S::max_root_step,
                       "divergence: a root step above this (metres per frame), or a joint turn that moves some "
                       "point of the body farther"));
  f.push_back(at_least("keyframe_step_factor", &S::keyframe_step_factor, 0,
                       "...raised to this multiple of the root's step per frame that the interval's keyframes "
                       "imply (a runner at a low frame rate)"));
  f.push_back(positive("max_joint_step", &S::max_joint_step,
                       "divergence: a joint turn above this (radians per frame); a small segment (a hand) is held "
                       "at the previous frame's rotation instead"));
  return f;
}

std::string number_text(double x) {
  std::ostringstream o;
  o << x;
  return o.str();
}

}  // namespace

const std::vector<SettingField>& setting_fields() {
  static const std::vector<SettingField> fields = make_fields();
  return fields;
}

const SettingField& setting_field(const std::string& name) {
  for (const SettingField& f : setting_fields())
    if (name == f.name) return f;
  std::string known;
  for (const SettingField& f : setting_fields()) known += std::string(known.empty() ? "" : ", ") + f.name;
  throw std::invalid_argument("settings: unknown key '" + name + "' (known: " + known + ")");
}

std::string SettingField::range_text() const {
  if (kind == Kind::Choice) {
    std::string t;
    for (std::size_t i = 0; i < choices.size(); ++i)
      t += (i == 0 ? "'" : (i + 1 == choices.size() ? " or '" : ", '")) + choices[i] + "'";
    return t;
  }
  const std::string l = (lo_open ? "> " : ">= ") + number_text(lo);
  if (hi >= kInf) return l;
  return "in " + std::string(lo_open ? "(" : "[") + number_text(lo) + ", " + number_text(hi) + "]";
}

double SettingField::get(const TrackSettings& s) const {
  if (kind == Kind::Int) return s.*int_member;
  if (kind == Kind::Real) return s.*real_member;
  throw std::logic_error(std::string("setting '") + name + "' is a choice");
}

void SettingField::set(TrackSettings& s, double x) const {
  const std::string who = std::string("settings['") + name + "']";
  if (kind == Kind::Choice) throw std::invalid_argument(who + " must be " + range_text());
  if (!std::isfinite(x)) throw std::invalid_argument(who + " is not finite");
  if (kind == Kind::Int && std::abs(x) > 1e9) throw std::invalid_argument(who + " must be " + range_text());
  const double v = kind == Kind::Int ? double(int(x)) : x;
  if (!(lo_open ? v > lo : v >= lo) || !(v <= hi))
    throw std::invalid_argument(who + " must be " + range_text() + ", got " + number_text(v));
  if (kind == Kind::Int) s.*int_member = int(x);
  else s.*real_member = x;
}

void SettingField::set(TrackSettings& s, const std::string& choice) const {
  const std::string who = std::string("settings['") + name + "']";
  if (kind != Kind::Choice) throw std::invalid_argument(who + " must be a number");
  std::string c = choice;
  for (auto& ch : c) ch = char(std::tolower(static_cast<unsigned char>(ch)));
  for (std::size_t i = 0; i < choices.size(); ++i)
    if (c == choices[i]) return set_choice(s, int(i));
  throw std::invalid_argument(who + " must be " + range_text() + ", got '" + c + "'");
}

void validate(const TrackSettings& s) {
  for (const SettingField& f : setting_fields()) {
    if (f.kind == SettingField::Kind::Choice) {
      const int i = f.get_choice(s);
      if (i < 0 || i >= int(f.choices.size()))
        throw std::invalid_argument(std::string("settings['") + f.name + "'] is not one of " + f.range_text());
      continue;
    }
    TrackSettings probe;
    f.set(probe, f.get(s));  // the one range check
  }
}

SamplerSettings sampler_settings(const TrackSettings& s) {
  SamplerSettings o;
  o.points_per_pixel = s.points_per_pixel;
  o.raster_width = s.raster_width;
  o.max_points = s.max_points;
  o.min_facing = s.min_facing;
  o.min_segment_points = s.min_segment_points;
  return o;
}

void validate(const TrackInput& in, const TrackSettings& s) {
  if (!in.model || in.model->size() == 0) throw std::invalid_argument("track: model is empty");
  if (!in.clip) throw std::invalid_argument("track: clip is missing");
  if (in.cameras.empty()) throw std::invalid_argument("track: cameras is empty (give one, or one per frame)");
  if (in.cameras.size() != 1 && int(in.cameras.size()) < in.clip->frame_count())
    throw std::invalid_argument("track: cameras has " + std::to_string(in.cameras.size()) +
                                " entries; give one (static) or one per clip frame (" +
                                std::to_string(in.clip->frame_count()) + ")");
  for (const Camera& c : in.cameras) c.validate();
  if (in.keyframes.empty()) throw std::invalid_argument("track: keyframes is empty (need a pose at one frame at least)");
  for (const auto& kv : in.keyframes) {
    if (kv.first < 0 || kv.first >= in.clip->frame_count())
      throw std::invalid_argument("track: keyframe at frame " + std::to_string(kv.first) + " is outside the clip (0.." +
                                  std::to_string(in.clip->frame_count() - 1) + ")");
    if (kv.second.rotations.size() != in.model->size())
      throw std::invalid_argument("track: keyframe at frame " + std::to_string(kv.first) + " has " +
                                  std::to_string(kv.second.rotations.size()) + " rotations, model has " +
                                  std::to_string(in.model->size()) + " segments");
    bool finite = kv.second.root_translation.allFinite();
    for (const Quat& q : kv.second.rotations) finite = finite && q.coeffs().allFinite() && q.norm() > 0.5;
    if (!finite) throw std::invalid_argument("track: keyframe at frame " + std::to_string(kv.first) + " is not finite");
  }
  for (const auto& kv : in.keyframes)
    if (landmarks_in_view(*in.model, kv.second, in.camera(kv.first)) == 0)
      throw std::invalid_argument("track: at keyframe frame " + std::to_string(kv.first) +
                                  " the body is outside the camera view (no joint projects into the image)");
  for (const SceneConstraint& c : in.scene_constraints) validate(c, *in.model);
  for (const JointTrack2D& t : in.joint_tracks)
    if (t.segment < 0 || t.segment >= int(in.model->size()))
      throw std::invalid_argument("track: joint track on segment " + std::to_string(t.segment) + " not in the model");
  for (const JointTrack2D& t : in.detections) {
    if (t.segment < 0 || t.segment >= int(in.model->size()))
      throw std::invalid_argument("track: detection track on segment " + std::to_string(t.segment) + " not in the model");
    if (t.mirror >= int(in.detections.size()))
      throw std::invalid_argument("track: detection track's mirror index is out of range");
  }
  if (in.silhouette) {
    if (in.silhouette->plate().empty())
      throw std::invalid_argument("track: the silhouette clip must be opened in foreground mode");
    if (in.silhouette->width() != in.clip->width() || in.silhouette->height() != in.clip->height() ||
        in.silhouette->frame_count() < in.clip->frame_count())
      throw std::invalid_argument("track: the silhouette clip must match the clip (same file, crop and scale)");
  }
  validate(s);
}

}  // namespace reenact
