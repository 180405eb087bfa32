// Frames of a film clip for the tracker: decoded once (OpenCV VideoCapture: AVI, MP4, image
// sequences), grey float in [0, 1], optionally cropped and scaled, kept as an image pyramid with
// spatial gradients (E_X, E_Y of seed eq. 3) in a bounded LRU cache.
#pragma once

#include <opencv2/core.hpp>

#include <cstddef>
#include <list>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

namespace reenact {

// One pyramid level: CV_32FC3 with (E, E_X, E_Y) interleaved per pixel, so one bilinear lookup
// fetches intensity and both gradients. Gradients are per pixel of this level.
struct ImageLevel {
  cv::Mat data;
  int width = 0, height = 0;
  double scale = 1.0;  // this level's pixels per level-0 pixel (0.5 at level 1, ...)

  // Bilinear sample at (x, y) in this level's pixel coordinates (pixel centres at integers).
  // Returns false (out untouched) outside the interior [0, w-1) x [0, h-1).
  bool sample(double x, double y, float out[3]) const {
    if (!(x >= 0.0 && y >= 0.0 && x < width - 1 && y < height - 1)) return false;
    const int ix = static_cast<int>(x), iy = static_cast<int>(y);
    const float ax = static_cast<float>(x - ix), ay = static_cast<float>(y - iy);
    const float* r0 = data.ptr<float>(iy) + 3 * ix;
    const float* r1 = data.ptr<float>(iy + 1) + 3 * ix;
    const float w00 = (1 - ax) * (1 - ay), w01 = ax * (1 - ay), w10 = (1 - ax) * ay, w11 = ax * ay;
    for (int c = 0; c < 3; ++c)
      out[c] = w00 * r0[c] + w01 * r0[3 + c] + w10 * r1[c] + w11 * r1[3 + c];
    return true;
  }
};

// Level-0 pixel coordinate -> level coordinate. cv::pyrDown centres level-(l+1) pixel i on
// level-l pixel 2i, so the map is a plain scale (and a camera's f, cx, cy scale the same way).
inline double to_level(double x0, double scale) { return x0 * scale; }

struct FramePyramid {
  int frame = 0;
  std::vector<ImageLevel> levels;  // levels[0] is full resolution
};

// Memory held by a pyramid's levels.
std::size_t pyramid_bytes(const FramePyramid& p);

// Builds the pyramid of one grey float image (CV_32F, values ~[0, 1]).
FramePyramid build_pyramid(const cv::Mat& grey, int levels, double blur_sigma = 0.8);
// The same into `out`, reusing its buffers when the sizes match (no allocation per frame).
void build_pyramid(const cv::Mat& grey, int levels, double blur_sigma, FramePyramid& out);

struct ClipOptions {
  cv::Rect crop;             // empty: whole frame (applied before scaling)
  double scale = 1.0;        // output pixels per source pixel after cropping
  int levels = 4;            // pyramid levels
  std::size_t cache_frames = 48;  // decoded pyramids kept (LRU); bounds memory on long clips
  // ...and at most this many bytes of them (a 4K pyramid is ~130 MB: 48 of them would not fit
  // next to Blender). Beyond it the oldest go even below cache_frames / reserve(), down to 2:
  // an interval solve then decodes some frames again instead of running out of memory.
  std::size_t cache_bytes = std::size_t(2) << 30;
  double blur_sigma = 1.0;   // pre-smoothing of level 0 (image noise, film grain)
  // OpenCV's own thread pool on these small images costs more than it gives (and spins on a
  // busy machine); the tracker is one thread. Sets cv::setNumThreads(1) process-wide when true.
  bool single_thread = true;
  // Old film flickers: each frame's brightness and contrast are set to a common mean and
  // spread (0.45 +- 0.2) so brightness constancy holds between frames.
  bool normalize = true;
  // Foreground mode (a static camera): frames become the probability that a pixel shows
  // something in front of the clean plate, the per-pixel median of `plate_frames` frames spread
  // over the whole clip (what moves through the shot leaves it). A grey difference below
  // foreground_low is background, above foreground_high foreground, smooth in between; blurred
  // so the tracker's silhouette term has a gradient a few pixels wide.
  bool foreground = false;
  int plate_frames = 60;
  double foreground_low = 0.05, foreground_high = 0.12;
};

// A film clip readable by frame number (0-based). Not thread-safe; one tracker uses one Clip.
class Clip {
 public:
  // `path`: a video file, an image-sequence pattern ("frames/img_%04d.png") or the first file of
  // a numbered sequence. Throws std::runtime_error naming the file when it cannot be opened or
  // holds no frames.
  explicit Clip(const std::string& path, const ClipOptions& options = ClipOptions());
  ~Clip();
  Clip(const Clip&) = delete;
  Clip& operator=(const Clip&) = delete;

  const std::string& path() const { return path_; }
  // Frames the clip presents: all of the video's, or the kept frames given to keep_frames().
  int frame_count() const { return kept_.empty() ? frame_count_ : int(kept_.size()); }
  int width() const { return width_; }    // output size (after crop and scale)
  int height() const { return height_; }
  int source_width() const { return source_width_; }
  int source_height() const { return source_height_; }
  double fps() const { return fps_; }
  const ClipOptions& options() const { return options_; }

  // The frame's pyramid, decoded on first use. Throws std::out_of_range for a frame past the end
  // and std::runtime_error naming file and frame for a frame that cannot be decoded.
  std::shared_ptr<const FramePyramid> frame(int index);
  // Grey float level-0 image of a frame (not cached separately).
  cv::Mat grey(int index);

  // Raw brightness of a frame before normalisation (mean and spread of the cropped grey image
  // in [0, 1] of the source range), recorded when it is decoded: blank frames and flicker are
  // judged on these, which normalisation hides. Decodes the frame when it was not yet.
  struct RawStats {
    double mean = 0.0, stddev = 0.0;
  };
  RawStats raw_stats(int index);

  // A view of kept frames (damage bridging: duplicated, blank, ghosted frames left out): from now
  // on frame k of the clip is video frame video_frames[k], so a tracker sees consecutive kept
  // frames. Indices strictly increasing, inside the video. An empty list presents all frames.
  void keep_frames(std::vector<int> video_frames);
  const std::vector<int>& kept_frames() const { return kept_; }
  // Video frame (0-based) shown as frame `index` of the clip.
  int video_frame(int index) const;

  // Makes the cache hold at least n pyramids (an interval solved jointly needs all its frames).
  void reserve(std::size_t n);

  // Counters for benchmarks: frames decoded from the file, cache hits.
  std::size_t decoded() const { return decoded_; }
  std::size_t cached_bytes() const { return bytes_; }  // pyramids held in the cache now
  // Foreground mode: the clean plate (grey float, output size); empty otherwise.
  const cv::Mat& plate() const { return plate_; }
  std::size_t hits() const { return hits_; }

 private:
  cv::Mat decode(int index);  // BGR/grey source frame -> grey float, cropped, scaled
  cv::Mat decode_grey(int index, bool normalize);
  void build_plate();

  std::string path_;
  ClipOptions options_;
  struct Capture;
  std::unique_ptr<Capture> cap_;
  int frame_count_ = 0;
  int width_ = 0, height_ = 0, source_width_ = 0, source_height_ = 0;
  double fps_ = 0.0;
  int next_ = 0;  // frame the decoder will return on its next read
  std::vector<int> kept_;  // keep_frames() view; empty: all frames
  std::unordered_map<int, RawStats> raw_stats_;  // by video frame, 16 bytes each, never evicted

  std::list<int> lru_;  // most recent first
  std::unordered_map<int, std::pair<std::shared_ptr<const FramePyramid>, std::list<int>::iterator>>
      cache_;
  std::size_t decoded_ = 0, hits_ = 0, bytes_ = 0;
  // Reused buffers: the decoder's frame, its grey conversions, and evicted pyramids.
  cv::Mat src_, grey8_, grey_, plate_;
  std::vector<std::shared_ptr<FramePyramid>> spare_;
};

}  // namespace reenact
