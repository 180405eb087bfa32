// libFuzzer target: the clip reader with untrusted parameters. Crop rectangles, scales, pyramid
// levels, cache sizes and frame numbers come from shot files, the add-on's panels and Python;
// whatever they are, Clip must answer or throw (invalid_argument / out_of_range / runtime_error),
// never read out of bounds or abort. Frames are read in a fuzzed order, so the decoder's
// seek/grab bookkeeping and the LRU cache are exercised too. The clip itself is a small MJPG
// AVI written once at start-up (12 frames, 96x64, a moving gradient).
//
//   cmake --build build-fuzz --target fuzz_clip && build-fuzz/fuzz_clip -max_total_time=60
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <unistd.h>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "reenact/frames.hpp"

#include "fuzz_input.hpp"

using namespace reenact;

namespace {

std::string g_path;

using reenact_fuzz::Input;

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  g_path = "/tmp/reenact_fuzz_clip_" + std::to_string(getpid()) + ".avi";
  cv::VideoWriter w(g_path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10, cv::Size(96, 64));
  for (int t = 0; t < 12; ++t) {
    cv::Mat img(64, 96, CV_8UC3);
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 96; ++x) img.at<cv::Vec3b>(y, x) = cv::Vec3b::all(static_cast<unsigned char>((x * 3 + y + 9 * t) & 255));
    w.write(img);
  }
  w.release();
  std::atexit([] { std::remove(g_path.c_str()); });
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Input in{data, size};
  ClipOptions o;
  const std::uint8_t mode = in.byte();
  if (mode & 1) o.crop = cv::Rect(in.i32(), in.i32(), in.i32(), in.i32());        // anything
  else if (mode & 2) o.crop = cv::Rect(in.small(-4, 100), in.small(-4, 70), in.small(-4, 100), in.small(-4, 70));
  const std::uint8_t s = in.byte();
  o.scale = s < 8 ? std::ldexp(1.0, in.small(-30, 30)) : 0.05 + 3.0 * s / 255.0;
  // Legal but large outputs (up to 16384 px a side) only cost time here; sizes past the limit
  // still reach Clip's check.
  if (96 * o.scale > 1024 && 96 * o.scale <= 16384) return 0;
  o.levels = in.small(-1, 12);
  o.cache_frames = static_cast<std::size_t>(in.small(0, 6));
  try {
    Clip clip(g_path, o);
    for (int k = in.small(0, 12); k > 0; --k) {
      const std::uint8_t c = in.byte();
      const int f = c < 16 ? in.i32() : in.small(-2, 14);  // mostly near the clip, sometimes anywhere
      try {
        if (c & 1) {
          auto p = clip.frame(f);
          float out[3];
          for (const auto& l : p->levels) l.sample(l.width * 0.5, l.height * 0.5, out);
        } else {
          clip.grey(f);
        }
      } catch (const std::out_of_range&) {
      }
      if (c == 255) clip.reserve(static_cast<std::size_t>(in.small(0, 20)));
    }
  } catch (const std::invalid_argument&) {
  } catch (const std::runtime_error&) {
  }
  return 0;
}
