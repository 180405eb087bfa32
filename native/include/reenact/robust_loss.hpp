// The robust loss of the tracker's image terms (layer "robust loss"): Tukey's biweight at a
// scale taken from the residuals' median absolute deviation. The per-frame estimate and the
// interval solve's pair and anchor terms all use this one; a new robust term (2D detections
// weighted by their confidence) should too.
#pragma once

#include "reenact/body.hpp"

namespace reenact {

// Tukey's biweight with cutoff k: weight (1 - (r/k)^2)^2 and cost k^2/6 (1 - (1 - (r/k)^2)^3)
// for |r| < k; weight 0 and the constant cost k^2/6 beyond, so a step gains nothing by pushing
// a point further out, and a point lost from view is charged as an outlier.
struct Tukey {
  double k = -1.0;  // < 0: not chosen yet (see robust_sigma)

  double weight(double r) const {
    const double u = r / k;
    return std::abs(u) < 1 ? (1 - u * u) * (1 - u * u) : 0.0;
  }
  double cost(double r) const {
    const double u = r / k;
    return std::abs(u) < 1 ? outlier_cost() * (1 - std::pow(1 - u * u, 3)) : outlier_cost();
  }
  double outlier_cost() const { return k * k / 6.0; }

  // Sum of the costs of r[0..n): entries with valid[i] <= 0 (left the image) as outliers.
  double total_cost(const VecX& r, int n, const VecX& valid) const;
  // w[i] <- weight(r[i]) where w[i] > 0 (the others stay 0): one IRLS reweighting.
  void reweigh(const VecX& r, int n, VecX& w) const;
};

// Robust sigma of r[0..n) over the entries with w[i] > 0: 1.4826 x median |r|, at least 2e-3
// (a perfect fit must not make every point an outlier); 0 when no entry counts.
double robust_sigma(const VecX& r, int n, const VecX& w);

}  // namespace reenact
