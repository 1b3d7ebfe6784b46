#include "pugs/volume/grasp.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <vector>

#include <cmath>
#include <cstdio>

#include "pugs/core/error.h"
#include "pugs/volume/gaussian_integration.h"

namespace pugs::volume {
namespace {

constexpr double kGravity = 9.81;

struct StiffnessClass {
  const char* name;
  double below_gpa;  // upper bound of the class
  double force_limit_n;
};
constexpr StiffnessClass kClasses[] = {
    {"very soft", 0.01, 2.0}, {"soft", 0.5, 10.0}, {"medium", 5.0, 30.0}, {"stiff", 50.0, 60.0}, {"rigid", INFINITY, 100.0}};

}  // namespace

GraspSuggestion SuggestGrasp(const GraspInput& input, const GraspOptions& options) {
  CheckOptions(options);
  const auto [e_lo, e_hi] = input.young_gpa;
  if (!(e_lo > 0 && e_hi >= e_lo)) throw OptionError("Young's modulus range must be positive and ordered");
  if (!(input.mass_kg.first >= 0 && input.mass_kg.second >= input.mass_kg.first))
    throw OptionError("mass range must be non-negative and ordered");
  if (!(input.width_m > 0)) throw OptionError("object width must be positive");
  GraspSuggestion s;
  const double e_mid = std::sqrt(e_lo * e_hi);
  const StiffnessClass* cls = &kClasses[0];
  for (const StiffnessClass& c : kClasses)
    if (e_mid < c.below_gpa) {
      cls = &c;
      break;
    }
  s.stiffness_class = cls->name;
  s.opening_m = input.width_m + 2 * options.clearance_m;
  if (s.opening_m > options.stroke_m) {
    s.fits = input.width_m <= options.stroke_m;
    s.opening_m = options.stroke_m;
  }
  s.friction_used = options.default_friction;
  if (input.friction) {
    if (!(input.friction->first > 0 && input.friction->second >= input.friction->first))
      throw OptionError("friction range must be positive and ordered");
    s.friction_used = input.friction->first;
  }
  s.force_min_n = options.safety_factor * input.mass_kg.second * kGravity / (2 * s.friction_used);
  s.force_max_n = std::min(cls->force_limit_n, options.max_force_n);
  s.safe = s.fits && s.force_min_n <= s.force_max_n;
  char buffer[256];
  if (!s.fits) {
    std::snprintf(buffer, sizeof buffer, "object %.3f m wide does not fit the %.3f m stroke", input.width_m, options.stroke_m);
    s.note = buffer;
  } else if (!s.safe) {
    std::snprintf(buffer, sizeof buffer,
                  "holding it needs %.1f N per jaw, more than the %.1f N a %s object takes: use a wider grasp or support it",
                  s.force_min_n, s.force_max_n, cls->name);
    s.note = buffer;
  }
  return s;
}

std::string GraspRuleText(const GraspOptions& o) {
  char buffer[1024];
  std::snprintf(buffer, sizeof buffer,
                "Stiffness class from the geometric midpoint E of the Young's modulus range: very soft below 0.01 GPa, "
                "soft below 0.5, medium below 5, stiff below 50, rigid above. Opening = width + 2 x %.0f mm, at most "
                "the %.0f mm stroke. Minimum force per jaw F = s m g / (2 mu) with s = %.1f, the mass range's high end "
                "and the friction range's low end (mu = %.2f if none is predicted). Maximum force per jaw by class: "
                "2, 10, 30, 60, 100 N, at most the gripper's %.0f N.",
                1000 * o.clearance_m, 1000 * o.stroke_m, o.safety_factor, o.default_friction, o.max_force_n);
  return buffer;
}

}  // namespace pugs::volume

namespace pugs::volume {

GraspProperties GraspPropertiesFromCloud(const GaussianCloud& cloud, const std::string& what, double sigma_k) {
  if (!(sigma_k >= 0.0)) throw OptionError("sigma_k must be non-negative");
  GraspProperties out;
  double weight_sum = 0.0, young_weight = 0.0, friction_weight = 0.0;
  double young[2] = {0, 0}, friction[2] = {0, 0};
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> centres;
  std::vector<double> weights;
  for (const GaussianPoint& p : cloud) {
    if (!IsFinite(p)) continue;
    const double w = GaussianVolumeWeight(p);
    if (!(w > 0.0) || !std::isfinite(w)) continue;
    const Eigen::Vector3d c(p.x, p.y, p.z);
    centres.push_back(c);
    weights.push_back(w);
    weight_sum += w;
    mean += w * c;
    if (p.young[0] > 0 && p.young[1] >= p.young[0] && std::isfinite(p.young[1])) {
      young_weight += w;
      young[0] += w * p.young[0];
      young[1] += w * p.young[1];
    }
    if (p.friction[0] > 0 && p.friction[1] >= p.friction[0] && std::isfinite(p.friction[1])) {
      friction_weight += w;
      friction[0] += w * p.friction[0];
      friction[1] += w * p.friction[1];
    }
  }
  if (centres.size() < 4) throw DataError(what, "fewer than 4 Gaussians with a volume: no grasp width");
  out.gaussians = centres.size();
  mean /= weight_sum;
  if (young_weight > 0) out.young_gpa = std::make_pair(young[0] / young_weight, young[1] / young_weight);
  if (friction_weight > 0) out.friction = std::make_pair(friction[0] / friction_weight, friction[1] / friction_weight);
  out.young_known_fraction = young_weight / weight_sum;
  out.friction_known_fraction = friction_weight / weight_sum;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < centres.size(); ++i) {
    const Eigen::Vector3d d = centres[i] - mean;
    covariance += weights[i] * d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance / weight_sum);
  out.grasp_axis = solver.eigenvectors().col(0).normalized();  // smallest eigenvalue first
  std::vector<double> along(centres.size()), radius;
  radius.reserve(cloud.size());
  for (std::size_t i = 0; i < centres.size(); ++i) along[i] = out.grasp_axis.dot(centres[i] - mean);
  for (const GaussianPoint& p : cloud) {
    if (!IsFinite(p) || !(GaussianVolumeWeight(p) > 0.0)) continue;
    const Eigen::Vector3f a = out.grasp_axis.cast<float>();
    radius.push_back(sigma_k * std::sqrt(std::max(0.0f, a.dot(Covariance(p) * a))));
  }
  auto quantile = [](std::vector<double> v, double q) {
    const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(std::floor(q * (v.size() - 1) + 0.5)));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
  };
  out.width_m = quantile(along, 0.99) - quantile(along, 0.01) + 2.0 * quantile(radius, 0.5);
  return out;
}

}  // namespace pugs::volume
