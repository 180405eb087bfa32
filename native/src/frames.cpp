#include "reenact/frames.hpp"

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>

namespace reenact {

namespace {

bool has_image_extension(const std::string& path) {
  static const char* exts[] = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm",
                               ".ppm", ".exr", ".webp"};
  std::string lower = path;
  std::transform(lower.begin(), lower.end(), lower.begin(), ::tolower);
  for (const char* e : exts) {
    const std::string ext(e);
    if (lower.size() >= ext.size() && lower.compare(lower.size() - ext.size(), ext.size(), ext) == 0)
      return true;
  }
  return false;
}

bool file_exists(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return f.good();
}

}  // namespace

FramePyramid build_pyramid(const cv::Mat& grey, int levels, double blur_sigma) {
  FramePyramid pyr;
  build_pyramid(grey, levels, blur_sigma, pyr);
  return pyr;
}

namespace {

// Central differences of the smoothed image, written straight into the interleaved
// (E, E_X, E_Y) buffer: one pass instead of two filters and a merge.
void fill_level(const cv::Mat& image, cv::Mat& out) {
  const int w = image.cols, h = image.rows;
  out.create(h, w, CV_32FC3);
  for (int y = 0; y < h; ++y) {
    const int y0 = std::max(y - 1, 0), y1 = std::min(y + 1, h - 1);
    const float* up = image.ptr<float>(y0);
    const float* row = image.ptr<float>(y);
    const float* dn = image.ptr<float>(y1);
    const float sy = 1.0f / float(std::max(y1 - y0, 1));
    float* o = out.ptr<float>(y);
    o[0] = row[0];
    o[1] = w > 1 ? row[1] - row[0] : 0.0f;
    o[2] = (dn[0] - up[0]) * sy;
    for (int x = 1; x < w - 1; ++x) {
      o[3 * x] = row[x];
      o[3 * x + 1] = 0.5f * (row[x + 1] - row[x - 1]);
      o[3 * x + 2] = (dn[x] - up[x]) * sy;
    }
    if (w > 1) {
      const int x = w - 1;
      o[3 * x] = row[x];
      o[3 * x + 1] = row[x] - row[x - 1];
      o[3 * x + 2] = (dn[x] - up[x]) * sy;
    }
  }
}

}  // namespace

void build_pyramid(const cv::Mat& grey, int levels, double blur_sigma, FramePyramid& pyr) {
  if (grey.empty() || grey.type() != CV_32F)
    throw std::invalid_argument("build_pyramid: grey must be a non-empty CV_32F image");
  thread_local cv::Mat a, b;
  if (blur_sigma > 0.0)
    cv::GaussianBlur(grey, a, cv::Size(0, 0), blur_sigma, blur_sigma, cv::BORDER_REPLICATE);
  else
    grey.copyTo(a);
  const int want = std::max(1, levels);
  if (int(pyr.levels.size()) > want) pyr.levels.resize(want);
  double scale = 1.0;
  int l = 0;
  for (; l < want; ++l) {
    if (l > 0) {
      if (a.cols < 32 || a.rows < 32) break;  // too small to carry information
      cv::pyrDown(a, b, cv::Size((a.cols + 1) / 2, (a.rows + 1) / 2), cv::BORDER_REPLICATE);
      std::swap(a, b);
      scale *= 0.5;
    }
    if (int(pyr.levels.size()) <= l) pyr.levels.emplace_back();
    ImageLevel& level = pyr.levels[l];
    fill_level(a, level.data);
    level.width = a.cols;
    level.height = a.rows;
    level.scale = scale;
  }
  pyr.levels.resize(l);
}

struct Clip::Capture {
  cv::VideoCapture cap;
};

Clip::Clip(const std::string& path, const ClipOptions& options)
    : path_(path), options_(options), cap_(new Capture) {
  if (path.empty()) throw std::invalid_argument("clip path is empty");
  if (options.single_thread) cv::setNumThreads(1);
  const bool pattern = path.find('%') != std::string::npos;
  if (!pattern && !file_exists(path)) throw std::runtime_error(path + ": clip file not found");
  if (options_.scale <= 0.0 || !std::isfinite(options_.scale))
    throw std::invalid_argument(path + ": clip scale must be > 0");
  if (options_.levels < 1) throw std::invalid_argument(path + ": pyramid levels must be >= 1");
  bool opened = false;
  if (pattern || has_image_extension(path)) {
    opened = cap_->cap.open(path, cv::CAP_IMAGES);
  } else {
    // FFmpeg first: it seeks by frame number; other backends only when it declines the file.
    opened = cap_->cap.open(path, cv::CAP_FFMPEG) || cap_->cap.open(path, cv::CAP_ANY);
  }
  if (!opened || !cap_->cap.isOpened())
    throw std::runtime_error(path + ": cannot open clip (not a readable video or image sequence)");
  frame_count_ = static_cast<int>(cap_->cap.get(cv::CAP_PROP_FRAME_COUNT));
  fps_ = cap_->cap.get(cv::CAP_PROP_FPS);
  if (!(fps_ > 0.0) || !std::isfinite(fps_)) fps_ = 24.0;  // image sequences carry no rate
  cv::Mat first;
  if (!cap_->cap.read(first) || first.empty())
    throw std::runtime_error(path + ": clip holds no readable frames (empty or corrupt at frame 0)");
  next_ = 1;
  if (frame_count_ <= 0) frame_count_ = 1;  // some containers do not say; grows as we read
  source_width_ = first.cols;
  source_height_ = first.rows;
  cv::Rect crop = options_.crop;
  if (crop.width != 0 || crop.height != 0) {
    // Written without x + width, which overflows for huge values.
    if (crop.width <= 0 || crop.height <= 0 || crop.x < 0 || crop.y < 0 ||
        crop.width > source_width_ - crop.x || crop.height > source_height_ - crop.y)
      throw std::invalid_argument(path + ": crop lies outside the " + std::to_string(source_width_) +
                                  "x" + std::to_string(source_height_) + " frame");
  } else {
    crop = cv::Rect(0, 0, source_width_, source_height_);
  }
  options_.crop = crop;
  const double out_w = crop.width * options_.scale, out_h = crop.height * options_.scale;
  if (out_w > 16384.0 || out_h > 16384.0 || out_w < 8.0 || out_h < 8.0)
    throw std::invalid_argument(path + ": clip scale " + std::to_string(options_.scale) + " gives " +
                                std::to_string(std::lround(out_w)) + "x" + std::to_string(std::lround(out_h)) +
                                " pixels (expected 8..16384 a side)");
  width_ = std::max(1, static_cast<int>(std::lround(out_w)));
  height_ = std::max(1, static_cast<int>(std::lround(out_h)));
  options_.cache_frames = std::max<std::size_t>(options_.cache_frames, 2);
  if (options_.foreground) {
    if (options_.plate_frames < 3) throw std::invalid_argument(path + ": plate_frames must be >= 3");
    if (!(options_.foreground_low >= 0.0) || !(options_.foreground_high > options_.foreground_low))
      throw std::invalid_argument(path + ": foreground thresholds must satisfy 0 <= low < high");
    build_plate();
  }
}

void Clip::build_plate() {
  const int n = std::min(options_.plate_frames, frame_count_);
  if (n < 3)
    throw std::runtime_error(path_ + ": a clean plate needs 3 frames at least (the clip has " +
                             std::to_string(frame_count_) + ")");
  std::vector<cv::Mat> stack;
  stack.reserve(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {  // in order: the decoder grabs forward instead of seeking
    const int index = int(std::lround(double(k) * (frame_count_ - 1) / (n - 1)));
    cv::Mat g8;
    decode_grey(index, false).convertTo(g8, CV_8U, 255.0);
    stack.push_back(g8);
  }
  // per-pixel median: someone walking through covers a pixel in few of the frames
  plate_.create(height_, width_, CV_32F);
  std::vector<unsigned char> v(static_cast<std::size_t>(n));
  for (int y = 0; y < height_; ++y) {
    float* out = plate_.ptr<float>(y);
    for (int x = 0; x < width_; ++x) {
      for (int k = 0; k < n; ++k) v[static_cast<std::size_t>(k)] = stack[static_cast<std::size_t>(k)].ptr<unsigned char>(y)[x];
      std::nth_element(v.begin(), v.begin() + n / 2, v.end());
      out[x] = v[static_cast<std::size_t>(n / 2)] / 255.0f;
    }
  }
}

Clip::~Clip() = default;

std::size_t pyramid_bytes(const FramePyramid& p) {
  std::size_t n = 0;
  for (const ImageLevel& l : p.levels) n += l.data.total() * l.data.elemSize();
  return n;
}

void Clip::reserve(std::size_t n) { options_.cache_frames = std::max(options_.cache_frames, n); }

cv::Mat Clip::decode(int index) {
  if (!options_.foreground) return decode_grey(index, options_.normalize);
  cv::Mat d;
  cv::absdiff(decode_grey(index, false), plate_, d);
  const double sigma = std::max(1.0, 1.5 * options_.scale);  // ~1.5 source pixels
  cv::GaussianBlur(d, d, cv::Size(0, 0), sigma, sigma, cv::BORDER_REPLICATE);
  const double lo = options_.foreground_low, hi = options_.foreground_high;
  d.convertTo(d, CV_32F, 1.0 / (hi - lo), -lo / (hi - lo));
  d = cv::max(d, 0.0);
  d = cv::min(d, 1.0);
  cv::GaussianBlur(d, d, cv::Size(0, 0), sigma, sigma, cv::BORDER_REPLICATE);
  return d;
}

cv::Mat Clip::decode_grey(int index, bool normalize) {
  if (index < 0 || index >= frame_count_)
    throw std::out_of_range(path_ + ": frame " + std::to_string(index) + " is past the end (clip has " +
                            std::to_string(frame_count_) + " frames)");
  cv::VideoCapture& cap = cap_->cap;
  if (index != next_) {
    if (index > next_ && next_ >= 0 && index - next_ <= 48) {
      // Short forward skip: grabbing is cheaper and exact where seeking is not.
      while (next_ < index) {
        if (!cap.grab())
          throw std::runtime_error(path_ + ": frame " + std::to_string(next_) +
                                   " could not be decoded (corrupt or truncated clip)");
        ++next_;
      }
    } else {
      cap.set(cv::CAP_PROP_POS_FRAMES, index);
      next_ = index;
    }
  }
  cv::Mat& src = src_;
  const bool ok = cap.read(src);
  if (!ok || src.empty()) {
    next_ = -1;  // decoder state unknown: seek next time
    throw std::runtime_error(path_ + ": frame " + std::to_string(index) +
                             " could not be decoded (corrupt or truncated clip)");
  }
  ++next_;
  ++decoded_;
  if (src.cols != source_width_ || src.rows != source_height_)
    throw std::runtime_error(path_ + ": frame " + std::to_string(index) + " is " +
                             std::to_string(src.cols) + "x" + std::to_string(src.rows) +
                             ", the clip started at " + std::to_string(source_width_) + "x" +
                             std::to_string(source_height_));
  cv::Mat& grey8 = grey8_;
  if (src.channels() == 3)
    cv::cvtColor(src, grey8, cv::COLOR_BGR2GRAY);
  else if (src.channels() == 4)
    cv::cvtColor(src, grey8, cv::COLOR_BGRA2GRAY);
  else
    grey8 = src;
  const double range = grey8.depth() == CV_16U ? 65535.0 : (grey8.depth() == CV_8U ? 255.0 : 1.0);
  cv::Mat cropped = grey8(options_.crop);
  cv::Scalar mean, stddev;
  cv::meanStdDev(cropped, mean, stddev);
  raw_stats_[index] = RawStats{mean[0] / range, stddev[0] / range};
  if (normalize) {
    const double sd = std::max(stddev[0], 1e-6 * range);
    // grey = 0.45 + 0.2 (v - mean) / sd, in one conversion
    cropped.convertTo(grey_, CV_32F, 0.2 / sd, 0.45 - 0.2 * mean[0] / sd);
  } else {
    cropped.convertTo(grey_, CV_32F, 1.0 / range);
  }
  if (options_.scale != 1.0) {
    cv::Mat scaled;
    cv::resize(grey_, scaled, cv::Size(width_, height_), 0, 0,
               options_.scale < 1.0 ? cv::INTER_AREA : cv::INTER_LINEAR);
    return scaled;
  }
  return grey_;
}

cv::Mat Clip::grey(int index) { return decode(video_frame(index)).clone(); }

int Clip::video_frame(int index) const {
  if (kept_.empty()) return index;
  if (index < 0 || index >= int(kept_.size()))
    throw std::out_of_range(path_ + ": frame " + std::to_string(index) + " is past the end (the clip keeps " +
                            std::to_string(kept_.size()) + " frames)");
  return kept_[std::size_t(index)];
}

void Clip::keep_frames(std::vector<int> video_frames) {
  for (std::size_t k = 0; k < video_frames.size(); ++k) {
    const int f = video_frames[k];
    if (f < 0 || f >= frame_count_)
      throw std::out_of_range(path_ + ": kept frame " + std::to_string(f) + " is outside the video (0.." +
                              std::to_string(frame_count_ - 1) + ")");
    if (k > 0 && f <= video_frames[k - 1])
      throw std::invalid_argument(path_ + ": kept frames must increase (" + std::to_string(video_frames[k - 1]) +
                                  " then " + std::to_string(f) + ")");
  }
  kept_ = std::move(video_frames);
}

Clip::RawStats Clip::raw_stats(int index) {
  const int v = video_frame(index);
  auto it = raw_stats_.find(v);
  if (it == raw_stats_.end()) {
    frame(index);  // cached: the caller usually wants the frame too
    it = raw_stats_.find(v);
  }
  return it->second;
}

std::shared_ptr<const FramePyramid> Clip::frame(int index) {
  index = video_frame(index);  // the cache holds video frames, so a new view keeps it
  auto it = cache_.find(index);
  if (it != cache_.end()) {
    ++hits_;
    lru_.splice(lru_.begin(), lru_, it->second.second);
    return it->second.first;
  }
  const cv::Mat grey = decode(index);
  std::shared_ptr<FramePyramid> pyr;
  if (!spare_.empty()) {
    pyr = std::move(spare_.back());
    spare_.pop_back();
  } else {
    pyr = std::make_shared<FramePyramid>();
  }
  build_pyramid(grey, options_.levels, options_.blur_sigma, *pyr);
  pyr->frame = index;
  lru_.push_front(index);
  cache_[index] = {pyr, lru_.begin()};
  bytes_ += pyramid_bytes(*pyr);
  while (cache_.size() > options_.cache_frames || (bytes_ > options_.cache_bytes && cache_.size() > 2)) {
    auto old = cache_.find(lru_.back());
    bytes_ -= std::min(bytes_, pyramid_bytes(*old->second.first));
    // An evicted pyramid nobody holds any more lends its buffers to the next frame.
    if (old->second.first.use_count() == 1 && spare_.size() < 2)
      spare_.push_back(std::const_pointer_cast<FramePyramid>(old->second.first));
    cache_.erase(old);
    lru_.pop_back();
  }
  return pyr;
}

}  // namespace reenact
