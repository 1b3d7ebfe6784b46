/// \file grasp.h
/// \brief A grasp suggestion for a parallel-jaw gripper from the predicted physical properties:
/// a stiffness class from the Young's modulus range, an opening from the object's width and the
/// gripper's stroke, and a grip force range from the mass, the friction and the class.
///
/// The rule (stated in the report by GraspRuleText()):
/// - stiffness class by the range's geometric midpoint E (GPa): very soft E < 0.01 (foam, gel,
///   soft rubber), soft 0.01 <= E < 0.5 (rubber, soft plastics, cardboard), medium
///   0.5 <= E < 5 (plastics, paper, cork), stiff 5 <= E < 50 (wood, bone, composites),
///   rigid E >= 50 (metal, glass, ceramic, stone);
/// - opening = object width + 2 x clearance (default 10 mm per side), at most the stroke; an
///   object wider than the stroke does not fit;
/// - minimum force per jaw (two contacts, each with friction mu): the weight with a safety
///   factor s must be carried by friction, 2 mu F >= s m g, so F_min = s m g / (2 mu), with the
///   friction range's low end and the mass range's high end (default s = 2; mu = 0.3 when no
///   friction is predicted);
/// - maximum force per jaw: the class's limit (very soft 2 N, soft 10 N, medium 30 N, stiff
///   60 N, rigid 100 N: hand-chosen to keep deformation small for hollow everyday objects),
///   at most the gripper's maximum. When F_min exceeds it, the grasp is flagged unsafe.
///
/// It lives in pugs::volume (it moved from pugs::capture) because its inputs are the mass
/// stage's outputs: the report (mass_report.h) calls it, and volume must not depend on the
/// capture module (PCL segmentation, ArUco, video I/O) for a pure function of four numbers.
/// GraspPropertiesFromCloud() reads the Young's modulus, friction and width off the propagated
/// Gaussians.
#pragma once

#include <Eigen/Core>

#include <optional>
#include <string>
#include <utility>

#include "pugs/core/gaussian_point.h"
#include "pugs/core/options.h"

namespace pugs::volume {

struct GraspOptions {
  double stroke_m = 0.085;         ///< Gripper's maximum opening (Robotiq 2F-85: 0.085 m).
  double max_force_n = 100.0;      ///< Gripper's maximum force per jaw.
  double clearance_m = 0.01;       ///< Added on each side of the object when approaching.
  double safety_factor = 2.0;
  double default_friction = 0.3;   ///< When no friction is predicted.
  bool Check() const {
    PUGS_CHECK_OPTION_GT(stroke_m, 0.0);
    PUGS_CHECK_OPTION_GT(max_force_n, 0.0);
    PUGS_CHECK_OPTION_GE(clearance_m, 0.0);
    PUGS_CHECK_OPTION_GE(safety_factor, 1.0);
    PUGS_CHECK_OPTION_GT(default_friction, 0.0);
    return true;
  }
};

struct GraspInput {
  std::pair<double, double> young_gpa;                  ///< Predicted Young's modulus range.
  std::optional<std::pair<double, double>> friction;    ///< Predicted friction range, if any.
  std::pair<double, double> mass_kg;                    ///< Predicted mass range.
  double width_m = 0.0;                                 ///< Object width across the grasp.
};

struct GraspSuggestion {
  std::string stiffness_class;  ///< "very soft", "soft", "medium", "stiff", "rigid".
  bool fits = true;             ///< Width + clearances within the stroke.
  double opening_m = 0.0;
  double force_min_n = 0.0;     ///< Per jaw.
  double force_max_n = 0.0;     ///< Per jaw.
  bool safe = true;             ///< force_min_n <= force_max_n and fits.
  double friction_used = 0.0;
  std::string note;             ///< Why unsafe / does not fit, or empty.
};

/// \brief Applies the rule above. Throws OptionError for bad options or a non-positive range.
GraspSuggestion SuggestGrasp(const GraspInput& input, const GraspOptions& options = {});

/// \brief The rule in words, for the report.
std::string GraspRuleText(const GraspOptions& options = {});

/// \brief What the rule needs from a Gaussian cloud (propagated: young/friction fields set).
struct GraspProperties {
  /// Volume-weighted mean of the Gaussians' Young's modulus [low, high] over those with a
  /// known modulus (young > 0); empty when none has one.
  std::optional<std::pair<double, double>> young_gpa;
  std::optional<std::pair<double, double>> friction;  ///< Same for the friction field.
  double young_known_fraction = 0.0;     ///< Volume fraction of the Gaussians with a known modulus.
  double friction_known_fraction = 0.0;
  /// Width across the grasp: the extent of the Gaussian centres along their smallest principal
  /// axis (volume-weighted covariance), between the 1st and 99th percentile of the projections
  /// (a few stray Gaussians do not widen it), plus on each side the median k-sigma radius of
  /// the Gaussians along that axis (the surface lies that far beyond the centres).
  double width_m = 0.0;
  Eigen::Vector3d grasp_axis = Eigen::Vector3d::UnitX();  ///< The jaws close along this axis.
  std::size_t gaussians = 0;
};

/// \brief Reads GraspProperties off `cloud` (pass the opaque Gaussians); `sigma_k` is the
/// k of the k-sigma radius (the occupancy's). Throws DataError (naming `what`) when fewer than
/// 4 Gaussians have a positive volume weight.
GraspProperties GraspPropertiesFromCloud(const GaussianCloud& cloud, const std::string& what = "gaussians",
                                         double sigma_k = 2.0);

}  // namespace pugs::volume
