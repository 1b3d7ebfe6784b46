#include "pugs/capture/grasp.h"

#include <cmath>
#include <cstdio>

#include "pugs/core/error.h"

namespace pugs::capture {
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

}  // namespace pugs::capture
