// Old-film damage, frame by frame: duplicated frames, gate jitter (the whole image shifted), blank
// frames, ghosted frames (a mix of the neighbours), splices (a cut to other footage), foreign
// single frames and flicker. Measured on a Clip's normalised pyramid levels against the clip's own
// noise floor (medians and MADs over the analysed frames), so the thresholds are ratios, not
// intensities. The report says what each frame is; what to do about it (bridge, compensate,
// split) is decided from it in Python (reenact/core/damage.py).
#pragma once

#include <Eigen/Core>

#include <vector>

#include "reenact/frames.hpp"

namespace reenact {

struct DamageOptions {
  // Pyramid level for the comparisons of image content (motion, dissimilarity, ghosts); -1: the
  // coarsest level at least 120 pixels wide (160x120 for a 640x480 clip).
  int level = -1;
  // Pyramid level of the phase correlation that measures the global shift and the frames'
  // sameness (a shift is reported in level-0 pixels either way). Level 0: the grain that tells a
  // duplicate from a still frame lives at the finest scale; on the old film a level-1 response no
  // longer separates them.
  int shift_level = 0;
  // Slow shading (uneven flicker, vignetting) is removed before comparing content: each image
  // minus its Gaussian blur of this sigma, in pixels of `level`.
  double flatten_sigma = 6.0;

  // Duplicate: phase correlation sees all of the whitened spectrum agree, film grain included.
  // Two real consecutive frames share the picture but not the grain, so 1 - response is the
  // clip's noise floor there; a duplicate's is this fraction of the floor (median over the clip)
  // or less. A still actor leaves the grain's share, so still frames stay above it. (On the old
  // film the annotated repeats lie at -0.05..0.25 of its 0.14 floor, one at 0.33; real frames
  // whose static blocks the codec copied reach 0.19, which the `changed` test below rejects.)
  double duplicate_ratio = 0.3;
  // ...and nothing moved: a video codec copies the grain of static blocks from the frame before,
  // so a real frame in which only a small figure moves agrees almost as well as a repeat. A
  // duplicate changes by more than duplicate_change of the frame's spread (pyramid level
  // duplicate_level, aligned by the measured shift) in at most duplicate_max_changed of its
  // pixels (dust, a scratch). On the old film repeats change 0-60 full-size pixels, a gendarme
  // stepping at the frame's edge 200-450.
  int duplicate_level = 1;
  double duplicate_change = 0.6;
  double duplicate_max_changed = 3e-4;

  // Motion: a pixel of `level` changed when |difference| exceeds this many noise sigmas (the
  // pair's MAD; the moving figure is a minority of the frame).
  double motion_sigmas = 5.0;

  // Blank: raw spread (before normalisation) below this fraction of the clip's median spread, or
  // below blank_min_stddev in [0, 1] of the source range.
  double blank_ratio = 0.25;
  double blank_min_stddev = 0.01;

  // Ghost: the best mix a*prev + (1-a)*next leaves at most this fraction of the smaller of the
  // residuals against prev and next alone, with a in [ghost_min_mix, 1 - ghost_min_mix].
  double ghost_ratio = 0.5;
  double ghost_min_mix = 0.2;
  // ...and the neighbours differ: their residual is at least this many times the clip's median
  // residual of a consecutive pair (no ghost is judged where nothing moves). A real frame's own
  // grain keeps its mix residual near 0.9 of the single ones, so a small change is still safe.
  // (0.5 missed a third of the ghosts added to vtest.avi in bench/damage_inject.py seed 17, whose
  // walkers move little at 10 fps; 0.25 chosen there, seed 2026 is the held-out check.)
  double ghost_min_change = 0.25;

  // Splice: dissimilarity (1 - correlation of the flattened images) above the clip's median
  // plus splice_mads MADs and above splice_min; the frame starts a run that continues (the next
  // frame is like it, the previous one unlike the next).
  double splice_mads = 10.0;
  double splice_min = 0.35;

  // Flicker: raw brightness or spread off the mean of the neighbours by more than this fraction.
  double flicker_tolerance = 0.25;

  // Jitter is the frame's shift from the steady position: the accumulated shift minus its running
  // median over this many frames on each side (a slow drift or pan is not jitter).
  int jitter_window = 7;
};

struct FrameDamage {
  int frame = 0;           // clip frame (0-based)
  int duplicate_of = -1;   // earlier frame this one repeats (the first of the run), -1 if none
  Eigen::Vector2d shift_px = Eigen::Vector2d::Zero();   // image shift from the previous kept frame, level-0 px
  Eigen::Vector2d offset_px = Eigen::Vector2d::Zero();  // shift from the steady position (jitter), level-0 px
  bool blank = false;      // near-constant frame (flash, black frame, clear leader)
  bool ghost = false;      // a mix of its neighbours (double exposure, frame blending)
  double ghost_mix = 0.0;  // a of the fit a*prev + (1-a)*next when ghost
  bool splice = false;     // starts a new run: unlike the frame before, like the frames after
  bool foreign = false;    // one frame unlike both neighbours, which match each other
  double gain = 1.0;       // raw mean / mean of the neighbours' (flicker)
  double contrast = 1.0;   // raw spread / mean of the neighbours'
  bool flicker = false;    // gain or contrast off by more than flicker_tolerance

  // The measures behind the decisions, for reports and tests.
  double sameness = 0.0;       // phase-correlation response against the previous frame (1: identical)
  double motion = 0.0;         // fraction of pixels that changed against the previous frame
  double changed = 0.0;        // fraction of pixels off by more than duplicate_change (see DamageOptions)
  double dissimilarity = 0.0;  // 1 - correlation against the previous frame
  double raw_mean = 0.0, raw_stddev = 0.0;
};

struct DamageReport {
  int first = 0, last = -1;
  std::vector<FrameDamage> frames;  // first..last
  // Clip-wide floors the ratios refer to (medians over the analysed pairs).
  double noise_floor = 0.0;           // median 1 - sameness of consecutive pairs
  double median_dissimilarity = 0.0, mad_dissimilarity = 0.0;
  double median_stddev = 0.0;         // median raw spread
  int level = 0, shift_level = 0;
  double seconds = 0.0;               // wall time of the analysis, decoding included
};

// Analyses clip frames first..last (inclusive; last < 0: to the end). Throws
// std::invalid_argument for a bad range or options, and what the Clip throws for a frame that
// cannot be decoded (naming file and frame).
DamageReport analyse_damage(Clip& clip, int first, int last, const DamageOptions& options = DamageOptions());

}  // namespace reenact
