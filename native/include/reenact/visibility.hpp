// Surface sampling and visibility of the robot model's solids (DESIGN.md 4): points spread over
// the solids at a density given in points per pixel of projected area, a z-buffer of the solids
// with a segment label per pixel, and the visible, non-silhouette sample points for the tracker.
//
// The rasteriser (BodyRaster) is also the one way to render the model per pixel: which segment,
// its depth, and the surface point in segment coordinates (for synthetic textured test clips and
// overlays). Pixel centres are at integer coordinates, as in frames.hpp. PointSampler puts these
// together as the tracker uses them: the visible points of one pose, thinned to a budget.
#pragma once

#include <cstdint>
#include <vector>

#include "reenact/kinematics.hpp"
#include "reenact/camera.hpp"

namespace reenact {

struct SurfaceSample {
  int segment = 0;
  Vec3 p_segment = Vec3::Zero();  // on the solid's surface, segment frame
  Vec3 n_segment = Vec3::UnitX(); // outward unit normal, segment frame
};

// Points over one solid's surface about `spacing` metres apart (side surface of tapered
// cylinders, without the flat caps that sit inside neighbouring solids; whole ellipsoids and
// capsules). Deterministic: the same spacing gives the same points. Appends to `out`.
void sample_solid(const Solid& solid, int segment, double spacing, std::vector<SurfaceSample>& out);

// Points over all segments; each segment's spacing is chosen from its depth in `camera` so that a
// surface facing the camera gets about `points_per_pixel` points per pixel of projected area
// (spacing = z / (f sqrt(points_per_pixel)), rounded to a power of 2^(1/4) so small depth changes
// keep the same points). A segment whose density would give fewer than `min_segment_points`
// samples on its half facing the camera is sampled finer, to that many (a small, far figure:
// each segment still gets points the image can move). Needs forward_kinematics on `data`.
// Replaces `out`.
void sample_surface(const Model& model, const Data& data, const Camera& camera, double points_per_pixel,
                    std::vector<SurfaceSample>& out, int min_segment_points = 0);

// Triangle meshes of the solids and a z-buffer with segment labels, at the camera's resolution
// (pass a scaled camera for a pyramid level). Buffers are reused between frames; only the pixels
// touched last time are cleared, so a render costs about the body's pixel area.
class BodyRaster {
 public:
  explicit BodyRaster(const Model& model, int sides = 16);

  void render(const Model& model, const Data& data, const Camera& camera);

  int width() const { return width_; }
  int height() const { return height_; }
  // Camera depth z of the nearest solid (+inf for background), row-major height x width.
  const std::vector<float>& depth() const { return depth_; }
  // Segment index per pixel, -1 for background.
  const std::vector<std::int16_t>& label() const { return label_; }
  float depth_at(int x, int y) const { return depth_[static_cast<std::size_t>(y) * width_ + x]; }
  int label_at(int x, int y) const { return label_[static_cast<std::size_t>(y) * width_ + x]; }

  // The surface under pixel (x, y): segment, point in segment coordinates (on the tessellated
  // surface, within ~0.5% of a radius of the exact solid) and depth. False for background.
  bool surface_at(const Data& data, const Camera& camera, int x, int y, int& segment, Vec3& p_segment,
                  double& depth) const;

  // Pixel bounding box [x0, x1) x [y0, y1) of the last render (empty when nothing was drawn).
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;

 private:
  struct Mesh {
    std::vector<Vec3> vertices;          // segment frame
    std::vector<Eigen::Vector3i> faces;  // outward winding
  };
  std::vector<Mesh> meshes_;
  std::vector<float> depth_;
  std::vector<std::int16_t> label_;
  int width_ = 0, height_ = 0;
  std::vector<Vec3> scratch_cam_;  // per-vertex camera coordinates, reused
};

struct VisibilityOptions {
  double depth_tolerance = 0.01;   // metres: a sample this far behind the z-buffer is occluded
  int silhouette_margin = 2;       // pixels: within this of background or a depth jump -> silhouette
  double depth_jump = 0.05;        // metres: neighbouring depth difference that makes an occluding edge
  double grazing_cos = 0.15;       // |cos(normal, view ray)| below this also counts as silhouette
  bool drop_silhouette = false;    // false: keep and mark them; true: drop them
};

struct VisiblePoint {
  int segment = 0;
  Vec3 p_segment = Vec3::Zero();
  Vec3 p_world = Vec3::Zero();
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  double depth = 0.0;
  bool near_silhouette = false;
};

// The samples that face the camera, lie inside the image and are not hidden by another solid
// (or another part of their own), according to `raster` rendered for the same pose and camera.
// Replaces `out`.
void visible_points(const Model& model, const Data& data, const Camera& camera,
                    const std::vector<SurfaceSample>& samples, const BodyRaster& raster,
                    const VisibilityOptions& options, std::vector<VisiblePoint>& out);

// The part of the tracker's settings the sampler reads (TrackSettings fills it; no defaults
// here, so that they live in one place).
struct SamplerSettings {
  double points_per_pixel = 0.0;  // surface samples per pixel of projected area
  int raster_width = 0;           // the z-buffer is rendered at most this wide
  int max_points = 0;             // visible points kept (evenly thinned); <= 0: all
  double min_facing = 0.0;        // cos(normal, view) below which a point is near the silhouette
  int min_segment_points = 0;     // surface samples facing the camera per segment, at least
};

// Visible sample points of the model for one pose and camera (surface samples, z-buffer,
// silhouette test), without silhouette points, thinned evenly to at most max_points.
class PointSampler {
 public:
  PointSampler(const Model& model, const SamplerSettings& settings);
  // Needs forward_kinematics on data. The result stays valid until the next call.
  const std::vector<VisiblePoint>& sample(const Model& model, const Data& data, const Camera& camera);
  // Whether a point of `segment` is seen in the z-buffer of the last sample() call.
  bool seen(const Vec3& p_world, int segment) const;
  // Surface points on the outline of the whole body's projection (z-buffer pixels next to the
  // background), evenly thinned to at most max_points: the model's silhouette. Needs
  // forward_kinematics on data. Valid until the next call; re-renders the z-buffer.
  const std::vector<VisiblePoint>& contour(const Model& model, const Data& data, const Camera& camera, int max_points);

 private:
  SamplerSettings s_;
  Camera small_;
  BodyRaster raster_;
  std::vector<SurfaceSample> samples_;
  std::vector<VisiblePoint> all_, out_, contour_;
  VisibilityOptions options_;
};

}  // namespace reenact
