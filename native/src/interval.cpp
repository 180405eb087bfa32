#include "reenact/interval.hpp"

#include <Eigen/Cholesky>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace reenact {

bool solve_block_banded(const std::vector<std::vector<MatX>>& blocks, const std::vector<VecX>& g,
                        std::vector<VecX>& x) {
  const int w = int(blocks.size()) - 1;
  const int N = int(g.size());
  // Lb[k][t] = L(t + k, t), the block Cholesky factor of the same band.
  std::vector<std::vector<MatX>> Lb(w + 1, std::vector<MatX>(N));
  std::vector<Eigen::LLT<MatX>> llt(N);
  for (int t = 0; t < N; ++t) {
    MatX S = blocks[0][t];
    for (int k = 1; k <= w && t - k >= 0; ++k) S.noalias() -= Lb[k][t - k] * Lb[k][t - k].transpose();
    llt[t].compute(S);
    if (llt[t].info() != Eigen::Success) return false;
    Lb[0][t] = llt[t].matrixL();
    for (int k = 1; k <= w && t + k < N; ++k) {
      MatX C = blocks[k][t].transpose();
      for (int j = 1; j <= w && t - j >= 0 && k + j <= w; ++j)
        C.noalias() -= Lb[k + j][t - j] * Lb[j][t - j].transpose();
      // L(t+k, t) = C L_tt^{-T}
      Lb[k][t] = llt[t].matrixL().solve(C.transpose()).transpose();
    }
  }
  std::vector<VecX> y(N);
  for (int t = 0; t < N; ++t) {
    VecX r = g[t];
    for (int k = 1; k <= w && t - k >= 0; ++k) r.noalias() -= Lb[k][t - k] * y[t - k];
    y[t] = llt[t].matrixL().solve(r);
  }
  x.assign(N, VecX());
  for (int t = N - 1; t >= 0; --t) {
    VecX r = y[t];
    for (int k = 1; k <= w && t + k < N; ++k) r.noalias() -= Lb[k][t].transpose() * x[t + k];
    x[t] = llt[t].matrixU().solve(r);
  }
  return true;
}

namespace {

Pose blend(const Model& model, const Pose& a, const Pose& b, double w) {
  return integrate(model, a, w * difference(model, a, b));
}


// ---------------------------------------------------------------------------------------------
// The image terms' state: sample points, their intensities and rows, per frame or frame pair.

// Photometric pair term between frames t (points sampled visible at Q_t) and t + 1:
//   r_i = I_{t+1}(pi_{t+1}(p_i(Q_{t+1}))) - I_t(pi_t(p_i(Q_t)))
// with rows for both poses. Accumulates into the band (blocks at local indices i, i + 1).
struct PairTerm {
  Eigen::VectorXi seg;
  Points3 p0, p1;
  VecX I0, I1, gx0, gy0, gx1, gy1, r, w, valid;
  MatX A0, A1;
  Tukey loss;  // scale chosen once per level
  std::vector<VisiblePoint> vis;
  bool have_vis = false;

  double evaluate(const Model& model, const TrackSettings& s, PointSampler& sampler, const Data& d0,
                  const Data& d1, const ImageLevel& L0, const ImageLevel& L1, const Camera& c0, const Camera& c1,
                  const Camera& c0_full, bool with_rows, int& inliers, double& rms) {
    // The visible set is taken once per level: the poses move little while refining, and the
    // z-buffer is the costly part.
    if (!have_vis) {
      vis = sampler.sample(model, d0, c0_full);
      have_vis = true;
    }
    const int cap = int(vis.size());
    seg.resize(cap);
    p0.resize(cap, 3);
    p1.resize(cap, 3);
    for (VecX* v : {&I0, &I1, &gx0, &gy0, &gx1, &gy1, &r, &w, &valid}) v->resize(cap);
    const double gmin = s.min_gradient / L0.scale;
    int n = 0;
    for (const VisiblePoint& sp : vis) {
      const Vec3 a = d0.world_from_segment[sp.segment] * sp.p_segment;
      const Vec3 ac = c0.cam_from_world * a;
      float v0[3];
      if (!L0.sample(c0.f * ac.x() / ac.z() + c0.cx, c0.f * ac.y() / ac.z() + c0.cy, v0)) continue;
      if (double(v0[1]) * v0[1] + double(v0[2]) * v0[2] < gmin * gmin) continue;
      const Vec3 b = d1.world_from_segment[sp.segment] * sp.p_segment;
      const Vec3 bc = c1.cam_from_world * b;
      float v1[3];
      if (bc.z() <= 1e-3 || !L1.sample(c1.f * bc.x() / bc.z() + c1.cx, c1.f * bc.y() / bc.z() + c1.cy, v1)) continue;
      seg[n] = sp.segment;
      p0.row(n) = a.transpose();
      p1.row(n) = b.transpose();
      I0[n] = v0[0], gx0[n] = v0[1], gy0[n] = v0[2];
      I1[n] = v1[0], gx1[n] = v1[1], gy1[n] = v1[2];
      r[n] = v1[0] - v0[0];
      w[n] = 1.0;
      ++n;
    }
    inliers = 0;
    rms = 1.0;
    if (n < 8) {
      r.conservativeResize(0);
      return 0.0;
    }
    r.conservativeResize(n);
    w.conservativeResize(n);
    if (loss.k < 0) loss.k = s.robust_scale * std::max(robust_sigma(r, n, w), s.robust_floor);
    double cost = loss.total_cost(r, n, w), sw = 0, swr = 0;
    loss.reweigh(r, n, w);
    for (int i = 0; i < n; ++i) {
      sw += w[i];
      swr += w[i] * r[i] * r[i];
      inliers += w[i] > 0.1;
    }
    // Points lost from view cost as outliers, so shrinking the visible set is not a way out.
    cost += loss.outlier_cost() * (cap - n);
    rms = sw > 0 ? std::sqrt(swr / sw) : 1.0;
    if (with_rows) {
      A0.resize(n, model.nv);
      A1.resize(n, model.nv);
      // Both sides use the mean gradient of the pair (ESM-like), each taken to its own frame.
      VecX ex = 0.5 * (gx0.head(n) + gx1.head(n)), ey = 0.5 * (gy0.head(n) + gy1.head(n));
      gradient_rows(c0, model, d0, seg.head(n), p0.topRows(n), ex, ey, A0);
      gradient_rows(c1, model, d1, seg.head(n), p1.topRows(n), ex, ey, A1);
    }
    return cost;
  }
};

// A keyframe's own appearance: points visible at the keyframe pose and their intensities at
// one level. Every frame of the interval is compared with it directly, so errors do not add up
// frame after frame as they do through the pair terms alone.
struct AnchorTemplate {
  std::vector<int> seg;
  std::vector<Vec3> p_seg;
  std::vector<float> I;

  void build(const Model& model, PointSampler& sampler, const Data& d, const Camera& cam_full, const ImageLevel& L,
             const Camera& cam, double min_gradient) {
    seg.clear();
    p_seg.clear();
    I.clear();
    const double gmin = min_gradient / L.scale;
    for (const VisiblePoint& v : sampler.sample(model, d, cam_full)) {
      const Vec3 pc = cam.cam_from_world * v.p_world;
      float s[3];
      if (!L.sample(cam.f * pc.x() / pc.z() + cam.cx, cam.f * pc.y() / pc.z() + cam.cy, s)) continue;
      if (double(s[1]) * s[1] + double(s[2]) * s[2] < gmin * gmin) continue;
      seg.push_back(v.segment);
      p_seg.push_back(v.p_segment);
      I.push_back(s[0]);
    }
  }
};

// r_i = I_t(pi_t(p_i(Q_t))) - I_key(p_i): rows for Q_t only. Points the z-buffer of Q_t does not
// see (occluded since the keyframe) are left out.
struct AnchorTerm {
  Eigen::VectorXi seg;
  Points3 pw;
  VecX ex, ey, r, w;
  MatX A;
  Tukey loss;  // scale chosen once per level
  std::vector<char> seen;  // per template point: visible at this frame (taken once per level)
  bool have_seen = false;

  void update_seen(const PointSampler& sampler, const AnchorTemplate& T, const Data& d) {
    seen.resize(T.I.size());
    for (std::size_t i = 0; i < T.I.size(); ++i)
      seen[i] = sampler.seen(d.world_from_segment[T.seg[i]] * T.p_seg[i], T.seg[i]);
    have_seen = true;
  }

  double evaluate(const Model& model, const TrackSettings& s, const AnchorTemplate& T, const Data& d,
                  const ImageLevel& L, const Camera& cam, bool with_rows) {
    const int cap = int(T.I.size());
    seg.resize(cap);
    pw.resize(cap, 3);
    for (VecX* v : {&ex, &ey, &r, &w}) v->resize(cap);
    int n = 0;
    for (int i = 0; i < cap; ++i) {
      const Vec3 p = d.world_from_segment[T.seg[i]] * T.p_seg[i];
      if (!seen[i]) continue;
      const Vec3 pc = cam.cam_from_world * p;
      float v[3];
      if (!L.sample(cam.f * pc.x() / pc.z() + cam.cx, cam.f * pc.y() / pc.z() + cam.cy, v)) continue;
      seg[n] = T.seg[i];
      pw.row(n) = p.transpose();
      ex[n] = v[1];
      ey[n] = v[2];
      r[n] = v[0] - T.I[i];
      w[n] = 1.0;
      ++n;
    }
    r.conservativeResize(n);
    w.conservativeResize(n);
    if (n < 8) return 0.0;
    if (loss.k < 0) loss.k = s.robust_scale * std::max(robust_sigma(r, n, w), s.robust_floor);
    double cost = loss.total_cost(r, n, w);
    loss.reweigh(r, n, w);
    cost += loss.outlier_cost() * (cap - n);
    if (with_rows) {
      A.resize(n, model.nv);
      gradient_rows(cam, model, d, seg.head(n), pw.topRows(n), ex.head(n), ey.head(n), A);
    }
    return cost;
  }
};

// The model's outline against the foreground's: r_i = M_t(pi_t(p_i(Q_t))) - 1/2 for points on
// the outline of the body's projection (M the foreground probability), so each outline point
// is drawn onto the 0.5 level of M from whichever side it is (a two-sided silhouette term: a
// one-sided "stay on the foreground" pulls limbs in over the torso). Rows for Q_t only; the
// outline is taken once per level.
struct OutlineTerm {
  std::vector<int> seg;
  std::vector<Vec3> p_seg;
  bool have = false;
  Eigen::VectorXi sg;
  Points3 pw;
  VecX ex, ey, r;
  MatX A;

  void update(const Model& model, PointSampler& sampler, const Data& d, const Camera& cam_full, int max_points) {
    seg.clear();
    p_seg.clear();
    for (const VisiblePoint& v : sampler.contour(model, d, cam_full, max_points)) {
      seg.push_back(v.segment);
      p_seg.push_back(v.p_segment);
    }
    have = true;
  }

  // Cost sum r^2 / 2 (unweighted); rows when asked.
  double evaluate(const Model& model, const Data& d, const ImageLevel& L, const Camera& cam, bool with_rows) {
    const int cap = int(seg.size());
    sg.resize(cap);
    pw.resize(cap, 3);
    for (VecX* v : {&ex, &ey, &r}) v->resize(cap);
    int n = 0;
    double cost = 0;
    for (int i = 0; i < cap; ++i) {
      const Vec3 p = d.world_from_segment[seg[i]] * p_seg[i];
      const Vec3 pc = cam.cam_from_world * p;
      float v[3];
      if (pc.z() <= 1e-3 || !L.sample(cam.f * pc.x() / pc.z() + cam.cx, cam.f * pc.y() / pc.z() + cam.cy, v)) continue;
      sg[n] = seg[i];
      pw.row(n) = p.transpose();
      r[n] = double(v[0]) - 0.5;
      ex[n] = v[1];
      ey[n] = v[2];
      cost += 0.5 * r[n] * r[n];
      ++n;
    }
    r.conservativeResize(n);
    if (with_rows && n > 0) {
      A.resize(n, model.nv);
      gradient_rows(cam, model, d, sg.head(n), pw.topRows(n), ex.head(n), ey.head(n), A);
    }
    return cost;
  }
};

// Adds w * c_i c_j * M to band block (i, j) (i <= j) of a symmetric system.
void add_band(std::vector<std::vector<MatX>>& B, int i, int j, const MatX& M) {
  if (i <= j) B[j - i][i] += M;
  else B[i - j][j] += M.transpose();
}

// How well an interval's frames agree with the images: the pair terms between consecutive
// frames plus each frame against both keyframes' own appearance (what drift shows in), robust
// costs at the finest level with one fixed Tukey scale, so that two solutions compare.
// How well an interval's frames agree with the images: the pair terms between consecutive
// frames plus each frame against both keyframes' own appearance (what drift shows in), robust
// costs at the finest level with one fixed Tukey scale, so that two solutions compare.
double interval_image_cost(const TrackInput& in, const TrackSettings& s, PointSampler& sampler, int a,
                           const std::vector<Pose>& Q) {
  const Model& model = *in.model;
  const int M = int(Q.size()), b = a + M - 1;
  const double k = s.robust_scale * std::max(s.robust_floor, 0.04);
  auto level_of = [&](int t) -> const ImageLevel& {
    auto f = in.clip->frame(t);
    return f->levels[std::min<int>(s.full_level, int(f->levels.size()) - 1)];
  };
  Data d0(model), d1(model), dk(model);
  AnchorTemplate ta, tb;
  forward_kinematics(model, dk, Q[0]);
  const ImageLevel& La = level_of(a);
  ta.build(model, sampler, dk, in.camera(a), La, level_camera(in.camera(a), La.scale), s.min_gradient);
  forward_kinematics(model, dk, Q[M - 1]);
  const ImageLevel& Lb = level_of(b);
  tb.build(model, sampler, dk, in.camera(b), Lb, level_camera(in.camera(b), Lb.scale), s.min_gradient);
  double cost = 0;
  for (int i = 0; i + 1 < M; ++i) {
    const int t = a + i;
    forward_kinematics(model, d0, Q[i]);
    forward_kinematics(model, d1, Q[i + 1]);
    const ImageLevel& L0 = level_of(t);
    const ImageLevel& L1 = level_of(t + 1);
    PairTerm P;
    P.loss.k = k;
    int inl;
    double rms;
    // per point: a solution with fewer visible points (farther, more self-occluded) must not
    // score better for that alone
    const double c = P.evaluate(model, s, sampler, d0, d1, L0, L1, level_camera(in.camera(t), L0.scale),
                                level_camera(in.camera(t + 1), L1.scale), in.camera(t), false, inl, rms);
    cost += c / std::max<std::size_t>(1, P.vis.size());
    if (i == 0) continue;
    sampler.sample(model, d0, in.camera(t));
    for (int side = 0; side < 2; ++side) {
      AnchorTerm T;
      T.loss.k = k;
      const AnchorTemplate& tm = side == 0 ? ta : tb;
      T.update_seen(sampler, tm, d0);
      const double w = side == 0 ? double(b - t) / (b - a) : double(t - a) / (b - a);
      cost += w * T.evaluate(model, s, tm, d0, L0, level_camera(in.camera(t), L0.scale), false) /
              std::max<std::size_t>(1, tm.I.size());
    }
  }
  return cost;
}


// ---------------------------------------------------------------------------------------------
// The full interval solve, in steps: start (passes and starting poses), refine (Gauss-Newton
// over the cost terms below), check (against the tracked frames / the interval's own frames),
// result.

// One keyframe interval [a, b] as the joint solve sees it.
struct Interval {
  const TrackInput& in;
  const TrackSettings& s;
  FrameTracker& tracker;
  int a, b, M;  // M = b - a + 1 frames; local index i is frame a + i
  const Pose& Ka;
  const Pose& Kb;
  const Model& model() const { return *in.model; }
};

// The interval's normal equations, block-banded with bandwidth 2 (B[k][i] = H(i, i + k)), its
// right-hand side and the cost, rebuilt each iteration by the cost terms.
struct NormalEquations {
  std::vector<std::vector<MatX>> B;
  std::vector<VecX> g;
  double cost = 0;

  NormalEquations(int M) : B(3, std::vector<MatX>(M)), g(M) {}
  void clear(int nv) {
    for (auto& band : B)
      for (MatX& m : band) m = MatX::Zero(nv, nv);
    for (VecX& v : g) v = VecX::Zero(nv);
    cost = 0;
  }
  // Adds M to block (i, j) of the symmetric system (either order).
  void add(int i, int j, const MatX& M) { add_band(B, i, j, M); }
};

// What the image terms keep over one pyramid level: visible sets, Tukey scales, the keyframes'
// templates, the outline weight and the photometric scale (fixed per level, so that the costs of
// the level's iterations compare).
struct LevelTerms {
  int level = -1;
  std::vector<PairTerm> pairs;
  AnchorTemplate tmpl_a, tmpl_b;
  std::vector<AnchorTerm> anchors_a, anchors_b;
  std::vector<OutlineTerm> outline;
  double outline_weight = -1;  // an outline row weighs like a photometric row
  double level_diag = -1;      // the photometric scale the other terms' weights use
  DetectionLabels det;         // the detections' labels per frame, decided as the level starts
  double det_unit = 0;         // ...and what one photometric point is worth there
  std::vector<double> depth_w; // the depth prior's weight per frame (fixed per level; empty: not yet)

  explicit LevelTerms(int M) : pairs(M - 1), anchors_a(M), anchors_b(M), outline(M) {}
};

// The poses of one iteration and what the terms report per frame.
struct Iterate {
  int L = 0;                    // pyramid level
  std::vector<Pose> Q;          // the interval's poses (Q[0] = Ka, Q[M-1] = Kb when hard)
  std::vector<Data> data;       // forward kinematics of Q
  bool with_rows = true;        // false: the final evaluation, cost only
  double scale = 0;             // photometric scale: mean diagonal of the image terms' H
  std::vector<double> resid, conf;
  std::vector<int> pts;
};

const ImageLevel& level_of(Clip& clip, int frame, int L) { return clip.frame(frame)->levels[L]; }

// ---- cost terms: each adds its cost, H blocks and g into `eq`. A new term is one function
// here plus one line in accumulate_terms. The image terms come first: their H sets the
// photometric scale that the priors and constraints after them are weighed against.

// Photometric pairs between consecutive frames (the per-frame figures come from these).
void add_pair_terms(const Interval& iv, LevelTerms& lv, Iterate& q, NormalEquations& eq) {
  const Model& model = iv.model();
  for (int i = 0; i + 1 < iv.M; ++i) {
    const int t = iv.a + i;
    auto f0 = iv.in.clip->frame(t), f1 = iv.in.clip->frame(t + 1);
    const ImageLevel& L0 = f0->levels[q.L];
    const ImageLevel& L1 = f1->levels[q.L];
    const Camera c0 = level_camera(iv.in.camera(t), L0.scale), c1 = level_camera(iv.in.camera(t + 1), L1.scale);
    int inl;
    double rms;
    PairTerm& P = lv.pairs[i];
    eq.cost += P.evaluate(model, iv.s, iv.tracker.sampler(), q.data[i], q.data[i + 1], L0, L1, c0, c1,
                          iv.in.camera(t), q.with_rows, inl, rms);
    q.resid[i + 1] = rms;
    q.pts[i + 1] = inl;
    q.conf[i + 1] = P.r.size() ? (double(inl) / P.r.size()) * std::min(1.0, inl / 100.0) / (1.0 + std::pow(rms / 0.05, 2))
                               : 0.0;
    if (!q.with_rows || P.r.size() == 0) continue;
    const int n = int(P.r.size());
    const auto W = P.w.head(n).asDiagonal();
    eq.B[0][i].noalias() += P.A0.transpose() * W * P.A0;
    eq.B[0][i + 1].noalias() += P.A1.transpose() * W * P.A1;
    eq.B[1][i].noalias() -= P.A0.transpose() * W * P.A1;
    const VecX wr = P.w.head(n).cwiseProduct(P.r);
    eq.g[i].noalias() += P.A0.transpose() * wr;
    eq.g[i + 1].noalias() -= P.A1.transpose() * wr;
  }
}

// Anchors: each inner frame against both keyframes' own images, fading with distance (no
// drift accumulates through them).
void add_anchor_terms(const Interval& iv, LevelTerms& lv, Iterate& q, NormalEquations& eq) {
  const TrackSettings& s = iv.s;
  const Model& model = iv.model();
  for (int i = 1; i + 1 < iv.M && s.anchor_weight > 0; ++i) {
    const int t = iv.a + i;
    const ImageLevel& Lt = level_of(*iv.in.clip, t, q.L);
    const Camera ct = level_camera(iv.in.camera(t), Lt.scale);
    if (!lv.anchors_a[i].have_seen || !lv.anchors_b[i].have_seen) {
      iv.tracker.sampler().sample(model, q.data[i], iv.in.camera(t));
      lv.anchors_a[i].update_seen(iv.tracker.sampler(), lv.tmpl_a, q.data[i]);
      lv.anchors_b[i].update_seen(iv.tracker.sampler(), lv.tmpl_b, q.data[i]);
    }
    const double wa = s.anchor_weight * double(iv.b - t) / (iv.b - iv.a);
    const double wb = s.anchor_weight * double(t - iv.a) / (iv.b - iv.a);
    for (int side = 0; side < 2; ++side) {
      AnchorTerm& T = side == 0 ? lv.anchors_a[i] : lv.anchors_b[i];
      const double wgt = side == 0 ? wa : wb;
      eq.cost += wgt * T.evaluate(model, s, side == 0 ? lv.tmpl_a : lv.tmpl_b, q.data[i], Lt, ct, q.with_rows);
      if (!q.with_rows || T.r.size() < 8) continue;
      const int n = int(T.r.size());
      eq.B[0][i].noalias() += wgt * (T.A.transpose() * T.w.head(n).asDiagonal() * T.A);
      eq.g[i].noalias() -= wgt * (T.A.transpose() * T.w.head(n).cwiseProduct(T.r));
    }
  }
}

// The model's outline onto the foreground's (a static camera's silhouette clip).
void add_outline_terms(const Interval& iv, LevelTerms& lv, Iterate& q, NormalEquations& eq) {
  const TrackSettings& s = iv.s;
  if (!iv.in.silhouette || !(s.silhouette_weight > 0)) return;
  const Model& model = iv.model();
  double cost_o = 0, g_o = 0;
  int n_o = 0;
  const bool rows = q.with_rows || lv.outline_weight < 0;
  for (int i = 1; i + 1 < iv.M; ++i) {
    const int t = iv.a + i;
    auto fm = iv.in.silhouette->frame(t);
    const ImageLevel& Lm = fm->levels[std::min<int>(q.L, int(fm->levels.size()) - 1)];
    OutlineTerm& T = lv.outline[i];
    if (!T.have) T.update(model, iv.tracker.sampler(), q.data[i], iv.in.camera(t), s.silhouette_points);
    cost_o += T.evaluate(model, q.data[i], Lm, level_camera(iv.in.camera(t), Lm.scale), rows);
    if (rows)
      for (int k = 0; k < int(T.r.size()); ++k) {
        const double r2 = T.A.row(k).squaredNorm();
        g_o += r2;
        n_o += r2 > 1e-12;  // over the points near an edge: the flat ones carry no row
      }
  }
  if (lv.outline_weight < 0) {
    // fixed once per level, so that costs compare across iterations
    double g_ph = 0;
    int n_ph = 0;
    for (const PairTerm& P : lv.pairs)
      if (P.A0.rows() == P.r.size())
        for (int k = 0; k < int(P.r.size()); ++k) g_ph += P.w[k] * P.A0.row(k).squaredNorm(), ++n_ph;
    lv.outline_weight = (n_ph > 0 && g_o > 0) ? s.silhouette_weight * (g_ph / n_ph) / (g_o / n_o) : 0.0;
  }
  eq.cost += lv.outline_weight * cost_o;
  for (int i = 1; i + 1 < iv.M && q.with_rows && lv.outline_weight > 0; ++i) {
    const OutlineTerm& T = lv.outline[i];
    if (T.r.size() == 0) continue;
    eq.B[0][i].noalias() += lv.outline_weight * (T.A.transpose() * T.A);
    eq.g[i].noalias() -= lv.outline_weight * (T.A.transpose() * T.r);
  }
}

// The photometric scale: mean diagonal of the image terms' H, taken once per level.
double photometric_scale(const Interval& iv, LevelTerms& lv, const Iterate& q, const NormalEquations& eq) {
  const int nv = iv.model().nv;
  double mean_diag = 0;
  for (int i = 0; i < iv.M; ++i) mean_diag += eq.B[0][i].trace();
  mean_diag = std::max(mean_diag / (iv.M * nv), 1e-9);
  if (lv.level_diag < 0 && q.with_rows) lv.level_diag = mean_diag;
  if (lv.level_diag > 0) mean_diag = lv.level_diag;
  return mean_diag;
}

// Smoothness: small acceleration in the increment space, e_t = (Q_{t+1} - Q_t) - (Q_t - Q_{t-1});
// keeps the directions the images do not see calm.
void add_smoothness_term(const Interval& iv, const Iterate& q, NormalEquations& eq) {
  const Model& model = iv.model();
  const int nv = model.nv, M = iv.M;
  const double ws = iv.s.smoothness * q.scale;
  if (!(ws > 0)) return;
  std::vector<VecX> dq(M - 1);
  for (int i = 0; i + 1 < M; ++i) dq[i] = difference(model, q.Q[i], q.Q[i + 1]);
  double smooth_cost = 0;
  const MatX I = MatX::Identity(nv, nv);
  for (int i = 1; i + 1 < M; ++i) {
    const VecX e = dq[i] - dq[i - 1];
    smooth_cost += 0.5 * ws * e.squaredNorm();
    const int idx[3] = {i - 1, i, i + 1};
    const double c[3] = {1.0, -2.0, 1.0};
    for (int p = 0; p < 3; ++p) {
      eq.g[idx[p]] -= ws * c[p] * e;
      for (int r = p; r < 3; ++r) eq.add(idx[p], idx[r], (ws * c[p] * c[r]) * I);
    }
  }
  eq.cost += smooth_cost;
}

// Scene constraints (eq. 14): rows over the frames the quantity spans (weighted; a hard one is
// very stiff here).
void add_scene_constraint_terms(const Interval& iv, const Iterate& q, NormalEquations& eq) {
  const Model& model = iv.model();
  const int nv = model.nv;
  MatX J3(3, nv);
  for (const SceneConstraint& c : iv.in.scene_constraints) {
    int span = c.quantity == SceneQuantity::Position ? 1 : (c.quantity == SceneQuantity::Velocity ? 2 : 3);
    const double coef[3][3] = {{1, 0, 0}, {1, -1, 0}, {1, -2, 1}};
    for (int i = span - 1; i < iv.M; ++i) {
      const int t = iv.a + i;
      if (!c.active(t)) continue;
      if (c.quantity != SceneQuantity::Position && !c.active(t - span + 1)) continue;
      Vec3 x = Vec3::Zero();
      const Vec3 p_now = constraint_point(c, q.data[i]);
      for (int k = 0; k < span; ++k) x += coef[span - 1][k] * constraint_point(c, q.data[i - k]);
      Vec3 nrm;
      double h;
      c.plane(p_now, t, nrm, h);
      const double e = h - nrm.dot(x);
      std::vector<Eigen::RowVectorXd> d(span);
      double dd = 0;
      for (int k = 0; k < span; ++k) {
        point_jacobian(model, q.data[i - k], c.segment, constraint_point(c, q.data[i - k]), J3);
        d[k] = coef[span - 1][k] * (nrm.transpose() * J3);
        dd += d[k].squaredNorm();
      }
      const double wc = (c.weight > 0 ? c.weight : 1e3) * q.scale * nv / std::max(dd, 1e-12);
      eq.cost += 0.5 * wc * e * e;
      for (int p = 0; p < span; ++p) {
        eq.g[i - p] += wc * d[p].transpose() * e;
        for (int r = p; r < span; ++r) eq.add(i - r, i - p, wc * d[r].transpose() * d[p]);  // i-r <= i-p
      }
    }
  }
}

// 2D joint tracks (markers): reprojection error per observed frame, one observation weighed
// like joint_track_weight sample points of the pair terms' mean gradient strength.
void add_joint_track_terms(const Interval& iv, const LevelTerms& lv, const Iterate& q, NormalEquations& eq) {
  const Model& model = iv.model();
  const TrackSettings& s = iv.s;
  MatX J3(3, model.nv);
  for (const JointTrack2D& tr : iv.in.joint_tracks) {
    for (int i = 0; i < iv.M; ++i) {
      auto f = tr.pixels.find(iv.a + i);
      if (f == tr.pixels.end()) continue;
      const ImageLevel& Lv = level_of(*iv.in.clip, iv.a + i, q.L);
      const Camera cl = level_camera(iv.in.camera(iv.a + i), Lv.scale);
      const Vec3 pw = q.data[i].world_from_segment[tr.segment] * tr.p_segment;
      const Vec3 pc = cl.cam_from_world * pw;
      if (pc.z() <= 1e-3) continue;
      point_jacobian(model, q.data[i], tr.segment, pw, J3);
      const Eigen::Matrix<double, 2, Eigen::Dynamic> Pj = pixel_jacobian(cl, pw, J3);
      const Eigen::Vector2d e = f->second * Lv.scale -
                                Eigen::Vector2d(cl.f * pc.x() / pc.z() + cl.cx, cl.f * pc.y() / pc.z() + cl.cy);
      const double sig = s.joint_track_sigma * Lv.scale;
      double wg2 = 0, sw = 0;
      const PairTerm& P = lv.pairs[std::max(0, i - 1)];
      for (int k = 0; k < int(P.r.size()); ++k) {
        wg2 += P.w[k] * 0.25 * (std::pow(P.gx0[k] + P.gx1[k], 2) + std::pow(P.gy0[k] + P.gy1[k], 2));
        sw += P.w[k];
      }
      // One observation with sigma 1 px counts as joint_track_weight points of mean |g|^2.
      const double wj = s.joint_track_weight * tr.weight * (sw > 0 ? wg2 / sw : 0.0) / (sig * sig);
      eq.cost += 0.5 * wj * e.squaredNorm();
      eq.B[0][i].noalias() += wj * Pj.transpose() * Pj;
      eq.g[i].noalias() += wj * Pj.transpose() * e;
    }
  }
}

// 2D detections (a keypoint network; detections.hpp): robust, confidence-weighted rows per
// frame. Their left/right labels are decided on the iterate the level starts from, then held
// for the level (the cost the steps are judged by stays one function). One detection weighs like
// detection_weight sample points of the level's mean pair gradient strength (fixed per level).
void add_detection_terms(const Interval& iv, LevelTerms& lv, const Iterate& q, NormalEquations& eq) {
  const std::vector<JointTrack2D>& dets = iv.in.detections;
  if (dets.empty()) return;
  if (lv.det.level != q.L) {
    lv.det = DetectionLabels();
    lv.det.level = q.L;
    for (int i = 0; i < iv.M; ++i)
      lv.det.source.push_back(resolve_detection_labels(iv.model(), q.data[i], iv.in.camera(iv.a + i), dets, iv.a + i,
                                                       iv.s, &lv.det.swapped, &lv.det.dropped));
    double wg2 = 0, sw = 0;
    for (const PairTerm& P : lv.pairs)
      for (int k = 0; k < int(P.r.size()); ++k) {
        wg2 += P.w[k] * 0.25 * (std::pow(P.gx0[k] + P.gx1[k], 2) + std::pow(P.gy0[k] + P.gy1[k], 2));
        sw += P.w[k];
      }
    lv.det_unit = sw > 0 ? wg2 / sw : 0.0;
  }
  for (int i = 0; i < iv.M; ++i) {
    const ImageLevel& Lv = level_of(*iv.in.clip, iv.a + i, q.L);
    const Camera cl = level_camera(iv.in.camera(iv.a + i), Lv.scale);
    eq.cost += add_detection_rows(iv.model(), q.data[i], cl, Lv.scale, dets, lv.det.source[i], iv.a + i, iv.s,
                                  lv.det_unit, eq.B[0][i], eq.g[i]);
  }
}

// Depth prior: the root's place ALONG ITS CAMERA RAY held near the keyframes' interpolation,
// e = d . (p_root(Q_t) - p_root(K_t)), d the unit ray through p_root(K_t), and only as much as
// the image leaves that depth free. The root's path is most of the 3D error between keyframes
// (the body drifts in depth as a whole), while the limbs' own motion along the rays is what the
// interpolation misses: pulling every joint's depth (the first form) bent the limbs off the
// image. Moving the root along its ray leaves the root's image still and only scales the figure,
// so the image plane stays free. Weight per frame: w0 = depth_prior_weight * scale / sigma^2
// (sigma = depth_prior_sigma), times w0 / (w0 + h), h the information the absolute image terms
// (anchors, outline, joint tracks, detections; not the pairs, which tie a frame only to its
// neighbours) hold about that depth with the rest of the pose free. Fixed per level.
void add_depth_prior_terms(const Interval& iv, LevelTerms& lv, const Iterate& q, NormalEquations& eq,
                           const std::vector<MatX>& H_pairs) {
  const Model& model = iv.model();
  const TrackSettings& s = iv.s;
  if (!(s.depth_prior_weight > 0) || iv.M <= 2) return;
  int root = 0;
  for (std::size_t k = 0; k < model.size(); ++k)
    if (model.segments[k].joint == JointType::Root) root = int(k);
  const int nv = model.nv, iv_root = model.segments[root].idx_v;
  const double w0 = s.depth_prior_weight * q.scale / (s.depth_prior_sigma * s.depth_prior_sigma);
  const bool fix = lv.depth_w.empty();
  if (fix) lv.depth_w.assign(iv.M, w0);
  Data dk(model);
  MatX J3(3, nv);
  for (int i = 1; i + 1 < iv.M; ++i) {
    const int t = iv.a + i;
    forward_kinematics(model, dk, blend(model, iv.Ka, iv.Kb, double(i) / (iv.M - 1)));
    const Vec3 centre = iv.in.camera(t).cam_from_world.inverse() * Vec3::Zero();
    const Vec3 pk = dk.world_from_segment[root].translation();
    const Vec3 pw = q.data[i].world_from_segment[root].translation();
    const Vec3 ray = pk - centre;
    if (ray.norm() < 1e-6) continue;
    const Vec3 d = ray.normalized();
    if (fix && !H_pairs.empty()) {
      // marginal information along the root's depth: 1 / (v^T H^-1 v), v the root moved along d
      MatX Ha = eq.B[0][i] - H_pairs[i];
      Ha.diagonal().array() += 1e-6 * q.scale;
      VecX v = VecX::Zero(nv);
      v.segment<3>(iv_root) = d;
      const double h = 1.0 / std::max(v.dot(Ha.ldlt().solve(v)), 1e-300);
      lv.depth_w[i] = w0 * w0 / (w0 + std::max(h, 0.0));
    }
    const double e = d.dot(pw - pk), w = lv.depth_w[i];
    eq.cost += 0.5 * w * e * e;
    if (!q.with_rows) continue;
    point_jacobian(model, q.data[i], root, pw, J3);
    const Eigen::RowVectorXd row = d.transpose() * J3;
    eq.B[0][i].noalias() += w * row.transpose() * row;
    eq.g[i].noalias() -= w * e * row.transpose();
  }
}

// Keyframes: the interval's ends pulled onto Ka and Kb (hard: very stiff, then set exactly).
void add_keyframe_terms(const Interval& iv, const Iterate& q, NormalEquations& eq) {
  const bool hard = iv.s.keyframe_weight <= 0;
  const double wk = (hard ? 1e6 : iv.s.keyframe_weight) * q.scale;
  for (int i : {0, iv.M - 1}) {
    const VecX e = difference(iv.model(), q.Q[i], i == 0 ? iv.Ka : iv.Kb);
    eq.B[0][i].diagonal().array() += wk;
    eq.g[i] += wk * e;
    eq.cost += 0.5 * wk * e.squaredNorm();
  }
}

// All cost terms at the current poses. False when the user cancelled (polled after the pair
// terms, which give every frame's residual).
bool accumulate_terms(const Interval& iv, LevelTerms& lv, Iterate& q, NormalEquations& eq, const ProgressFn& poll) {
  add_pair_terms(iv, lv, q, eq);
  for (int i = 1; i < iv.M && poll; ++i)
    if (!poll(iv.a + i, q.resid[i])) return false;
  // what the pairs alone hold, for the depth prior's weights (taken once per level)
  std::vector<MatX> H_pairs;
  if (iv.s.depth_prior_weight > 0 && lv.depth_w.empty() && q.with_rows) H_pairs = eq.B[0];
  add_anchor_terms(iv, lv, q, eq);
  add_outline_terms(iv, lv, q, eq);
  q.scale = photometric_scale(iv, lv, q, eq);
  add_joint_track_terms(iv, lv, q, eq);
  add_detection_terms(iv, lv, q, eq);
  add_depth_prior_terms(iv, lv, q, eq, H_pairs);  // after the image terms: it reads their information
  add_smoothness_term(iv, q, eq);
  add_scene_constraint_terms(iv, q, eq);
  add_keyframe_terms(iv, q, eq);
  return true;
}

// ---- steps

// A new level: the image terms take their visible sets, scales and templates afresh.
void start_level(const Interval& iv, LevelTerms& lv, int L) {
  const Model& model = iv.model();
  for (PairTerm& p : lv.pairs) p.loss.k = -1, p.have_vis = false;
  for (AnchorTerm& p : lv.anchors_a) p.loss.k = -1, p.have_seen = false;
  for (AnchorTerm& p : lv.anchors_b) p.loss.k = -1, p.have_seen = false;
  for (OutlineTerm& p : lv.outline) p.have = false;
  lv.outline_weight = -1;
  lv.level_diag = -1;
  lv.depth_w.clear();
  lv.level = L;
  if (iv.s.anchor_weight > 0) {
    Data dk(model);
    forward_kinematics(model, dk, iv.Ka);
    const ImageLevel& La = level_of(*iv.in.clip, iv.a, L);
    lv.tmpl_a.build(model, iv.tracker.sampler(), dk, iv.in.camera(iv.a), La, level_camera(iv.in.camera(iv.a), La.scale),
                    iv.s.min_gradient);
    forward_kinematics(model, dk, iv.Kb);
    const ImageLevel& Lb = level_of(*iv.in.clip, iv.b, L);
    lv.tmpl_b.build(model, iv.tracker.sampler(), dk, iv.in.camera(iv.b), Lb, level_camera(iv.in.camera(iv.b), Lb.scale),
                    iv.s.min_gradient);
  }
}

// Start: frame-to-frame passes from both keyframes (IntervalStart::Track), into fwd / bwd. A
// pass that diverged still gives its frames up to the failure (warning says so); returns
// false when the interval ends here (cancelled, a frame that cannot be read): fwd is the result.
bool run_starting_passes(const Interval& iv, const Pose* before_a, const ProgressFn& poll, Stretch& fwd, Stretch& bwd,
                         std::string& warning) {
  const VecX v = keyframe_velocity(iv.model(), iv.Ka, iv.Kb, iv.a, iv.b);
  fwd = track_sequence(iv.in, iv.s, iv.tracker, iv.a, iv.b, iv.Ka, before_a, poll, &v);
  if (fwd.cancelled || fwd.read_error) return false;
  const double last_r = fwd.residual.back();
  // Backward tracking polls too (cancel stays responsive); it reports the frame reached so far.
  ProgressFn poll_back = [&](int, double) { return poll ? poll(iv.b, last_r) : true; };
  bwd = track_sequence(iv.in, iv.s, iv.tracker, iv.b, iv.a, iv.Kb, nullptr, poll_back, &v);
  if (bwd.cancelled) {
    fwd.cancelled = true;
    return false;
  }
  // The keyframes' interpolation stands in for the frames a diverged pass did not reach, and
  // the joint solve has the last word.
  for (const Stretch* p : {&fwd, &bwd})
    if (p->failed_frame >= 0 && warning.empty())
      warning = p->error + " (" + (p == &fwd ? "forward" : "backward") + " pass from frame " +
                std::to_string(p == &fwd ? iv.a : iv.b) +
                "; the interval solve started from the keyframes' interpolation there)";
  return true;
}

// Start: the poses the refinement begins from, forward and backward passes blended by the
// distance to their keyframe (the interpolation where a pass has no frame).
std::vector<Pose> starting_poses(const Interval& iv, const Stretch& fwd, const Stretch& bwd) {
  const Model& model = iv.model();
  std::vector<Pose> Q(iv.M);
  for (int i = 0; i < iv.M; ++i) {
    const int t = iv.a + i;
    const double u = double(i) / (iv.M - 1);
    const Pose K = blend(model, iv.Ka, iv.Kb, u);
    const int j = t - bwd.first;
    const Pose& F = i < int(fwd.poses.size()) ? fwd.poses[i] : K;
    const Pose& Bk = (j >= 0 && j < int(bwd.poses.size())) ? bwd.poses[j] : K;
    Q[i] = blend(model, F, Bk, u);
  }
  Q[0] = iv.Ka;
  Q[iv.M - 1] = iv.Kb;
  return Q;
}

// Refine: Levenberg-Marquardt on the whole interval, the first iterations on coarser levels
// (a wider basin), each step judged by the whole cost; the last evaluation keeps the better of
// the last step and the best so far. False when cancelled.
bool refine(const Interval& iv, Iterate& q, const ProgressFn& poll) {
  const Model& model = iv.model();
  const TrackSettings& s = iv.s;
  const int nv = model.nv, M = iv.M;
  LevelTerms lv(M);
  NormalEquations eq(M);
  std::vector<VecX> x;
  double lambda = s.damping, best_cost = std::numeric_limits<double>::infinity();
  std::vector<Pose> best_Q = q.Q;
  const int levels = std::max(1, std::min<int>(s.pyramid_levels, int(iv.in.clip->frame(iv.a)->levels.size())));
  const int iters = std::max(0, s.full_iterations);
  for (int it = 0; it <= iters; ++it) {
    const int coarse = iters > 1 ? std::max(0, std::min(s.full_coarse_levels, iters - 1) - it) : 0;
    q.L = std::min(levels - 1, s.full_level + coarse);
    if (q.L != lv.level) {
      start_level(iv, lv, q.L);
      best_cost = std::numeric_limits<double>::infinity();
    }
    for (int i = 0; i < M; ++i) forward_kinematics(model, q.data[i], q.Q[i]);
    eq.clear(nv);
    q.with_rows = it < iters;
    if (!accumulate_terms(iv, lv, q, eq, poll)) return false;
    if (!q.with_rows) {
      if (eq.cost > best_cost) q.Q = best_Q;
      break;
    }
    if (eq.cost > best_cost && it > 0) {
      q.Q = best_Q;
      lambda *= 6;
      continue;  // re-linearise at the best poses with more damping
    }
    best_cost = eq.cost;
    best_Q = q.Q;
    lambda = std::max(lambda / 3, 1e-7);
    for (int i = 0; i < M; ++i)
      eq.B[0][i].diagonal() += lambda * eq.B[0][i].diagonal() + VecX::Constant(nv, 1e-9 * q.scale);
    if (!solve_block_banded(eq.B, eq.g, x)) {
      lambda *= 10;
      continue;
    }
    bool finite = true;
    for (const VecX& v : x) finite = finite && v.allFinite();
    if (!finite) break;
    for (int i = 0; i < M; ++i) {
      q.Q[i] = integrate(model, q.Q[i], x[i]);
      clamp_to_limits(model, q.Q[i]);
    }
  }
  if (s.keyframe_weight <= 0) {  // hard keyframes are exact
    q.Q[0] = iv.Ka;
    q.Q[M - 1] = iv.Kb;
  }
  return true;
}

// Check, for a solve started partly from the interpolation: its image residuals must stay in
// the range of the frames that tracked (footage that really breaks, e.g. a cut or noise, still
// ends the interval where it broke). False: keep the forward pass (fwd) instead.
bool agrees_with_tracked(const Interval& iv, const Iterate& q, Stretch& fwd, const Stretch& bwd) {
  std::vector<double> ok;
  for (const Stretch* p : {static_cast<const Stretch*>(&fwd), &bwd})
    for (std::size_t i = 0; i < p->residual.size(); ++i)
      if (p->residual[i] > 0) ok.push_back(p->residual[i]);
  double med = 0.01;
  if (!ok.empty()) {
    std::nth_element(ok.begin(), ok.begin() + ok.size() / 2, ok.end());
    med = std::max(med, ok[ok.size() / 2]);
  }
  for (int i = 1; i + 1 < iv.M; ++i)
    if (q.resid[i] > 0.08 && q.resid[i] > iv.s.divergence_factor * med) {
      if (fwd.failed_frame < 0)  // forward alone reached b: keep it, say why
        fwd.warning = bwd.error + " (backward pass from frame " + std::to_string(iv.b) +
                      "); the interval from frame " + std::to_string(iv.a) + " kept from forward tracking only";
      return false;
    }
  return true;
}

// Check, for a solve started from the interpolation alone: no tracked frames to compare with,
// so the interval's own frames are the reference and a single broken pair (a cut, a corrupt
// frame) stands out. Fallback: the frames before the break are tracked again, frame to frame
// from the keyframe, and the interval ends at the break (returned in `out`).
bool breaks_in_own_frames(const Interval& iv, const Iterate& q, const Pose* before_a, const ProgressFn& poll,
                          Stretch& out) {
  if (iv.s.interval_start != IntervalStart::Interpolate || iv.M <= 3) return false;
  std::vector<double> own(q.resid.begin() + 1, q.resid.end());
  std::nth_element(own.begin(), own.begin() + own.size() / 2, own.end());
  const double med = std::max(0.01, own[own.size() / 2]);
  for (int i = 1; i < iv.M; ++i)
    if (q.resid[i] > 0.08 && q.resid[i] > iv.s.divergence_factor * med) {
      const VecX v = keyframe_velocity(iv.model(), iv.Ka, iv.Kb, iv.a, iv.b);
      out = i > 1 ? track_sequence(iv.in, iv.s, iv.tracker, iv.a, iv.a + i - 1, iv.Ka, before_a, poll, &v)
                  : keyframe_stretch(iv.a, iv.Ka);
      if (out.cancelled || out.failed_frame >= 0) return true;
      out.failed_frame = iv.a + i;
      out.error = "tracking diverged at frame " + std::to_string(iv.a + i) + ": the image residual exploded (" +
                  std::to_string(q.resid[i]) + ", median " + std::to_string(med) + ") in the interval solve";
      return true;
    }
  return false;
}

// Fusion start: with detections, each inner frame starts from its pose fitted to them (from the
// keyframes' interpolation there), not from frame-to-frame tracking: at a low frame rate a
// limb's step between frames is past what the image term can follow, the network's is not.
bool detection_start(const Interval& iv) {
  return iv.s.detection_start && !iv.in.detections.empty() && iv.M > 2;
}

std::vector<DetectionFit> fit_frames_to_detections(const Interval& iv, std::vector<Pose>& Q) {
  std::vector<DetectionFit> fits(iv.M);
  for (int i = 1; i + 1 < iv.M; ++i) {
    fits[i] = fit_to_detections(iv.model(), iv.in.camera(iv.a + i), Q[i], iv.in.detections, iv.a + i, iv.s);
    if (fits[i].ok) Q[i] = fits[i].pose;
  }
  return fits;
}

// Fusion check: a frame the joint solve left farther from the detections than its own fit by
// more than detection_fallback_px (the image term pulled it onto something else) takes the fit,
// frame by frame: the interval goes on. Returns the frames that fell back.
std::vector<int> fall_back_to_fits(const Interval& iv, Iterate& q, const std::vector<DetectionFit>& fits) {
  std::vector<int> frames;
  for (int i = 1; i + 1 < iv.M; ++i) {
    if (!fits[i].ok) continue;
    const double e = detection_error_px(iv.model(), iv.in.camera(iv.a + i), q.Q[i], iv.in.detections, iv.a + i, iv.s);
    if (e >= 0 && e <= fits[i].error_px + iv.s.detection_fallback_px) continue;
    q.Q[i] = fits[i].pose;
    q.conf[i] *= 0.5;
    frames.push_back(iv.a + i);
  }
  return frames;
}

Stretch solve_interval_from(const TrackInput& in, const TrackSettings& s, FrameTracker& tracker, int a, int b,
                            const Pose& Ka, const Pose& Kb, const Pose* before_a, const ProgressFn& poll) {
  tracker.set_pass(s.init_level, s.init_iterations);
  struct Restore {
    FrameTracker& t;
    ~Restore() { t.set_pass(0, 0); }
  } restore{tracker};
  const Interval iv{in, s, tracker, a, b, b - a + 1, Ka, Kb};
  Stretch fwd, bwd;
  std::string warning;
  const bool fused_start = detection_start(iv);
  if (s.interval_start == IntervalStart::Track && !fused_start) {
    if (!run_starting_passes(iv, before_a, poll, fwd, bwd, warning)) return fwd;
  } else {
    fwd.first = a;
    bwd.first = b;
  }
  Iterate q;
  q.Q = starting_poses(iv, fwd, bwd);
  std::vector<DetectionFit> fits;
  if (fused_start) fits = fit_frames_to_detections(iv, q.Q);
  q.data.assign(iv.M, Data(*in.model));
  q.resid.assign(iv.M, 0.0);
  q.conf.assign(iv.M, 1.0);
  q.pts.assign(iv.M, 0);
  if (!refine(iv, q, poll)) {
    Stretch st = keyframe_stretch(a, Ka);
    st.cancelled = true;
    return st;
  }
  if (!warning.empty() && !agrees_with_tracked(iv, q, fwd, bwd)) return fwd;
  Stretch broken;
  if (!fused_start && breaks_in_own_frames(iv, q, before_a, poll, broken)) return broken;
  if (fused_start) {
    const std::vector<int> back = fall_back_to_fits(iv, q, fits);
    if (!back.empty()) {
      warning = "the interval solve ended far from the detections at";
      for (std::size_t k = 0; k < back.size(); ++k) warning += (k ? ", frame " : " frame ") + std::to_string(back[k]);
      warning += "; fitted to them there instead";
    }
  }
  Stretch out;
  out.first = a;
  out.warning = warning;
  out.poses = q.Q;
  out.residual = q.resid;
  out.confidence = q.conf;
  out.points = q.pts;
  out.residual[0] = 0.0;
  out.confidence[0] = 1.0;
  return out;
}


// A tracked start that diverged falls back to the interpolation refined (its own frames still
// judge whether the footage really breaks there), rather than holding the last tracked pose.
Stretch fall_back_to_interpolation(const TrackInput& in, const TrackSettings& s, FrameTracker& tracker, int a, int b,
                                   const Pose& Ka, const Pose& Kb, const Pose* before_a, const ProgressFn& poll,
                                   Stretch diverged) {
  if (diverged.failed_frame < 0 || diverged.cancelled || diverged.read_error) return diverged;
  TrackSettings st = s;
  st.interval_start = IntervalStart::Interpolate;
  Stretch alt = solve_interval_from(in, st, tracker, a, b, Ka, Kb, before_a, poll);
  if (alt.cancelled || alt.failed_frame >= 0 || int(alt.poses.size()) != b - a + 1) return diverged;
  alt.warning = diverged.error + "; the interval from frame " + std::to_string(a) +
                " was solved from the keyframes' interpolation instead";
  return alt;
}

// Whether the solve from the interpolation beats the tracked one by the images
// (interval_image_cost); a start that ended the interval early (footage that breaks) cannot be
// compared: the other wins.
bool interpolated_is_better(const TrackInput& in, const TrackSettings& s, FrameTracker& tracker, int a, int b,
                            const Stretch& tracked, const Stretch& interpolated) {
  const int M = b - a + 1;
  const bool t_ok = int(tracked.poses.size()) == M && tracked.failed_frame < 0;
  const bool i_ok = int(interpolated.poses.size()) == M && interpolated.failed_frame < 0;
  if (!t_ok || !i_ok) return i_ok;
  const double ct = interval_image_cost(in, s, tracker.sampler(), a, tracked.poses);
  const double ci = interval_image_cost(in, s, tracker.sampler(), a, interpolated.poses);
  return ci < ct;
}

// Track start: a pass that diverged is evidence the tracked start is poor (a fast body lost
// after a few frames drags the solve toward where it was lost), so such an interval is also
// solved from the interpolation and the one the images agree with better is kept; an interval
// whose passes held is solved once. Auto: both starts always.
Stretch solve_interval_chosen(const TrackInput& in, const TrackSettings& s, FrameTracker& tracker, int a, int b,
                              const Pose& Ka, const Pose& Kb, const Pose* before_a, const ProgressFn& poll) {
  if (s.detection_start && !in.detections.empty() && b - a > 1)  // one start: the detections' fits
    return solve_interval_from(in, s, tracker, a, b, Ka, Kb, before_a, poll);
  if (s.interval_start == IntervalStart::Track) {
    Stretch tracked = solve_interval_from(in, s, tracker, a, b, Ka, Kb, before_a, poll);
    if (tracked.failed_frame >= 0) return fall_back_to_interpolation(in, s, tracker, a, b, Ka, Kb, before_a, poll, tracked);
    if (tracked.cancelled || tracked.warning.empty()) return tracked;
    TrackSettings st = s;
    st.interval_start = IntervalStart::Interpolate;
    Stretch interpolated = solve_interval_from(in, st, tracker, a, b, Ka, Kb, before_a, poll);
    if (interpolated.cancelled || !interpolated_is_better(in, s, tracker, a, b, tracked, interpolated)) return tracked;
    interpolated.warning = tracked.warning + "; the solve from the keyframes' interpolation agreed better with the "
                                            "images and was kept";
    return interpolated;
  }
  if (s.interval_start != IntervalStart::Auto)
    return solve_interval_from(in, s, tracker, a, b, Ka, Kb, before_a, poll);
  TrackSettings st = s;
  st.interval_start = IntervalStart::Track;
  Stretch tracked = solve_interval_from(in, st, tracker, a, b, Ka, Kb, before_a, poll);
  if (tracked.cancelled || tracked.read_error) return tracked;
  st.interval_start = IntervalStart::Interpolate;
  Stretch interpolated = solve_interval_from(in, st, tracker, a, b, Ka, Kb, before_a, poll);
  if (interpolated.cancelled) return tracked;
  return interpolated_is_better(in, s, tracker, a, b, tracked, interpolated) ? interpolated : tracked;
}

// Divergence judged against what the keyframes imply: the root-step limit is raised to
// keyframe_step_factor x the root's mean step per frame between them (a runner at 12 fps moves
// ~0.5 m a frame), never below max_root_step.
TrackSettings with_keyframe_step_limit(const TrackSettings& s0, const Pose& Ka, const Pose& Kb, int a, int b) {
  TrackSettings s = s0;
  const double step = (Kb.root_translation - Ka.root_translation).norm() / std::max(1, std::abs(b - a));
  s.max_root_step = std::max(s.max_root_step, s.keyframe_step_factor * step);
  return s;
}

}  // namespace

Stretch solve_interval_full(const TrackInput& in, const TrackSettings& given, FrameTracker& tracker, int a, int b,
                            const Pose& Ka, const Pose& Kb, const Pose* before_a, const ProgressFn& poll) {
  const TrackSettings s = with_keyframe_step_limit(given, Ka, Kb, a, b);
  try {
    if (s.detection_keyframe_offsets && !in.detections.empty()) {
      TrackInput fused = in;  // the detections with the network's offsets at Ka and Kb taken out
      fused.detections = detections_offset_by_keyframes(*in.model, in.detections, a, Ka, in.camera(a), b, Kb,
                                                        in.camera(b), s);
      return solve_interval_chosen(fused, s, tracker, a, b, Ka, Kb, before_a, poll);
    }
    return solve_interval_chosen(in, s, tracker, a, b, Ka, Kb, before_a, poll);
  } catch (const std::exception& e) {  // a frame the joint solve could not read: the interval stops
    Stretch st = keyframe_stretch(a, Ka);
    st.failed_frame = a + 1;
    st.error = e.what();
    st.read_error = true;
    return st;
  }
}

Stretch solve_interval_paper(const TrackInput& in, const TrackSettings& given, FrameTracker& tracker, int a, int b,
                             const Pose& Ka, const Pose& Kb, const Pose* before_a, const ProgressFn& poll) {
  const TrackSettings s = with_keyframe_step_limit(given, Ka, Kb, a, b);
  const Model& model = *in.model;
  const int nv = model.nv;
  const VecX v = keyframe_velocity(model, Ka, Kb, a, b);
  Stretch fwd = track_sequence(in, s, tracker, a, b, Ka, before_a, poll, &v);
  if (fwd.cancelled || fwd.failed_frame >= 0) return fwd;
  const int n = int(fwd.poses.size()) - 1;  // velocities q_i, i = 1..n
  if (n < 1) return fwd;
  // Seed eq. 13 with A_i q = b_i as the per-frame normal equations H_i q = H_i q0_i and the
  // keyframe terms linearised as sum_i q_i = d (rotation products ~ sums of rotation vectors).
  double mean_diag = 0;
  for (int i = 1; i <= n; ++i) mean_diag += fwd.H[i].trace() / nv;
  mean_diag = std::max(mean_diag / n, 1e-9);
  const double lam = s.paper_lambda * mean_diag;
  std::vector<Eigen::LDLT<MatX>> inv(n + 1);
  MatX P = MatX::Zero(nv, nv);
  VecX s0 = VecX::Zero(nv);
  for (int i = 1; i <= n; ++i) {
    MatX H = fwd.H[i];
    H.diagonal().array() += 1e-3 * mean_diag;
    inv[i].compute(H);
    P += inv[i].solve(MatX::Identity(nv, nv));
    s0 += fwd.qdot[i];
  }
  const VecX d = difference(model, Ka, Kb);
  const VecX sum = (MatX::Identity(nv, nv) + lam * P).partialPivLu().solve(s0 + lam * P * d);
  Stretch out = fwd;
  out.poses[0] = Ka;
  for (int i = 1; i <= n; ++i) {
    const VecX q = fwd.qdot[i] - lam * inv[i].solve(sum - d);
    out.poses[i] = integrate(model, out.poses[i - 1], q);
    clamp_to_limits(model, out.poses[i]);
  }
  out.poses[n] = Kb;
  out.H.clear();
  out.qdot.clear();
  return out;
}


std::vector<Pose> interpolate_keyframes(const Model& model, const std::map<int, Pose>& keys, int first, int last) {
  if (keys.empty()) throw std::invalid_argument("interpolate_keyframes: no keyframes");
  if (last < first) throw std::invalid_argument("interpolate_keyframes: last_frame < first_frame");
  std::vector<Pose> out;
  for (int f = first; f <= last; ++f) {
    auto hi = keys.lower_bound(f);
    if (hi == keys.end()) out.push_back(std::prev(hi)->second);
    else if (hi->first == f || hi == keys.begin()) out.push_back(hi->second);
    else {
      auto lo = std::prev(hi);
      out.push_back(blend(model, lo->second, hi->second, double(f - lo->first) / (hi->first - lo->first)));
    }
  }
  return out;
}

}  // namespace reenact
