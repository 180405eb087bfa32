#include "reenact/damage.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace reenact {

namespace {

double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(m), v.end());
  return v[m];
}

double mad_of(const std::vector<double>& v, double med) {
  std::vector<double> d;
  d.reserve(v.size());
  for (double x : v) d.push_back(std::abs(x - med));
  return 1.4826 * median_of(std::move(d));
}

// Intensity channel of one pyramid level.
cv::Mat intensity(const FramePyramid& p, int level) {
  cv::Mat out;
  cv::extractChannel(p.levels[std::size_t(level)].data, out, 0);
  return out;
}

// The image minus its slow shading (uneven flicker, vignetting).
cv::Mat flatten(const cv::Mat& image, double sigma) {
  cv::Mat blur;
  cv::GaussianBlur(image, blur, cv::Size(0, 0), sigma, sigma, cv::BORDER_REPLICATE);
  return image - blur;
}

// `image` moved by (dx, dy) level pixels: out(x) = image(x - d).
cv::Mat shifted(const cv::Mat& image, double dx, double dy) {
  const cv::Matx23d m(1, 0, dx, 0, 1, dy);
  cv::Mat out;
  cv::warpAffine(image, out, m, image.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return out;
}

// Interior of a level image: the border that a shift or the blur touches is left out.
cv::Rect interior(const cv::Mat& image, int margin) {
  margin = std::min(margin, std::min(image.cols, image.rows) / 4);
  return cv::Rect(margin, margin, image.cols - 2 * margin, image.rows - 2 * margin);
}

double correlation(const cv::Mat& a, const cv::Mat& b) {
  cv::Scalar ma, sa, mb, sb;
  cv::meanStdDev(a, ma, sa);
  cv::meanStdDev(b, mb, sb);
  if (sa[0] <= 1e-9 || sb[0] <= 1e-9) return 0.0;
  const double cov = cv::mean((a - ma[0]).mul(b - mb[0]))[0];
  return cov / (sa[0] * sb[0]);
}

double rms(const cv::Mat& a) { return std::sqrt(cv::mean(a.mul(a))[0]); }

// One frame as the analysis keeps it while it is a neighbour.
struct Frame {
  int index = -1;
  cv::Mat fine;   // intensity at shift_level times the Hann window (phase correlation)
  cv::Mat flat;   // flattened intensity at `level`
  cv::Mat plain;  // intensity at duplicate_level (a duplicate's local change)
};

struct PairMeasure {
  Eigen::Vector2d shift = Eigen::Vector2d::Zero();  // level-0 px: b(x) = a(x - shift)
  double sameness = 0.0, motion = 0.0, dissimilarity = 0.0, residual = 0.0, changed = 0.0;
};

class Analyser {
 public:
  Analyser(Clip& clip, const DamageOptions& o, int level, int shift_level)
      : clip_(clip), o_(o), level_(level), shift_level_(shift_level) {}

  Frame load(int index) {
    auto p = clip_.frame(index);
    Frame f;
    f.index = index;
    // In double: the whitened cross-power spectrum of phase correlation is noise at the grain's
    // frequencies in float, and the grain is what tells a duplicate.
    intensity(*p, shift_level_).convertTo(f.fine, CV_64F);
    f.flat = flatten(intensity(*p, level_), o_.flatten_sigma);
    f.plain = intensity(*p, o_.duplicate_level);
    plain_scale_ = p->levels[std::size_t(o_.duplicate_level)].scale;
    fine_scale_ = p->levels[std::size_t(shift_level_)].scale;
    scale_ = p->levels[std::size_t(level_)].scale;
    if (window_.empty() || window_.size() != f.fine.size())
      cv::createHanningWindow(window_, f.fine.size(), CV_64F);
    // Windowed here, once per frame. cv::phaseCorrelate given a window multiplies it into its
    // inputs in place when their size needs no DFT padding (640x480 does not): a frame kept as the
    // next pair's first image would be windowed twice, and then no pair of frames, a duplicate
    // least of all, agrees (1 - response 0.13 for duplicates instead of 0.01).
    f.fine = f.fine.mul(window_);
    return f;
  }

  PairMeasure pair(const Frame& a, const Frame& b) {
    PairMeasure m;
    double response = 0.0;
    const cv::Point2d d = cv::phaseCorrelate(a.fine, b.fine, cv::noArray(), &response);
    m.sameness = response;
    m.shift = refine_shift(a.plain, b.plain, Eigen::Vector2d(d.x / fine_scale_, d.y / fine_scale_));
    const cv::Mat aw = shifted(a.flat, m.shift.x() * scale_, m.shift.y() * scale_);
    const cv::Rect r = interior(b.flat, int(std::ceil(2.0 + m.shift.cwiseAbs().maxCoeff() * scale_)));
    const cv::Mat diff = b.flat(r) - aw(r);
    m.residual = rms(diff);
    m.dissimilarity = 1.0 - correlation(b.flat(r), aw(r));
    // Motion: pixels beyond motion_sigmas of the pair's own noise (MAD of the difference).
    cv::Mat ad = cv::abs(diff);
    std::vector<double> v(ad.begin<float>(), ad.end<float>());
    const double sigma = std::max(1.4826 * median_of(v), 1e-6);
    m.motion = double(cv::countNonZero(ad > o_.motion_sigmas * sigma)) / double(ad.total());
    // Local change against the frame's own spread (normalised or not).
    {
      const double s = plain_scale_;
      const cv::Mat ap = shifted(a.plain, m.shift.x() * s, m.shift.y() * s);
      const cv::Rect rp = interior(b.plain, int(std::ceil(2.0 + m.shift.cwiseAbs().maxCoeff() * s)));
      cv::Scalar mean, spread;
      cv::meanStdDev(b.plain(rp), mean, spread);
      const cv::Mat dp = cv::abs(b.plain(rp) - ap(rp));
      m.changed = double(cv::countNonZero(dp > o_.duplicate_change * spread[0])) / double(dp.total());
    }
    return m;
  }

  // The phase-correlation peak is a weighted centroid of a few bins: a figure moving a pixel or
  // two against the wall pulls it. A few robust Gauss-Newton steps on the translation (Tukey
  // weights: the moving figure is an outlier) leave the shift of the static scene.
  // Started from the phase-correlation peak and from no shift; the result that matches most of
  // the image (least median residual) wins: across a left-out frame the figure can own the peak.
  Eigen::Vector2d refine_shift(const cv::Mat& a, const cv::Mat& b, Eigen::Vector2d shift) const {
    double ra = 0.0, rb = 0.0;
    const Eigen::Vector2d da = refine_from(a, b, shift, ra), db = refine_from(a, b, Eigen::Vector2d::Zero(), rb);
    return rb < ra ? db : da;
  }

  Eigen::Vector2d refine_from(const cv::Mat& a, const cv::Mat& b, Eigen::Vector2d shift, double& residual) const {
    const double s = plain_scale_;
    Eigen::Vector2d d = shift * s;  // in duplicate_level pixels
    residual = std::numeric_limits<double>::infinity();
    for (int it = 0; it < 6; ++it) {
      const cv::Mat aw = shifted(a, d.x(), d.y());
      const cv::Rect r = interior(b, int(std::ceil(3.0 + d.cwiseAbs().maxCoeff())));
      cv::Mat gx, gy;
      cv::Sobel(aw, gx, CV_32F, 1, 0, 3, 0.125);
      cv::Mat e = b(r) - aw(r);
      gx = gx(r);
      cv::Sobel(aw, gy, CV_32F, 0, 1, 3, 0.125);
      gy = gy(r);
      cv::Mat ae = cv::abs(e);
      std::vector<double> v(ae.begin<float>(), ae.end<float>());
      residual = median_of(v);
      const double c = 4.685 * std::max(1.4826 * residual, 1e-6);
      Eigen::Matrix2d H = Eigen::Matrix2d::Zero();
      Eigen::Vector2d g = Eigen::Vector2d::Zero();
      for (int y = 0; y < e.rows; ++y) {
        const float *pe = e.ptr<float>(y), *px = gx.ptr<float>(y), *py = gy.ptr<float>(y);
        for (int x = 0; x < e.cols; ++x) {
          const double u = pe[x] / c;
          if (std::abs(u) >= 1.0) continue;
          const double w = (1 - u * u) * (1 - u * u);
          H(0, 0) += w * px[x] * px[x];
          H(0, 1) += w * px[x] * py[x];
          H(1, 1) += w * py[x] * py[x];
          g(0) += w * px[x] * pe[x];
          g(1) += w * py[x] * pe[x];
        }
      }
      H(1, 0) = H(0, 1);
      const double det = H(0, 0) * H(1, 1) - H(0, 1) * H(1, 0);
      if (!(det > 1e-12)) break;
      // shifted(a, d + step) ~ aw - grad(aw) . step, so the residual e + grad . step is least at:
      const Eigen::Vector2d step(-(H(1, 1) * g(0) - H(0, 1) * g(1)) / det, -(H(0, 0) * g(1) - H(1, 0) * g(0)) / det);
      d += step;
      if (step.norm() < 1e-3) break;
    }
    // A refinement that wandered off (no texture) keeps the phase-correlation estimate.
    if (!((d / s - shift).norm() < 1.0)) {  // wandered off (no texture, or far from its start)
      residual = std::numeric_limits<double>::infinity();
      return shift;
    }
    const cv::Mat aw = shifted(a, d.x(), d.y());
    const cv::Rect r = interior(b, int(std::ceil(3.0 + d.cwiseAbs().maxCoeff())));
    cv::Mat ae = cv::abs(b(r) - aw(r));
    residual = median_of(std::vector<double>(ae.begin<float>(), ae.end<float>()));
    return d / s;
  }

  // Best a*prev + (1-a)*next for `cur` (prev, next already aligned to cur): residuals of the mix
  // and of prev and next alone; correlation of prev with next.
  struct Mix {
    double a = 0.0, mix = 0.0, prev = 0.0, next = 0.0, prev_next = 0.0;
  };
  Mix mix(const cv::Mat& prev, const cv::Mat& cur, const cv::Mat& next) const {
    Mix x;
    const cv::Mat pn = prev - next, cn = cur - next;
    const double den = pn.dot(pn);
    x.a = den > 1e-12 ? pn.dot(cn) / den : 0.5;
    x.a = std::min(1.0, std::max(0.0, x.a));
    x.mix = rms(cn - x.a * pn);
    x.prev = rms(cur - prev);
    x.next = rms(cn);
    x.prev_next = 1.0 - correlation(prev, next);
    return x;
  }

  double scale() const { return scale_; }

 private:
  Clip& clip_;
  const DamageOptions& o_;
  int level_, shift_level_;
  double scale_ = 1.0, fine_scale_ = 1.0, plain_scale_ = 1.0;
  cv::Mat window_;
};

void check_options(const DamageOptions& o) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("damage options: " + what); };
  if (!(o.flatten_sigma > 0)) bad("flatten_sigma must be > 0");
  if (!(o.duplicate_ratio >= 0 && o.duplicate_ratio < 1)) bad("duplicate_ratio must be in [0, 1)");
  if (!(o.motion_sigmas > 0)) bad("motion_sigmas must be > 0");
  if (!(o.duplicate_change > 0) || !(o.duplicate_max_changed >= 0)) bad("duplicate_change must be > 0, duplicate_max_changed >= 0");
  if (!(o.blank_ratio >= 0 && o.blank_ratio < 1)) bad("blank_ratio must be in [0, 1)");
  if (!(o.ghost_ratio > 0 && o.ghost_ratio < 1)) bad("ghost_ratio must be in (0, 1)");
  if (!(o.ghost_min_mix >= 0 && o.ghost_min_mix < 0.5)) bad("ghost_min_mix must be in [0, 0.5)");
  if (!(o.splice_mads > 0) || !(o.splice_min > 0)) bad("splice_mads and splice_min must be > 0");
  if (!(o.flicker_tolerance > 0)) bad("flicker_tolerance must be > 0");
  if (o.jitter_window < 1) bad("jitter_window must be >= 1");
}

}  // namespace

DamageReport analyse_damage(Clip& clip, int first, int last, const DamageOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  check_options(o);
  if (last < 0) last = clip.frame_count() - 1;
  if (first < 0 || first > last || last >= clip.frame_count())
    throw std::invalid_argument(clip.path() + ": damage range " + std::to_string(first) + "-" + std::to_string(last) +
                                " is outside the clip's frames 0-" + std::to_string(clip.frame_count() - 1));
  const auto p0 = clip.frame(first);
  const int levels = int(p0->levels.size());
  int level = o.level;
  if (level < 0) {
    level = 0;
    while (level + 1 < levels && p0->levels[std::size_t(level + 1)].width >= 120) ++level;
  }
  if (level >= levels || o.shift_level < 0 || o.shift_level >= levels || o.duplicate_level < 0 || o.duplicate_level >= levels)
    throw std::invalid_argument(clip.path() + ": damage level " + std::to_string(level) + " / shift_level " +
                                std::to_string(o.shift_level) + " / duplicate_level " + std::to_string(o.duplicate_level) + " past the clip's " + std::to_string(levels) +
                                " pyramid levels");
  Analyser an(clip, o, level, o.shift_level);
  const int n = last - first + 1;
  DamageReport rep;
  rep.first = first;
  rep.last = last;
  rep.level = level;
  rep.shift_level = o.shift_level;
  rep.frames.resize(std::size_t(n));
  std::vector<Analyser::Mix> mixes(static_cast<std::size_t>(n));
  std::vector<bool> mixed(static_cast<std::size_t>(n), false);

  // One pass in order (each frame decoded once): raw statistics, the pair with the previous
  // frame, and the mix fit of the middle frame of every three.
  Frame prev2, prev;
  PairMeasure last_pair;
  for (int i = first; i <= last; ++i) {
    FrameDamage& fd = rep.frames[std::size_t(i - first)];
    fd.frame = i;
    Frame cur = an.load(i);  // decodes the frame (in order: no seeking), then its raw stats are known
    const Clip::RawStats rs = clip.raw_stats(i);
    fd.raw_mean = rs.mean;
    fd.raw_stddev = rs.stddev;
    if (prev.index >= 0) {
      const PairMeasure m = an.pair(prev, cur);
      fd.shift_px = m.shift;
      fd.sameness = m.sameness;
      fd.motion = m.motion;
      fd.changed = m.changed;
      fd.dissimilarity = m.dissimilarity;
      if (prev2.index >= 0) {
        // prev2 and cur brought to prev's position by the measured shifts.
        const double s = an.scale();
        const Eigen::Vector2d a = last_pair.shift * s, b = m.shift * s;
        const cv::Mat p2 = shifted(prev2.flat, a.x(), a.y());
        const cv::Mat nx = shifted(cur.flat, -b.x(), -b.y());
        const cv::Rect r = interior(prev.flat, int(std::ceil(2.0 + std::max(a.cwiseAbs().maxCoeff(), b.cwiseAbs().maxCoeff()))));
        mixes[std::size_t(i - 1 - first)] = an.mix(p2(r), prev.flat(r), nx(r));
        mixed[std::size_t(i - 1 - first)] = true;
      }
      last_pair = m;
    }
    prev2 = std::move(prev);
    prev = std::move(cur);
  }

  // Clip-wide floors.
  std::vector<double> u, dis, sd, res;
  for (int k = 0; k < n; ++k) {
    const FrameDamage& fd = rep.frames[std::size_t(k)];
    sd.push_back(fd.raw_stddev);
    if (k > 0) {
      u.push_back(1.0 - fd.sameness);
      dis.push_back(fd.dissimilarity);
    }
    if (mixed[std::size_t(k)]) res.push_back(mixes[std::size_t(k)].prev);
  }
  rep.noise_floor = std::max(median_of(u), 1e-6);
  rep.median_dissimilarity = median_of(dis);
  rep.mad_dissimilarity = mad_of(dis, rep.median_dissimilarity);
  rep.median_stddev = median_of(sd);
  const double median_residual = median_of(res);
  const double cut = std::max(o.splice_min, rep.median_dissimilarity + o.splice_mads * rep.mad_dissimilarity);

  auto F = [&](int k) -> FrameDamage& { return rep.frames[std::size_t(k)]; };
  for (int k = 0; k < n; ++k)
    F(k).blank = F(k).raw_stddev < std::max(o.blank_min_stddev, o.blank_ratio * rep.median_stddev);

  // Cuts: a pair k-1 -> k unlike the clip's pairs. Frame k starts a run when k -> k+1 is an
  // ordinary pair; a lone frame whose neighbours match each other is foreign.
  std::vector<bool> unlike(std::size_t(n), false);
  for (int k = 1; k < n; ++k) unlike[std::size_t(k)] = !F(k).blank && !F(k - 1).blank && F(k).dissimilarity > cut;
  for (int k = 1; k < n; ++k) {
    if (!unlike[std::size_t(k)]) continue;
    const bool next_unlike = k + 1 < n && unlike[std::size_t(k + 1)];
    if (next_unlike && mixed[std::size_t(k)] && mixes[std::size_t(k)].prev_next <= cut) {
      F(k).foreign = true;
      unlike[std::size_t(k + 1)] = false;  // the return to the run is no new run
    } else if (!next_unlike) {
      F(k).splice = true;
    }
  }

  // Duplicates: the grain agrees too. A repeat of a repeat names the first of the run.
  for (int k = 1; k < n; ++k) {
    FrameDamage& fd = F(k);
    if (fd.blank || F(k - 1).blank || fd.splice || fd.foreign) continue;
    if (1.0 - fd.sameness < o.duplicate_ratio * rep.noise_floor && fd.changed <= o.duplicate_max_changed) {
      const FrameDamage& before = F(k - 1);
      fd.duplicate_of = before.duplicate_of >= 0 ? before.duplicate_of : before.frame;
    }
  }

  // Ghosts: judged where the neighbours differ and neither is a copy of the frame.
  for (int k = 1; k + 1 < n; ++k) {
    FrameDamage& fd = F(k);
    if (!mixed[std::size_t(k)] || fd.blank || fd.duplicate_of >= 0 || fd.splice || fd.foreign) continue;
    if (F(k - 1).blank || F(k + 1).blank || F(k + 1).duplicate_of >= 0 || F(k + 1).splice) continue;
    const Analyser::Mix& x = mixes[std::size_t(k)];
    const bool moving = std::min(x.prev, x.next) >= o.ghost_min_change * median_residual;
    if (moving && x.a >= o.ghost_min_mix && x.a <= 1.0 - o.ghost_min_mix &&
        x.mix < o.ghost_ratio * std::min(x.prev, x.next)) {
      fd.ghost = true;
      fd.ghost_mix = x.a;
    }
  }

  // Flicker: raw brightness against the mean of the neighbours that are not blank.
  for (int k = 0; k < n; ++k) {
    FrameDamage& fd = F(k);
    if (fd.blank) continue;
    double m = 0, s = 0;
    int c = 0;
    for (int j : {k - 1, k + 1})
      if (j >= 0 && j < n && !F(j).blank) {
        m += F(j).raw_mean;
        s += F(j).raw_stddev;
        ++c;
      }
    if (c == 0) continue;
    fd.gain = m > 1e-9 ? fd.raw_mean / (m / c) : 1.0;
    fd.contrast = s > 1e-9 ? fd.raw_stddev / (s / c) : 1.0;
    fd.flicker = std::abs(fd.gain - 1.0) > o.flicker_tolerance || std::abs(fd.contrast - 1.0) > o.flicker_tolerance;
  }

  // Shifts: the path of the image accumulated over the frames a tracker keeps (a blank or foreign
  // frame's shift is meaningless, a splice restarts it); jitter is the path minus its running
  // median inside the run. A pair that spans a left-out frame is measured directly.
  std::vector<Eigen::Vector2d> path(std::size_t(n), Eigen::Vector2d::Zero());
  std::vector<bool> kept(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) kept[std::size_t(k)] = !(F(k).blank || F(k).foreign);
  int prev_kept = -1;
  std::vector<int> run_start(std::size_t(n), 0);
  int start = 0;
  for (int k = 0; k < n; ++k) {
    if (F(k).splice) {
      start = k;
      prev_kept = -1;
    }
    run_start[std::size_t(k)] = start;
    if (!kept[std::size_t(k)]) continue;
    if (prev_kept >= 0) {
      Eigen::Vector2d step = F(k).shift_px;
      if (prev_kept != k - 1) {  // measured across the left-out frames
        const Frame a = an.load(first + prev_kept), b = an.load(first + k);
        step = an.pair(a, b).shift;
      }
      path[std::size_t(k)] = path[std::size_t(prev_kept)] + step;
      F(k).shift_px = step;
    } else {
      F(k).shift_px.setZero();
    }
    prev_kept = k;
  }
  for (int k = 0; k < n; ++k) {
    if (!kept[std::size_t(k)]) {
      F(k).shift_px.setZero();
      continue;
    }
    std::vector<double> xs, ys;
    for (int j = std::max(run_start[std::size_t(k)], k - o.jitter_window); j <= std::min(n - 1, k + o.jitter_window); ++j)
      if (kept[std::size_t(j)] && run_start[std::size_t(j)] == run_start[std::size_t(k)] && F(j).duplicate_of < 0) {
        xs.push_back(path[std::size_t(j)].x());
        ys.push_back(path[std::size_t(j)].y());
      }
    if (xs.empty()) continue;
    F(k).offset_px = path[std::size_t(k)] - Eigen::Vector2d(median_of(xs), median_of(ys));
  }
  // A shift "from the previous kept frame": duplicates are left out by a tracker too.
  prev_kept = -1;
  for (int k = 0; k < n; ++k) {
    if (F(k).splice) prev_kept = -1;
    const bool keep = kept[std::size_t(k)] && F(k).duplicate_of < 0 && !F(k).ghost;
    if (!kept[std::size_t(k)]) continue;
    F(k).shift_px = prev_kept >= 0 ? Eigen::Vector2d(path[std::size_t(k)] - path[std::size_t(prev_kept)])
                                   : Eigen::Vector2d::Zero();
    if (keep) prev_kept = k;
  }
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace reenact
