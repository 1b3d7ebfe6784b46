// report.json / report.html: the estimates, warnings, every number on the page equal to
// report.json's, a self-contained page, and a headless-Chromium screenshot of it.
#include "pugs/volume/mass_report.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdlib>
#include <filesystem>
#include <regex>
#include <set>

#include <sys/wait.h>
#include <unistd.h>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "test_clouds.h"

namespace pugs::volume {
namespace {

// A cloud with one material on a sphere, occupancy and the thickness baseline: a report with
// all three estimates.
MassReport SphereReport(double pure_volume, double disagreement_factor = 2.0) {
  GaussianCloud cloud = test::SolidSphere(0.05, 0.005);
  for (auto& p : cloud) {
    p.mat_prob[0] = 1.0f;
    p.young[0] = 8.0f, p.young[1] = 12.0f;      // wood
    p.friction[0] = 0.3f, p.friction[1] = 0.5f;
  }
  MassReport report;
  report.id = "sphere_0001";
  report.description = "a <wooden> ball";
  report.options.disagreement_factor = disagreement_factor;
  report.metric_scale = true;
  report.scale = "metres (test)";
  report.scale_source.source = "language_model";
  report.scale_source.relative_uncertainty = 0.125;
  report.scale_source.detail = "height 0.1 m (test)";
  ReportGrasp grasp;
  grasp.options.stroke_m = 0.14;  // the 0.1 m ball does not fit a 2F-85
  grasp.properties = GraspPropertiesFromCloud(cloud, "sphere", 2.0);
  report.grasp = grasp;
  VolumeReport& v = report.volume;
  MaterialCandidates materials;
  materials.names = {"wood"};
  materials.density_kg_m3 = {{600, 800}};
  materials.thickness_m = {Interval{0.01, 0.02}};
  materials.pure_volume_m3 = pure_volume;
  v.materials = materials;
  v.integral = IntegrateGaussians(cloud, {}, &*v.materials);
  v.occupancy_options.convergence_levels = 2;
  v.occupancy = ComputeOccupancy(cloud, v.occupancy_options);
  v.thickness = ThicknessBaseline(OpaqueGaussians(cloud, 0.95), materials, {}, 4e-4);
  v.surface_thickness =
      SurfaceThicknessWeightedDensity(v.occupancy->surface_voxels, cloud, materials, v.occupancy->voxel_size,
                                      &v.occupancy->enclosed_voxels, v.occupancy->enclosed_voxel_volume_m3);
  report.inputs.push_back({"gaussians", "sphere.pcd", std::string(64, 'a')});
  report.slices = OccupancySliceImages(*v.occupancy);
  FinishMassReport(report);
  return report;
}

TEST(MassReport, EstimatesSideBySideInReportJson) {
  const MassReport report = SphereReport(5e-4);
  const auto doc = nlohmann::json::parse(MassReportToJson(report));
  EXPECT_EQ(doc["format"], kReportFormat);
  EXPECT_EQ(doc["id"], "sphere_0001");
  // mass_kg is the paper's estimate: pure volume x the mean density (one material).
  EXPECT_NEAR(doc["mass_kg"][0].get<double>(), 5e-4 * 600, 1e-12);
  EXPECT_NEAR(doc["mass_kg"][1].get<double>(), 5e-4 * 800, 1e-12);
  EXPECT_NEAR(doc["mass_mid_kg"].get<double>(), 0.35, 1e-12);
  EXPECT_EQ(doc["mass_estimate"], "paper");
  for (const char* name : {"paper", "paper_surface_thickness", "geometric", "thickness"}) {
    SCOPED_TRACE(name);
    ASSERT_TRUE(doc["estimates"].contains(name));
    const auto& e = doc["estimates"][name];
    EXPECT_LE(e["low_kg"].get<double>(), e["mid_kg"].get<double>());
    EXPECT_LE(e["mid_kg"].get<double>(), e["high_kg"].get<double>());
  }
  // One material: the plate weights change nothing, the same pure volume x density range.
  EXPECT_NEAR(doc["estimates"]["paper_surface_thickness"]["low_kg"].get<double>(), 5e-4 * 600, 1e-12);
  EXPECT_NEAR(doc["estimates"]["paper_surface_thickness"]["high_kg"].get<double>(), 5e-4 * 800, 1e-12);
  EXPECT_NEAR(doc["estimates"]["paper_surface_thickness"]["volume_m3"].get<double>(), 5e-4, 1e-15);
  const double enclosed = doc["volumes"]["enclosed"].get<double>();
  EXPECT_NEAR(doc["estimates"]["geometric"]["mid_kg"].get<double>(), enclosed * 700, 1e-9);
  // The plate weights per material: all of the one material; its solid is the enclosed volume.
  const auto& wood = doc["density"]["materials"][0];
  EXPECT_NEAR(wood["plate_fraction"].get<double>(), 1.0, 1e-12);
  EXPECT_NEAR(wood["solid_m3"].get<double>(), enclosed, 1e-9 * enclosed);
  EXPECT_NEAR(wood["plate_m3"].get<double>(), report.volume.surface_thickness->plate_volume_m3[0], 1e-15);
  EXPECT_NEAR(doc["fill_factor"].get<double>(), 5e-4 / enclosed, 1e-12);
  EXPECT_NEAR(doc["estimates"]["thickness"]["low_kg"].get<double>(), report.volume.thickness->mass_kg.low, 1e-15);
  EXPECT_EQ(doc["convergence"].size(), 2u);
  EXPECT_EQ(doc["inputs"][0]["sha256"], std::string(64, 'a'));
  EXPECT_TRUE(doc["scale"]["metric"].get<bool>());
}

TEST(MassReport, GraspSectionAndScaleSource) {
  const MassReport report = SphereReport(5e-4);
  const auto doc = nlohmann::json::parse(MassReportToJson(report));
  EXPECT_EQ(doc["scale"]["source"], "language_model");
  EXPECT_NEAR(doc["scale"]["relative_uncertainty"].get<double>(), 0.125, 1e-15);
  ASSERT_TRUE(doc.contains("grasp"));
  const auto& g = doc["grasp"];
  ASSERT_TRUE(g["available"].get<bool>()) << g.dump(2);
  // Wood 8-12 GPa: midpoint 9.8 GPa, stiff. Width 0.1 m (within 3 %), opening
  // + 2 x 10 mm; F_min = 2 x 0.4 kg x 9.81 / (2 x 0.3) with the paper mass's high end.
  EXPECT_EQ(g["stiffness_class"], "stiff");
  EXPECT_NEAR(g["object_width_m"].get<double>(), 0.1, 0.003);  // the centres' 1-99 % extent: a little inside
  EXPECT_NEAR(g["opening_m"].get<double>(), g["object_width_m"].get<double>() + 0.02, 1e-12);
  EXPECT_NEAR(g["force_min_n"].get<double>(), 2 * 5e-4 * 800 * 9.81 / (2 * 0.3), 1e-3);
  EXPECT_NEAR(g["force_max_n"].get<double>(), 60.0, 1e-12);
  EXPECT_TRUE(g["safe"].get<bool>());
  EXPECT_NE(g["rule"].get<std::string>().find("F = s m g / (2 mu)"), std::string::npos);
  const std::string html = MassReportToHtml(report);
  EXPECT_NE(html.find("<h2>Grasp (parallel gripper)</h2>"), std::string::npos);
  EXPECT_NE(html.find("data-grasp=\"stiffness_class\">stiff<"), std::string::npos);
  EXPECT_NE(html.find("data-scale-source=\"language_model\""), std::string::npos);
  bool warned = false;
  for (const auto& w : report.warnings) warned |= w.find("language model's size estimate") != std::string::npos;
  EXPECT_TRUE(warned);
  // Without a metric scale or a modulus there is no suggestion, and the page says why.
  MassReport no_scale = SphereReport(5e-4);
  no_scale.metric_scale = false;
  no_scale.warnings.clear();
  FinishMassReport(no_scale);
  ASSERT_TRUE(no_scale.grasp);
  EXPECT_FALSE(no_scale.grasp->suggestion);
  EXPECT_NE(no_scale.grasp->unavailable.find("no metric scale"), std::string::npos);
  EXPECT_FALSE(nlohmann::json::parse(MassReportToJson(no_scale))["grasp"]["available"].get<bool>());
  EXPECT_NE(MassReportToHtml(no_scale).find("No grasp suggestion: the scene has no metric scale"), std::string::npos);
  MassReport no_young = SphereReport(5e-4);
  no_young.grasp->properties.young_gpa.reset();
  no_young.warnings.clear();
  FinishMassReport(no_young);
  EXPECT_NE(no_young.grasp->unavailable.find("no Young's modulus"), std::string::npos);
}

TEST(MassReport, WithoutAMetricScaleTheMassesInUnknownUnitsAreNotKilograms) {
  MassReport report = SphereReport(5e-4);
  report.metric_scale = false;
  report.warnings.clear();
  FinishMassReport(report);
  // The paper's mass (the model's pure volume in m^3) is still the mass; the geometric and
  // thickness ones are flagged, left off the chart, and their lengths not called metres.
  EXPECT_FALSE(report.InUnknownUnits(*report.Find("paper")));
  EXPECT_TRUE(report.InUnknownUnits(*report.Find("geometric")));
  EXPECT_TRUE(report.InUnknownUnits(*report.Find("thickness")));
  EXPECT_EQ(report.Primary(), report.Find("paper"));
  auto doc = nlohmann::json::parse(MassReportToJson(report));
  EXPECT_FALSE(doc["estimates"]["paper"]["unknown_units"].get<bool>());
  EXPECT_TRUE(doc["estimates"]["geometric"]["unknown_units"].get<bool>());
  std::string html = MassReportToHtml(report);
  EXPECT_NE(
      html.find("Not charted, in unknown units without a metric scale: Geometric, Thickness (NeRF2Physics)."),
      std::string::npos);
  EXPECT_EQ(html.find("data-key=\"/estimates/geometric/mid_kg\">"),
            html.rfind("data-key=\"/estimates/geometric/mid_kg\">"))
      << "the geometric midpoint is in the table only, not on the chart";
  EXPECT_NE(html.find("<th>voxel (unit)</th><th>occupied (unit&sup3;)</th>"), std::string::npos);
  EXPECT_EQ(html.find("<th>voxel (m)</th>"), std::string::npos);
  EXPECT_NE(html.find("slice z = "), std::string::npos);
  // The plate-weighted estimate is in unknown units only where the solid bounds its plates;
  // its volume is the model's pure volume either way, so that stays in m^3.
  EXPECT_FALSE(report.InUnknownUnits(*report.Find("paper_surface_thickness")));
  report.volume.surface_thickness->bounded_by_solid.assign(1, true);
  report.warnings.clear();
  FinishMassReport(report);
  EXPECT_TRUE(report.InUnknownUnits(*report.Find("paper_surface_thickness")));
  html = MassReportToHtml(report);
  const std::size_t plate_volume = html.find("data-key=\"/estimates/paper_surface_thickness/volume_m3\">");
  ASSERT_NE(plate_volume, std::string::npos);
  EXPECT_EQ(html.substr(html.find("</span>", plate_volume), 15), "</span> m&sup3;");
  const std::size_t geometric_volume = html.find("data-key=\"/estimates/geometric/volume_m3\">");
  EXPECT_EQ(html.substr(html.find("</span>", geometric_volume), 20), "</span> (scene units");
  report.volume.surface_thickness->bounded_by_solid.assign(1, false);

  // With a metric scale nothing is flagged and every estimate is charted.
  report.metric_scale = true;
  report.warnings.clear();
  FinishMassReport(report);
  EXPECT_FALSE(report.InUnknownUnits(*report.Find("geometric")));
  html = MassReportToHtml(report);
  EXPECT_EQ(html.find("Not charted"), std::string::npos);
  EXPECT_NE(html.find("<th>voxel (m)</th><th>occupied (m&sup3;)</th>"), std::string::npos);
  EXPECT_NE(html.find("data-key=\"/estimates/geometric/mid_kg\">"),
            html.rfind("data-key=\"/estimates/geometric/mid_kg\">"));

  // No pure volume: with a metric scale the geometric estimate is the mass; without one there
  // is no mass in kg at all (mass_kg null), and the page and the warning say so.
  report.volume.materials->pure_volume_m3.reset();
  report.warnings.clear();
  FinishMassReport(report);
  ASSERT_TRUE(report.Primary());
  EXPECT_EQ(report.Primary()->name, "geometric");
  report.metric_scale = false;
  report.warnings.clear();
  FinishMassReport(report);
  EXPECT_FALSE(report.Primary());
  doc = nlohmann::json::parse(MassReportToJson(report));
  EXPECT_TRUE(doc["mass_kg"].is_null());
  EXPECT_TRUE(doc["mass_estimate"].is_null());
  bool warned = false;
  for (const auto& w : report.warnings) warned |= w.find("mass_kg is null") != std::string::npos;
  EXPECT_TRUE(warned);
  html = MassReportToHtml(report);
  EXPECT_NE(html.find("<b>No mass in kg</b>"), std::string::npos);
  EXPECT_NE(html.find("No estimate in kg to chart."), std::string::npos);
}

TEST(MassReport, ReadsTheCaptureScaleSource) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / (std::string("pugs_capture_scale_") += std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  EXPECT_FALSE(ReadCaptureScaleSource(dir));
  WriteTextAtomically(dir / "capture.json", R"({"format": "pugs.capture/1", "scale": {"source": "aruco",
      "relative_uncertainty": 0.02, "detail": "ArUco DICT_4X4_50 id 7 in 27 views"}})");
  auto source = ReadCaptureScaleSource(dir);
  ASSERT_TRUE(source);
  EXPECT_EQ(source->source, "aruco");
  EXPECT_NEAR(*source->relative_uncertainty, 0.02, 1e-15);
  EXPECT_EQ(source->file, (dir / "capture.json").string());
  // Older capture.json names; a transforms.json path finds the file beside it.
  WriteTextAtomically(dir / "capture.json", R"({"scale": {"source": "object_height"}})");
  WriteTextAtomically(dir / "transforms.json", "{}");
  EXPECT_EQ(ReadCaptureScaleSource(dir / "transforms.json")->source, "known_dimension");
  WriteTextAtomically(dir / "capture.json", R"({"scale": {"source": "guess"}})");
  EXPECT_THROW(ReadCaptureScaleSource(dir), DataError);
  WriteTextAtomically(dir / "capture.json", "{");
  EXPECT_THROW(ReadCaptureScaleSource(dir), DataError);
  std::filesystem::remove_all(dir);
}

TEST(MassReport, WarnsOnDisagreementAndMissingScale) {
  // Pure volume 10x the ball: paper and geometric differ by about 10 > 2; and more solid than fits.
  MassReport report = SphereReport(10 * test::BallVolume(0.05));
  auto contains = [&](const std::string& part) {
    for (const auto& w : report.warnings)
      if (w.find(part) != std::string::npos) return true;
    return false;
  };
  EXPECT_TRUE(contains("paper (")) << "disagreement warning";
  EXPECT_TRUE(contains("differ by a factor"));
  EXPECT_TRUE(contains("more solid than fits"));
  EXPECT_FALSE(contains("metric scale"));
  // A looser factor silences the disagreement; no metric scale adds its warning.
  report = SphereReport(10 * test::BallVolume(0.05), 1000.0);
  EXPECT_FALSE(contains("differ by a factor"));
  report.metric_scale = false;
  report.scale = "arbitrary: a colmap-bin reconstruction has no metric scale";
  report.warnings.clear();
  FinishMassReport(report);
  EXPECT_TRUE(contains("no known metric scale"));
  // Neither is the pure volume (m^3) divided by the enclosed one (unknown unit cubed).
  EXPECT_FALSE(report.fill_factor);
  EXPECT_FALSE(contains("more solid than fits"));
  EXPECT_NE(report.fill_factor_basis.find("not computed"), std::string::npos);
  // ... and then the geometric mass (in unknown units cubed) is not compared with the paper's.
  report.options.disagreement_factor = 2.0;
  report.warnings.clear();
  FinishMassReport(report);
  EXPECT_FALSE(contains("differ by a factor"));
  report.metric_scale = true;
  report.warnings.clear();
  FinishMassReport(report);
  EXPECT_TRUE(contains("differ by a factor"));
  report.metric_scale = false;
  report.warnings.clear();
  FinishMassReport(report);
  // The plate-weighted mean density is scale-free (compared) unless the labelled solid bounds
  // some plates: that bound compares unit^2 x m with unit^3 (not compared).
  report.volume.surface_thickness->mean_density_kg_m3 = {6000, 8000};  // 10 x the paper's wood
  report.volume.surface_thickness->bounded_by_solid.assign(1, false);
  report.warnings.clear();
  FinishMassReport(report);
  EXPECT_TRUE(contains("paper_surface_thickness ("));
  report.volume.surface_thickness->bounded_by_solid.assign(1, true);
  report.warnings.clear();
  FinishMassReport(report);
  EXPECT_FALSE(contains("differ by a factor"));
  const auto doc = nlohmann::json::parse(MassReportToJson(report));
  EXPECT_EQ(doc["warnings"].size(), report.warnings.size());
}

TEST(MassReport, EveryNumberOnThePageEqualsReportJson) {
  MassReport report = SphereReport(5e-4);
  // As pugs_volume records a free space and a support plane (the sphere's grids are not
  // recomputed: only the report's words and numbers are under test here).
  report.volume.occupancy->free_space = true;
  report.volume.occupancy->free_space_views = 24;
  report.volume.occupancy->free_space_tolerance = 0.0125;
  report.volume.occupancy->support_axis = 2;
  report.volume.occupancy->support_offset = -0.05;
  const auto doc = nlohmann::json::parse(MassReportToJson(report));
  const std::string html = MassReportToHtml(report);
  const std::regex tagged("data-key=\"([^\"]+)\">([^<]*)<");
  std::size_t checked = 0;
  std::set<std::string> keys;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), tagged); it != std::sregex_iterator(); ++it) {
    const std::string pointer = (*it)[1], text = (*it)[2];
    SCOPED_TRACE(pointer + " = " + text);
    ASSERT_TRUE(doc.contains(nlohmann::json::json_pointer(pointer)));
    const double expected = doc.at(nlohmann::json::json_pointer(pointer)).get<double>();
    const double shown = std::stod(text);
    EXPECT_NEAR(shown, expected, 5e-4 * std::abs(expected) + 1e-300);
    keys.insert(pointer);
    ++checked;
  }
  EXPECT_GT(checked, 30u);
  for (const char* key : {"/mass_mid_kg",
                          "/estimates/paper/low_kg",
                          "/estimates/paper_surface_thickness/mid_kg",
                          "/estimates/geometric/high_kg",
                          "/estimates/thickness/mid_kg",
                          "/volumes/enclosed",
                          "/convergence/1/enclosed_m3",
                          "/fill_factor",
                          "/scale/relative_uncertainty",
                          "/grasp/opening_m",
                          "/grasp/force_min_n",
                          "/grasp/force_max_n",
                          "/grasp/young_gpa/0",
                          "/grasp/young_gpa/1",
                          "/grasp/friction/0",
                          "/grasp/mass_kg/1",
                          "/grasp/object_width_m",
                          "/grasp/gripper/width_m",
                          "/grasp/young_known_fraction",
                          "/occupancy/closing_distance_m",
                          "/occupancy/free_space/views",
                          "/occupancy/free_space/tolerance_m",
                          "/occupancy/support_plane/offset_m"})
    EXPECT_TRUE(keys.count(key)) << key;
  // Self-contained: no scripts, no external resources; the slices are inline PNGs.
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_EQ(html.find("src=\"http"), std::string::npos);
  EXPECT_EQ(html.find("href="), std::string::npos);
  EXPECT_EQ(html.find("url("), std::string::npos);
  EXPECT_NE(html.find("data:image/png;base64,"), std::string::npos);
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_NE(html.find("a &lt;wooden&gt; ball"), std::string::npos);  // escaped
  EXPECT_NE(html.find("views saw empty"), std::string::npos);
  EXPECT_NE(html.find("the support plane +z at"), std::string::npos);
  EXPECT_EQ(report.slices.size(), 3u);
}

// Runs a shell command; its exit status.
int RunShell(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(MassReport, HeadlessChromiumScreenshotShowsTheChart) {
  if (RunShell("command -v chromium > /dev/null 2>&1") != 0) GTEST_SKIP() << "chromium not installed (scripts/setup.sh)";
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / (std::string("pugs_report_shot_") += std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  WriteTextAtomically(dir / "report.html", MassReportToHtml(SphereReport(5e-4)));
  const std::filesystem::path shot = dir / "shot.png";
  const int width = 1000, height = 1400;
  const int rc = RunShell("cd " + dir.string() + " && HOME=" + dir.string() +
                     " timeout 120 chromium --headless --no-sandbox --disable-gpu --hide-scrollbars"
                     " --user-data-dir=" + (dir / "profile").string() + " --screenshot=" + shot.string() +
                     " --window-size=" + std::to_string(width) + "," + std::to_string(height) + " file://" +
                     (dir / "report.html").string() + " > " + (dir / "log.txt").string() + " 2>&1");
  ASSERT_EQ(rc, 0) << ReadTextFile(dir / "log.txt");
  const cv::Mat image = cv::imread(shot.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, width);
  EXPECT_EQ(image.rows, height);
  // Not blank: enough non-white pixels, and the bars' colours (#1f77b4, #2ca02c, #d62728) drawn.
  std::size_t non_white = 0, bars = 0;
  for (int r = 0; r < image.rows; ++r)
    for (int c = 0; c < image.cols; ++c) {
      const cv::Vec3b p = image.at<cv::Vec3b>(r, c);  // BGR
      if (p[0] < 240 || p[1] < 240 || p[2] < 240) ++non_white;
      auto near = [&](int b, int g, int rr) { return std::abs(p[0] - b) + std::abs(p[1] - g) + std::abs(p[2] - rr) < 30; };
      if (near(180, 119, 31) || near(44, 160, 44) || near(40, 39, 214)) ++bars;
    }
  std::printf("screenshot %dx%d: %zu non-white, %zu bar pixels\n", image.cols, image.rows, non_white, bars);
  EXPECT_GT(non_white, std::size_t(width) * height / 50);
  EXPECT_GT(bars, 1500u);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace pugs::volume
