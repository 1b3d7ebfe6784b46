// visibility.json: round trip, and every malformed file refused with the file named.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include <unistd.h>

#include "pugs/core/atomic_file.h"
#include "pugs/core/error.h"
#include "pugs/filters/source_visibility.h"

namespace pugs::filters {
namespace {

class SourceVisibilityTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("pugs_visibility_test_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  // Writes `text` and expects ReadSourceVisibility to refuse it with `needle` in the message.
  void ExpectRefused(const std::string& text, const std::string& needle) {
    const auto path = dir_ / "bad.json";
    WriteTextAtomically(path, text);
    try {
      ReadSourceVisibility(path);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const DataError& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find(path.string()), std::string::npos) << message;
      EXPECT_NE(message.find(needle), std::string::npos) << message;
    }
  }
  std::filesystem::path dir_;
};

SourceVisibility Example() {
  SourceVisibility v;
  v.views = {"a_00.png", "a_01.png", "a_02.png"};
  v.views_of_point = {{0, 2}, {}, {1}, {0, 1, 2}};
  v.mode = kVisibilityModeRenderedDepth;
  v.tolerance_m = 0.0125;
  return v;
}

TEST_F(SourceVisibilityTest, RoundTrip) {
  const SourceVisibility v = Example();
  WriteSourceVisibility(dir_ / "visibility.json", v);
  const SourceVisibility r = ReadSourceVisibility(dir_ / "visibility.json");
  EXPECT_EQ(r.views, v.views);
  EXPECT_EQ(r.views_of_point, v.views_of_point);
  EXPECT_EQ(r.mode, v.mode);
  EXPECT_DOUBLE_EQ(r.tolerance_m, v.tolerance_m);
  EXPECT_EQ(PerViewCounts(r), (std::vector<std::size_t>{2, 2, 2}));
  const std::string text = ReadTextFile(dir_ / "visibility.json");
  EXPECT_NE(text.find("\"format\": \"pugs.visibility/1\""), std::string::npos);
  EXPECT_NE(text.find("\"per_view_counts\": [2,2,2]"), std::string::npos);
}

TEST_F(SourceVisibilityTest, EmptyRoundTrip) {
  SourceVisibility v;
  v.mode = kVisibilityModeZBuffer;
  WriteSourceVisibility(dir_ / "empty.json", v);
  const SourceVisibility r = ReadSourceVisibility(dir_ / "empty.json");
  EXPECT_TRUE(r.views.empty());
  EXPECT_TRUE(r.views_of_point.empty());
  EXPECT_EQ(r.mode, "zbuffer");
}

TEST_F(SourceVisibilityTest, RefusesInvalidOnWrite) {
  SourceVisibility v = Example();
  v.views_of_point[0] = {2, 0};
  EXPECT_THROW(WriteSourceVisibility(dir_ / "x.json", v), DataError);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "x.json"));
  v = Example();
  v.mode = "magic";
  EXPECT_THROW(WriteSourceVisibility(dir_ / "x.json", v), DataError);
  v = Example();
  v.views[1] = v.views[0];
  EXPECT_NE(ValidateSourceVisibility(v).find("listed twice"), std::string::npos);
}

TEST_F(SourceVisibilityTest, RefusesMalformedFiles) {
  const std::string head = R"({"format":"pugs.visibility/1","views":["a","b"],"mode":"zbuffer","tolerance_m":0.01,)";
  ExpectRefused("not json", "parse");
  ExpectRefused(R"({"format":"pugs.other/1"})", "not a pugs.visibility/1 file");
  ExpectRefused(head + R"("sources":2,"visible":[[0]]})", "\"sources\" is 2");
  ExpectRefused(head + R"("sources":1,"visible":[[2]]})", "out of range");
  ExpectRefused(head + R"("sources":1,"visible":[[4294967296]]})",
                "view index 4294967296 out of range");  // not view 0
  ExpectRefused(head + R"("sources":1,"visible":[[1,0]]})", "strictly increasing");
  ExpectRefused(
      R"({"format":"pugs.visibility/1","views":["a",2],"mode":"zbuffer","tolerance_m":0.01,"sources":0,"visible":[]})",
      "\"views\" must be an array of view names");
  ExpectRefused(
      R"({"format":"pugs.visibility/1","views":["a"],"mode":"zbuffer","tolerance_m":"small","sources":0,"visible":[]})",
      "\"tolerance_m\" must be a number");
  ExpectRefused(
      R"({"format":"pugs.visibility/1","views":["a"],"mode":"zbuffer","tolerance_m":0.01,"visible":[]})",
      "no \"sources\" member");
  ExpectRefused(head + R"("sources":1,"visible":[[-1]]})", "non-negative");
  ExpectRefused(head + R"("sources":1,"visible":[0]})", "arrays of view indices");
  ExpectRefused(head + R"("sources":1,"visible":[[0]],"per_view_counts":[0,0]})", "per_view_counts");
  ExpectRefused(R"({"format":"pugs.visibility/1","views":["a"],"mode":"zbuffer","tolerance_m":-1,"sources":0,"visible":[]})",
                "tolerance_m");
  ExpectRefused(R"({"format":"pugs.visibility/1","views":["a"],"mode":"x","tolerance_m":1,"sources":0,"visible":[]})",
                "mode");
  EXPECT_THROW(ReadSourceVisibility(dir_ / "missing.json"), DataError);
}

}  // namespace
}  // namespace pugs::filters
