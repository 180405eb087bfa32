// The fuzz input read as a stream of numbers (shared by the fuzz targets). Doubles come raw
// (any bit pattern: NaN, inf, denormals) or as a small byte scaled into a plausible range, so
// the fuzzer reaches both the checks and the code behind them. Past the end everything is 0.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace reenact_fuzz {

struct Input {
  const std::uint8_t* p;
  std::size_t n;
  std::uint8_t byte() {
    if (!n) return 0;
    --n;
    return *p++;
  }
  double raw() {
    double v = 0;
    if (n >= sizeof v) {
      std::memcpy(&v, p, sizeof v);
      p += sizeof v;
      n -= sizeof v;
    }
    return v;
  }
  double num(double lo, double hi) {
    const std::uint8_t mode = byte();
    if (mode < 16) return raw();  // anything at all
    return lo + (hi - lo) * (byte() / 255.0);
  }
  int i32() {
    std::uint32_t v = 0;
    for (int k = 0; k < 4; ++k) v = (v << 8) | byte();
    return static_cast<int>(v);
  }
  int small(int lo, int hi) { return lo + byte() % (hi - lo + 1); }
};

}  // namespace reenact_fuzz
