#include "slant/calibrate/mount_estimator.hpp"

#include "robust.hpp"

#include <algorithm>
#include <cmath>
#include <memory>

#include <Eigen/Eigenvalues>

namespace slant::calibrate {

namespace {

using Vec6 = Eigen::Matrix<double, kParamCount, 1>;
using Mat6 = Eigen::Matrix<double, kParamCount, kParamCount>;
using Free = std::array<bool, kParamCount>;

constexpr std::size_t idx(Param p) { return static_cast<std::size_t>(p); }
constexpr int col(Param p) { return static_cast<int>(p); }

// Weak priors that keep the Gauss-Newton step finite along directions the
// data do not determine while observability is examined; the final fit has none.
constexpr std::array<double, kParamCount> kPriorSigma = {10.0 * kDegToRad, 10.0 * kDegToRad, 1.0,
                                                        1000.0, 0.2, 0.2};
// Steps below these end the iteration.
constexpr std::array<double, kParamCount> kStepTolerance = {1e-9, 1e-9, 1e-7, 1e-7, 1e-9, 1e-9};
constexpr double kMinScale = 1e-3;  // floor of the robust scale (in units of the expected sigma)
constexpr double kDerivativeStep_rad = 1e-6;

Mount mount_of(const Vec6& x, const Mount& configured) {
  Mount m = configured;
  m.kappa_rad = x[col(Param::kKappa)];
  m.roll_rad = x[col(Param::kRoll)];
  m.lever_arm_body.z() = x[col(Param::kLeverZ)];
  return m;
}

// Ray directions of the core's own geometry and their derivatives by kappa and
// roll (central differences of RayTable), so the estimate means what the pipeline means.
class RayDerivatives {
 public:
  void compute(const Mount& m) {
    const auto table = [&](double dk, double dr) {
      Mount p = m;
      p.kappa_rad += dk;
      p.roll_rad += dr;
      return std::make_unique<RayTable>(p);
    };
    const double h = kDerivativeStep_rad;
    const auto base = table(0, 0), kp = table(h, 0), km = table(-h, 0);
    const auto rp = table(0, h), rm = table(0, -h);
    for (int s = 0; s < kMaxSteps; ++s) {
      const auto i = static_cast<std::size_t>(s);
      d_[i] = base->direction_body(s);
      dk_[i] = (kp->direction_body(s) - km->direction_body(s)) / (2.0 * h);
      dr_[i] = (rp->direction_body(s) - rm->direction_body(s)) / (2.0 * h);
    }
  }
  const Eigen::Vector3d& d(int step) const { return d_[static_cast<std::size_t>(step)]; }
  const Eigen::Vector3d& dk(int step) const { return dk_[static_cast<std::size_t>(step)]; }
  const Eigen::Vector3d& dr(int step) const { return dr_[static_cast<std::size_t>(step)]; }

 private:
  std::array<Eigen::Vector3d, kMaxSteps> d_, dk_, dr_;
};

Eigen::Vector3d point_ned(const GroundRay& r, const Eigen::Matrix3d& rot, const Mount& m,
                          const RayDerivatives& t) {
  return r.p_ned + rot * (m.lever_arm_body + r.range_m * t.d(r.step));
}

struct Problem {
  Problem(const std::vector<GroundRay>& r, const Mount& m, const EstimatorOptions& o)
      : rays(r), configured(m), opt(o) {}
  const std::vector<GroundRay>& rays;
  const Mount& configured;
  const EstimatorOptions& opt;
  double n_ref = 0.0, e_ref = 0.0;
  std::vector<int> block;  // per ray
  std::vector<Eigen::Matrix3d> rot;  // per ray: R_ned_body
  int blocks = 0;
  // Scratch, sized once.
  std::vector<double> res;    // residual / expected sigma of the ray
  std::vector<double> res_m;  // residual [m]
  std::vector<Vec6> jac;      // of res
  std::vector<double> abs_res;
  std::unique_ptr<RayDerivatives> tables = std::make_unique<RayDerivatives>();
};

struct Fit {
  Vec6 x = Vec6::Zero();
  int iterations = 0;
  bool converged = false;
  double scale = 0.0;  // robust, in units of the expected sigma
  double rms_m = 0.0;
  std::size_t used = 0;
  Mat6 cov_cluster = Mat6::Zero();  // zero rows/columns for fixed parameters
  Mat6 cov_per_ray = Mat6::Zero();
  Mat6 cov_naive = Mat6::Zero();  // s^2 A^-1: geometry only, robust to null directions
};

// Residuals and Jacobian rows of every ray at x.
void evaluate(Problem& p, const Vec6& x) {
  const Mount m = mount_of(x, p.configured);
  p.tables->compute(m);
  const RayDerivatives& t = *p.tables;
  const double d0 = x[col(Param::kGroundD)];
  const double sn = x[col(Param::kSlopeN)], se = x[col(Param::kSlopeE)];
  const Eigen::Vector3d g(-sn, -se, 1.0);  // d residual / d point
  for (std::size_t i = 0; i < p.rays.size(); ++i) {
    const GroundRay& r = p.rays[i];
    const Eigen::Matrix3d& rot = p.rot[i];
    const Eigen::Vector3d pt = point_ned(r, rot, m, t);
    const double dn = pt.x() - p.n_ref, de = pt.y() - p.e_ref;
    // Expected error of the return's height: range noise, and the attitude
    // error times the horizontal distance (the lever that turns it into height).
    const double reach_m = (pt - r.p_ned).head<2>().norm();
    const double range_part = p.opt.range_sigma_m;
    const double attitude_part = reach_m * p.opt.attitude_sigma_rad;
    const double sigma = std::sqrt(range_part * range_part + attitude_part * attitude_part);
    p.res_m[i] = pt.z() - (d0 + sn * dn + se * de);
    p.res[i] = p.res_m[i] / sigma;
    Vec6& j = p.jac[i];
    j[col(Param::kKappa)] = g.dot(rot * (r.range_m * t.dk(r.step)));
    j[col(Param::kRoll)] = g.dot(rot * (r.range_m * t.dr(r.step)));
    j[col(Param::kLeverZ)] = g.dot(rot.col(2));
    j[col(Param::kGroundD)] = -1.0;
    j[col(Param::kSlopeN)] = -dn;
    j[col(Param::kSlopeE)] = -de;
    j /= sigma;
  }
}



// Inverse of the free block of a symmetric positive semi-definite matrix,
// through the eigenvalues of its Jacobi-scaled form (a null direction gives a
// huge variance rather than a failure). Fixed rows/columns stay zero.
Mat6 free_inverse(const Mat6& a, const Free& free) {
  std::array<int, kParamCount> map_storage{};
  int k = 0;
  for (int i = 0; i < kParamCount; ++i)
    if (free[static_cast<std::size_t>(i)]) map_storage[static_cast<std::size_t>(k++)] = i;
  const auto map = [&](int i) { return map_storage[static_cast<std::size_t>(i)]; };
  Eigen::MatrixXd sub(k, k);
  Eigen::VectorXd s(k);
  for (int i = 0; i < k; ++i) {
    const double aii = a(map(i), map(i));
    s[i] = aii > 0.0 ? 1.0 / std::sqrt(aii) : 1.0;
  }
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j)
      sub(i, j) = s[i] * s[j] * a(map(i), map(j));
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(sub);
  Eigen::VectorXd lambda = eig.eigenvalues();
  const double floor = std::max(1e-300, 1e-15 * lambda.cwiseAbs().maxCoeff());
  for (int i = 0; i < k; ++i) lambda[i] = 1.0 / std::max(lambda[i], floor);
  const Eigen::MatrixXd& v = eig.eigenvectors();
  const Eigen::MatrixXd inv_sub =
      s.asDiagonal() * v * lambda.asDiagonal() * v.transpose() * s.asDiagonal();
  Mat6 inv = Mat6::Zero();
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) inv(map(i), map(j)) = inv_sub(i, j);
  return inv;
}

// Truncated Huber cost of the current residuals at a fixed scale (continuous,
// so that steps can be compared), plus the weak prior when asked.
double cost_of(const Problem& p, const Vec6& x, const Vec6& x0, double scale, bool with_prior) {
  const double k = p.opt.huber_k * scale, c = p.opt.reject_k * scale;
  double sum = 0.0;
  for (double r : p.res) {
    const double a = std::abs(r);
    sum += a <= k ? 0.5 * r * r : (a <= c ? k * a - 0.5 * k * k : k * c - 0.5 * k * k);
  }
  if (with_prior) {
    for (int i = 0; i < kParamCount; ++i) {
      const double u = (x[i] - x0[i]) / kPriorSigma[static_cast<std::size_t>(i)];
      sum += 0.5 * scale * scale * u * u;
    }
  }
  return sum;
}

bool small_step(const Vec6& step) {
  for (int i = 0; i < kParamCount; ++i)
    if (std::abs(step[i]) > kStepTolerance[static_cast<std::size_t>(i)]) return false;
  return true;
}

// Levenberg-Marquardt on the robust cost (IRLS weights in the normal
// equations, a step only where the cost falls); the robust scale is held
// during an inner run and re-estimated until it settles.
Fit run_fit(Problem& p, const Vec6& x0, const Free& free, bool with_prior) {
  const EstimatorOptions& o = p.opt;
  Fit f;
  f.x = x0;
  Mat6 mask = Mat6::Zero();
  for (int i = 0; i < kParamCount; ++i) mask(i, i) = free[static_cast<std::size_t>(i)] ? 1.0 : 0.0;
  double lambda = 1e-4, scale = 0.0;
  constexpr int kMaxScaleRounds = 20;
  for (int round = 0; round < kMaxScaleRounds && f.iterations < o.max_iterations; ++round) {
    evaluate(p, f.x);
    const double new_scale = robust_scale(p.res, p.abs_res, kMinScale);
    if (round > 0 && std::abs(new_scale - scale) <= 1e-3 * scale) {
      f.converged = true;
      break;
    }
    scale = new_scale;
    double cost = cost_of(p, f.x, x0, scale, with_prior);
    while (f.iterations < o.max_iterations) {
      Mat6 a = Mat6::Zero();
      Vec6 g = Vec6::Zero();
      for (std::size_t i = 0; i < p.rays.size(); ++i) {
        const double w = influence(p.res[i], scale, o).weight;
        if (w == 0.0) continue;
        a.selfadjointView<Eigen::Lower>().rankUpdate(p.jac[i], w);
        g += (w * p.res[i]) * p.jac[i];
      }
      a = a.selfadjointView<Eigen::Lower>();
      if (with_prior) {
        for (int i = 0; i < kParamCount; ++i) {
          const double sp = kPriorSigma[static_cast<std::size_t>(i)];
          const double info = scale * scale / (sp * sp);
          a(i, i) += info;
          g[i] += info * (f.x[i] - x0[i]);
        }
      }
      a = mask * a * mask;
      g = mask * g;
      ++f.iterations;
      bool accepted = false;
      Vec6 step = Vec6::Zero();
      while (lambda < 1e12) {
        Mat6 damped = a;
        damped.diagonal() += lambda * a.diagonal();
        step = -(free_inverse(damped, free) * g);
        evaluate(p, f.x + step);
        const double c = cost_of(p, f.x + step, x0, scale, with_prior);
        if (c <= cost) {
          f.x += step;
          cost = c;
          lambda = std::max(lambda * 0.1, 1e-12);
          accepted = true;
          break;
        }
        lambda *= 10.0;
      }
      if (!accepted) {  // no step lowers the cost: at its minimum for this scale
        evaluate(p, f.x);
        lambda = 1e-4;
        break;
      }
      if (small_step(step)) break;
    }
  }

  // Uncertainty at the solution: Huber's sandwich A^-1 B A^-1 with
  // A = sum psi' J J^T, B from the per-block sums of psi J (the per-ray B for comparison).
  evaluate(p, f.x);
  f.scale = robust_scale(p.res, p.abs_res, kMinScale);
  Mat6 a = Mat6::Zero(), b_ray = Mat6::Zero(), b_block = Mat6::Zero();
  std::vector<Vec6> block_score(static_cast<std::size_t>(p.blocks), Vec6::Zero());
  double sum_psi2 = 0.0, sum_r2 = 0.0;
  std::size_t core = 0;
  f.used = 0;
  for (std::size_t i = 0; i < p.rays.size(); ++i) {
    const Influence inf = influence(p.res[i], f.scale, o);
    if (inf.weight == 0.0) continue;
    ++f.used;
    sum_r2 += p.res_m[i] * p.res_m[i];
    const Vec6 j = mask * p.jac[i];
    if (inf.core) {
      a.selfadjointView<Eigen::Lower>().rankUpdate(j, 1.0);
      ++core;
    }
    b_ray.selfadjointView<Eigen::Lower>().rankUpdate(j, inf.psi * inf.psi);
    block_score[static_cast<std::size_t>(p.block[i])] += inf.psi * j;
    sum_psi2 += inf.psi * inf.psi;
  }
  int blocks_used = 0;
  for (const Vec6& g : block_score) {
    if (g.isZero(0.0)) continue;
    b_block.selfadjointView<Eigen::Lower>().rankUpdate(g, 1.0);
    ++blocks_used;
  }
  a = a.selfadjointView<Eigen::Lower>();
  b_ray = b_ray.selfadjointView<Eigen::Lower>();
  b_block = b_block.selfadjointView<Eigen::Lower>();
  f.rms_m = f.used ? std::sqrt(sum_r2 / static_cast<double>(f.used)) : 0.0;
  int n_free = 0;
  for (bool fr : free) n_free += fr ? 1 : 0;
  const Mat6 a_inv = free_inverse(a, free);
  const double dof = static_cast<double>(core) - n_free;
  const double s2 = dof > 0 ? sum_psi2 / dof : 0.0;
  const double g_corr = blocks_used > 1 ? blocks_used / (blocks_used - 1.0) : 1.0;
  f.cov_naive = s2 * a_inv;
  f.cov_per_ray = a_inv * b_ray * a_inv;
  f.cov_cluster = g_corr * a_inv * b_block * a_inv;
  return f;
}

double sigma_of(const Fit& f, int i) {
  // Never below the per-ray or the model figure: a few blocks can make the
  // cluster estimate small by chance, and along a null direction only the
  // model figure is meaningful.
  return std::sqrt(std::max({f.cov_cluster(i, i), f.cov_per_ray(i, i), f.cov_naive(i, i), 0.0}));
}

// The free parameter most correlated with i (from the model covariance: geometry).
int most_correlated(const Fit& f, const Free& free, int i, double& corr,
                    const Free* among = nullptr) {
  int best = -1;
  corr = 0.0;
  for (int j = 0; j < kParamCount; ++j) {
    const auto uj = static_cast<std::size_t>(j);
    if (j == i || !free[uj] || (among && !(*among)[uj])) continue;
    const double denom = std::sqrt(f.cov_naive(i, i) * f.cov_naive(j, j));
    const double c = denom > 0.0 ? f.cov_naive(i, j) / denom : 0.0;
    if (best < 0 || std::abs(c) > std::abs(corr)) {
      best = j;
      corr = c;
    }
  }
  return best;
}

}  // namespace

const char* to_string(Param p) {
  switch (p) {
    case Param::kKappa: return "kappa";
    case Param::kRoll: return "roll";
    case Param::kLeverZ: return "lever_z";
    case Param::kGroundD: return "ground_d";
    case Param::kSlopeN: return "slope_n";
    case Param::kSlopeE: return "slope_e";
  }
  return "?";
}

const char* to_string(GroundModel g) {
  switch (g) {
    case GroundModel::kLevel: return "level";
    case GroundModel::kSloped: return "sloped";
    case GroundModel::kAuto: return "auto";
  }
  return "?";
}

EstimateResult estimate_mount(const std::vector<GroundRay>& rays, const Mount& configured,
                              const EstimatorOptions& options) {
  EstimateResult out;
  out.mount = configured;
  out.rays = rays.size();
  Problem p(rays, configured, options);

  // Blocks of consecutive scans (by the recording's scan index, so a thinned
  // recording still blocks by time).
  const int per_block = std::max(1, options.scans_per_block);
  std::int64_t first_scan = rays.empty() ? 0 : rays.front().scan, last_scan = first_scan, prev = -1;
  for (const GroundRay& r : rays) {
    first_scan = std::min(first_scan, r.scan);
    last_scan = std::max(last_scan, r.scan);
  }
  p.block.resize(rays.size());
  std::int64_t scans = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    p.block[i] = static_cast<int>((rays[i].scan - first_scan) / per_block);
    if (rays[i].scan != prev) ++scans;
    prev = rays[i].scan;
  }
  out.scans = scans;
  p.blocks = rays.empty() ? 0 : static_cast<int>((last_scan - first_scan) / per_block) + 1;
  out.blocks = p.blocks;
  if (static_cast<int>(rays.size()) < options.min_rays || scans < options.min_scans) {
    out.message = "too few ground returns with navigation (" + std::to_string(rays.size()) +
                  " rays in " + std::to_string(scans) + " scans; at least " +
                  std::to_string(options.min_rays) + " in " + std::to_string(options.min_scans) +
                  " needed)";
    return out;
  }
  p.res.resize(rays.size());
  p.res_m.resize(rays.size());
  p.rot.resize(rays.size());
  for (std::size_t i = 0; i < rays.size(); ++i) p.rot[i] = rays[i].q_ned_body.toRotationMatrix();
  p.jac.resize(rays.size());
  p.abs_res.reserve(rays.size());

  // Start: the configured mount, a level ground through the median return.
  Vec6 x0 = Vec6::Zero();
  x0[col(Param::kKappa)] = configured.kappa_rad;
  x0[col(Param::kRoll)] = configured.roll_rad;
  x0[col(Param::kLeverZ)] = configured.lever_arm_body.z();
  {
    p.tables->compute(configured);
    std::vector<double> z(rays.size());
    double sum_n = 0.0, sum_e = 0.0;
    for (std::size_t i = 0; i < rays.size(); ++i) {
      const Eigen::Vector3d pt = point_ned(rays[i], p.rot[i], configured, *p.tables);
      z[i] = pt.z();
      sum_n += pt.x();
      sum_e += pt.y();
    }
    p.n_ref = sum_n / static_cast<double>(rays.size());
    p.e_ref = sum_e / static_cast<double>(rays.size());
    std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(z.size() / 2), z.end());
    x0[col(Param::kGroundD)] = z[z.size() / 2];
  }
  out.n_ref = p.n_ref;
  out.e_ref = p.e_ref;

  Free free{};
  free.fill(true);
  for (auto& pr : out.params) pr.state = ParamState::kEstimated;
  const auto fix = [&](Param q, ParamState why) {
    free[idx(q)] = false;
    out.params[idx(q)].state = why;
  };
  if (!options.estimate_lever_z) fix(Param::kLeverZ, ParamState::kNotRequested);
  if (options.ground == GroundModel::kLevel) {
    fix(Param::kSlopeN, ParamState::kNotRequested);
    fix(Param::kSlopeE, ParamState::kNotRequested);
  }

  // Take out, one at a time, what the flight does not determine: the lever
  // arm first, then (kAuto) a slope an angle is entangled with, then the angle.
  const auto note = [&](const Fit& f, Param q, const Free& fr) {
    ParamResult& pr = out.params[idx(q)];
    pr.sigma = sigma_of(f, col(q));
    pr.sigma_per_ray = std::sqrt(std::max(0.0, f.cov_per_ray(col(q), col(q))));
    double c = 0.0;
    const int j = most_correlated(f, fr, col(q), c);
    if (j >= 0) {
      pr.entangled_with = static_cast<Param>(j);
      pr.correlation = c;
    }
  };
  for (int round = 0; round < kParamCount; ++round) {
    const Fit f = run_fit(p, x0, free, /*with_prior=*/true);
    if (free[idx(Param::kLeverZ)] && sigma_of(f, col(Param::kLeverZ)) > options.max_lever_sigma_m) {
      note(f, Param::kLeverZ, free);
      fix(Param::kLeverZ, ParamState::kNotObservable);
      continue;
    }
    bool changed = false;
    for (Param angle : {Param::kKappa, Param::kRoll}) {
      if (!free[idx(angle)] || sigma_of(f, col(angle)) <= options.max_angle_sigma_rad) continue;
      if (options.ground == GroundModel::kAuto) {
        Free slopes{};
        slopes[idx(Param::kSlopeN)] = slopes[idx(Param::kSlopeE)] = true;
        double c = 0.0;
        const int s = most_correlated(f, free, col(angle), c, &slopes);
        if (s >= 0 && std::abs(c) >= options.blame_correlation) {
          note(f, static_cast<Param>(s), free);
          out.params[static_cast<std::size_t>(s)].entangled_with = angle;
          out.params[static_cast<std::size_t>(s)].correlation = c;
          fix(static_cast<Param>(s), ParamState::kAssumedLevel);
          changed = true;
          break;
        }
      }
      note(f, angle, free);
      fix(angle, ParamState::kNotObservable);
      changed = true;
      break;
    }
    if (!changed) break;
  }

  const Fit f = run_fit(p, x0, free, /*with_prior=*/false);
  for (int i = 0; i < kParamCount; ++i) {
    ParamResult& pr = out.params[static_cast<std::size_t>(i)];
    pr.value = f.x[i];
    if (pr.state != ParamState::kEstimated) continue;
    pr.sigma = sigma_of(f, i);
    pr.sigma_per_ray = std::sqrt(std::max(0.0, f.cov_per_ray(i, i)));
    double c = 0.0;
    const int j = most_correlated(f, free, i, c);
    if (j >= 0) {
      pr.entangled_with = static_cast<Param>(j);
      pr.correlation = c;
    }
  }
  out.mount = mount_of(f.x, configured);
  out.rays_used = f.used;
  out.residual_rms_m = f.rms_m;
  out.residual_scale = f.scale;
  out.iterations = f.iterations;
  out.converged = f.converged;

  // What the flight offered: tilt, pitch and height above the fitted ground.
  bool first = true;
  for (const GroundRay& r : rays) {
    const Eigen::Matrix3d rot = r.q_ned_body.toRotationMatrix();
    const double tilt = std::acos(std::clamp(rot(2, 2), -1.0, 1.0));
    const double pitch = std::asin(std::clamp(-rot(2, 0), -1.0, 1.0));
    const double ground = f.x[col(Param::kGroundD)] +
                          f.x[col(Param::kSlopeN)] * (r.p_ned.x() - p.n_ref) +
                          f.x[col(Param::kSlopeE)] * (r.p_ned.y() - p.e_ref);
    const double h = ground - r.p_ned.z();
    if (first) {
      out.pitch_min_rad = out.pitch_max_rad = pitch;
      out.height_min_m = out.height_max_m = h;
      first = false;
    }
    out.max_tilt_rad = std::max(out.max_tilt_rad, tilt);
    out.pitch_min_rad = std::min(out.pitch_min_rad, pitch);
    out.pitch_max_rad = std::max(out.pitch_max_rad, pitch);
    out.height_min_m = std::min(out.height_min_m, h);
    out.height_max_m = std::max(out.height_max_m, h);
  }
  out.ok = true;
  return out;
}

}  // namespace slant::calibrate
