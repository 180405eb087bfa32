#include "reenact/robust_loss.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace reenact {

double Tukey::total_cost(const VecX& r, int n, const VecX& valid) const {
  double c = 0;
  for (int i = 0; i < n; ++i) c += valid[i] > 0 ? cost(r[i]) : outlier_cost();
  return c;
}

void Tukey::reweigh(const VecX& r, int n, VecX& w) const {
  for (int i = 0; i < n; ++i)
    if (w[i] > 0) w[i] = weight(r[i]);
}

double robust_sigma(const VecX& r, int n, const VecX& w) {
  thread_local std::vector<double> a;  // no allocation per call in the per-frame loop
  a.clear();
  for (int i = 0; i < n; ++i)
    if (w[i] > 0) a.push_back(std::abs(r[i]));
  if (a.empty()) return 0.0;
  std::nth_element(a.begin(), a.begin() + a.size() / 2, a.end());
  return std::max(1.4826 * a[a.size() / 2], 2e-3);
}

}  // namespace reenact
