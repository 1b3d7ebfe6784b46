#include "pugs/io/gaussian_io.h"

#include <gtest/gtest.h>
#include <pcl/PCLPointCloud2.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include "pugs/core/error.h"
#include "test_util.h"

namespace pugs::io {
namespace {

using testing::ReadBytes;
using testing::TempDir;
using testing::WriteBytes;

class PcdRoundTrip : public ::testing::TestWithParam<PcdEncoding> {};

TEST_P(PcdRoundTrip, EveryFieldIsBitExact) {
  TempDir dir("pcd_roundtrip");
  const GaussianCloud cloud = testing::RandomGaussians(257, 1);
  SaveGaussianPcd(dir / "g.pcd", cloud, GetParam());
  const GaussianCloud back = LoadGaussianPcd(dir / "g.pcd");
  ASSERT_EQ(back.size(), cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) ASSERT_TRUE(testing::SameFields(cloud[i], back[i])) << "point " << i;
}

INSTANTIATE_TEST_SUITE_P(AllEncodings, PcdRoundTrip,
                         ::testing::Values(PcdEncoding::kAscii, PcdEncoding::kBinary, PcdEncoding::kBinaryCompressed));

TEST(Pcd, ReadableByPclStockLoaderAsPointXYZ) {
  TempDir dir("pcd_pcl");
  const GaussianCloud cloud = testing::RandomGaussians(50, 2);
  for (auto encoding : {PcdEncoding::kAscii, PcdEncoding::kBinary, PcdEncoding::kBinaryCompressed}) {
    SaveGaussianPcd(dir / "g.pcd", cloud, encoding);
    pcl::PointCloud<pcl::PointXYZ> xyz;
    ASSERT_EQ(pcl::io::loadPCDFile<pcl::PointXYZ>((dir / "g.pcd").string(), xyz), 0);
    ASSERT_EQ(xyz.size(), cloud.size());
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      EXPECT_EQ(xyz[i].x, cloud[i].x);
      EXPECT_EQ(xyz[i].z, cloud[i].z);
    }
  }
}

TEST(Pcd, HeaderNamesTheGroupedFields) {
  TempDir dir("pcd_header");
  SaveGaussianPcd(dir / "g.pcd", testing::RandomGaussians(3, 3), PcdEncoding::kAscii);
  const std::string text = ReadBytes(dir / "g.pcd");
  EXPECT_NE(text.find("FIELDS x y z normal_x normal_y normal_z f_dc f_rest opacity scale rot feat material mat_prob "
                      "density young hardness friction"),
            std::string::npos);
  EXPECT_NE(text.find("COUNT 1 1 1 1 1 1 3 45 1 3 4 32 1 8 2 2 2 2"), std::string::npos);
}

// A PCD written through PCL's type-erased writer with chosen fields, to fake other tools.
void WriteCustomPcd(const std::filesystem::path& path, int feat_count, bool with_opacity, float x_value = 1.0f) {
  pcl::PCLPointCloud2 cloud;
  cloud.width = 2;
  cloud.height = 1;
  std::uint32_t offset = 0;
  auto add = [&](const std::string& name, int count) {
    pcl::PCLPointField f;
    f.name = name;
    f.offset = offset;
    f.datatype = pcl::PCLPointField::FLOAT32;
    f.count = count;
    offset += 4 * count;
    cloud.fields.push_back(f);
  };
  add("x", 1), add("y", 1), add("z", 1), add("f_dc", 3);
  if (with_opacity) add("opacity", 1);
  add("scale", 3), add("rot", 4), add("feat", feat_count);
  cloud.point_step = offset;
  cloud.row_step = offset * cloud.width;
  cloud.data.assign(cloud.row_step, 0);
  std::memcpy(cloud.data.data(), &x_value, 4);
  pcl::PCDWriter writer;
  ASSERT_EQ(writer.writeBinary(path.string(), cloud), 0);
}

TEST(PcdBadInput, FieldCountMismatchIsRefusedInsteadOfSilentlyZeroed) {
  TempDir dir("pcd_count");
  WriteCustomPcd(dir / "feat16.pcd", 16, true);
  try {
    LoadGaussianPcd(dir / "feat16.pcd");
    FAIL() << "loaded a PCD whose feat COUNT is 16";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("field 'feat' has TYPE F SIZE 4 COUNT 16, expected TYPE F SIZE 4 COUNT 32"),
              std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("feat16.pcd"), std::string::npos);
  }
}

TEST(PcdBadInput, MissingRequiredFieldAndPlainPointCloud) {
  TempDir dir("pcd_missing");
  WriteCustomPcd(dir / "no_opacity.pcd", 32, false);
  EXPECT_THROW(LoadGaussianPcd(dir / "no_opacity.pcd"), DataError);
  pcl::PointCloud<pcl::PointXYZ> xyz;
  xyz.emplace_back(1, 2, 3);
  pcl::io::savePCDFileBinary((dir / "xyz.pcd").string(), xyz);
  EXPECT_THROW(LoadGaussianPcd(dir / "xyz.pcd"), DataError);
}

TEST(PcdBadInput, OptionalFieldsMayBeAbsentAndKeepDefaults) {
  TempDir dir("pcd_optional");
  WriteCustomPcd(dir / "minimal.pcd", 32, true);
  const GaussianCloud cloud = LoadGaussianPcd(dir / "minimal.pcd");
  ASSERT_EQ(cloud.size(), 2u);
  EXPECT_EQ(cloud[0].x, 1.0f);
  EXPECT_EQ(cloud[0].material, kNoMaterial);  // absent: GaussianPoint's default
}

TEST(PcdBadInput, TruncatedAndLyingBodiesAreRefused) {
  TempDir dir("pcd_truncated");
  const GaussianCloud cloud = testing::RandomGaussians(100, 4);
  for (auto encoding : {PcdEncoding::kAscii, PcdEncoding::kBinary, PcdEncoding::kBinaryCompressed}) {
    SaveGaussianPcd(dir / "g.pcd", cloud, encoding);
    const std::string bytes = ReadBytes(dir / "g.pcd");
    WriteBytes(dir / "cut.pcd", bytes.substr(0, bytes.size() * 2 / 3));
    EXPECT_THROW(LoadGaussianPcd(dir / "cut.pcd"), DataError) << static_cast<int>(encoding);
    // Header lies: promises more points than the body holds.
    std::string lying = bytes;
    const auto at = lying.find("POINTS 100");
    lying.replace(at, 10, "POINTS 900");
    const auto width = lying.find("WIDTH 100");
    lying.replace(width, 9, "WIDTH 900");
    WriteBytes(dir / "lying.pcd", lying);
    EXPECT_THROW(LoadGaussianPcd(dir / "lying.pcd"), DataError) << static_cast<int>(encoding);
  }
  WriteBytes(dir / "garbage.pcd", "hello world\n");
  EXPECT_THROW(LoadGaussianPcd(dir / "garbage.pcd"), DataError);
  EXPECT_THROW(LoadGaussianPcd(dir / "absent.pcd"), DataError);
}

// Regressions from the bad-input corpus (tests/bad_inputs): PCL's reader would allocate what a
// lying POINTS asks, read an unknown DATA kind or a missing DATA line as ascii, and zero
// missing or non-numeric ascii values.
TEST(PcdBadInput, HeaderPromisesAndAsciiRowsAreChecked) {
  TempDir dir("pcd_promises");
  const GaussianCloud cloud = testing::RandomGaussians(3, 0);
  SaveGaussianPcd(dir / "a.pcd", cloud, PcdEncoding::kAscii);
  SaveGaussianPcd(dir / "b.pcd", cloud, PcdEncoding::kBinary);
  const std::string ascii = ReadBytes(dir / "a.pcd");
  const std::string binary = ReadBytes(dir / "b.pcd");
  auto expect_refused = [&](const std::string& name, const std::string& bytes, const std::string& fragment) {
    WriteBytes(dir / name, bytes);
    try {
      LoadGaussianPcd(dir / name);
      ADD_FAILURE() << name << " was accepted";
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << name << ": " << e.what();
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  auto replaced = [](std::string s, const std::string& from, const std::string& to) {
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  const auto body = ascii.find("DATA ascii\n") + 11;
  expect_refused("short_row.pcd", ascii.substr(0, body) + "0 0 0 1 2\n" + ascii.substr(ascii.find('\n', body) + 1),
                 "ascii point 0 has 5 values");
  expect_refused("word.pcd", ascii.substr(0, body) + "zero" + ascii.substr(ascii.find(' ', body)),
                 "'zero' is not a number");
  expect_refused("long_row.pcd", std::string(ascii).insert(ascii.find('\n', body), " 7"),
                 "values, the header's fields need");
  expect_refused("zipped.pcd", replaced(ascii, "DATA ascii", "DATA zipped"), "unknown DATA 'zipped'");
  expect_refused("no_data.pcd", ascii.substr(0, ascii.find("DATA ascii")), "no DATA line");
  expect_refused("huge.pcd", replaced(replaced(binary, "POINTS 3", "POINTS 4000000000"), "WIDTH 3", "WIDTH 4000000000"),
                 "more than a");
  expect_refused("huge_grid.pcd", replaced(replaced(binary, "WIDTH 3", "WIDTH 4294967295"), "HEIGHT 1", "HEIGHT 4294967295"),
                 "more than a");
  expect_refused("bad_count.pcd", replaced(binary, "WIDTH 3", "WIDTH -3"), "is not a count");
  // fuzz_pcd: a mangled WIDTH line made PCL index past the end of the cloud (UBSan).
  expect_refused("no_width.pcd", replaced(binary, "WIDTH 3", "WIDWWWTH 3"), "no WIDTH line");
  // fuzz_pcd again: repeated header lines (another FIELDS line inside the header).
  expect_refused("twice.pcd", replaced(binary, "VERSION 0.7\n", "VERSION 0.7\nVERSION 0.7\n"), "VERSION given twice");
  expect_refused("grid_mismatch.pcd", replaced(binary, "WIDTH 3", "WIDTH 2"), "WIDTH x HEIGHT = 2 but POINTS 3");
  // The untouched files still load.
  EXPECT_EQ(LoadGaussianPcd(dir / "a.pcd").size(), 3u);
  EXPECT_EQ(LoadGaussianPcd(dir / "b.pcd").size(), 3u);
}

// Every input fuzz_pcd found (fuzz/regressions/pcd_*) is a DataError naming the file: a
// control character in FIELDS made PCL throw std::out_of_range; a mangled WIDTH line and
// repeated header lines made it index an empty cloud.
TEST(PcdBadInput, FuzzerFindingsAreDataErrors) {
  int seen = 0;
  for (const auto& entry : std::filesystem::directory_iterator(std::filesystem::path(PUGS_SOURCE_DIR) / "fuzz" / "regressions")) {
    if (entry.path().filename().string().rfind("pcd_", 0) != 0) continue;
    ++seen;
    try {
      LoadGaussianPcd(entry.path());
      ADD_FAILURE() << entry.path() << " was accepted";
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find(entry.path().filename().string()), std::string::npos) << e.what();
    }
  }
  EXPECT_GE(seen, 3);
}

// The header's point size is checked before PCL's readHeader allocates POINTS x point size
// (fuzz_pcd: SIZE 8e76 for one field made PCL allocate 4 GB for one point); binary and
// compressed bodies are checked against the file from the header text alone.
std::string GaussianPcdHeader(const std::string& size_line, const std::string& count_line, int points,
                              const std::string& data) {
  return "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
         "FIELDS x y z normal_x normal_y normal_z f_dc f_rest opacity scale rot feat material mat_prob density young hardness friction\n" +
         size_line + "\nTYPE F F F F F F F F F F F F U F F F F F\n" + count_line + "\nWIDTH " +
         std::to_string(points) + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + std::to_string(points) +
         "\nDATA " + data + "\n";
}
const std::string kSizes = "SIZE 4 4 4 4 4 4 4 4 4 4 4 4 4 4 4 4 4 4";
const std::string kCounts = "COUNT 1 1 1 1 1 1 3 45 1 3 4 32 1 8 2 2 2 2";

std::string PcdError(const std::filesystem::path& path) {
  try {
    LoadGaussianPcd(path);
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find(path.filename().string()), std::string::npos) << e.what();
    return e.what();
  }
  ADD_FAILURE() << path << " was accepted";
  return {};
}

TEST(PcdBadInput, PointSizeIsCheckedBeforePclAllocates) {
  const auto regression = std::filesystem::path(PUGS_SOURCE_DIR) / "fuzz" / "regressions" / "pcd_oom_4gb_point.pcd";
  EXPECT_NE(PcdError(regression).find("SIZE '80000000000000000000000000000000' of field 'y' is not 1, 2, 4 or 8"),
            std::string::npos);
  TempDir dir("pcd_point_size");
  const std::string body(4096, '\0');
  // A COUNT that makes one point 400 MB (binary), the same in ascii, one beyond 2 GiB.
  std::ofstream(dir / "count.pcd", std::ios::binary)
      << GaussianPcdHeader(kSizes, "COUNT 1 1 1 1 1 1 3 99999999 1 3 4 32 1 8 2 2 2 2", 1, "binary") << body;
  EXPECT_NE(PcdError(dir / "count.pcd").find("truncated binary body: header promises 1 points of 400000260 bytes"),
            std::string::npos);
  std::ofstream(dir / "count_ascii.pcd", std::ios::binary)
      << GaussianPcdHeader(kSizes, "COUNT 1 1 1 1 1 1 3 99999999 1 3 4 32 1 8 2 2 2 2", 1, "ascii") << "0 0 0\n";
  EXPECT_NE(PcdError(dir / "count_ascii.pcd").find("truncated ascii body"), std::string::npos);
  std::ofstream(dir / "huge_point.pcd", std::ios::binary)
      << GaussianPcdHeader("SIZE 4 4 4 4 4 4 4 8 4 4 4 4 4 4 4 4 4 4", "COUNT 1 1 1 1 1 1 3 999999999 1 3 4 32 1 8 2 2 2 2", 0, "binary");
  EXPECT_NE(PcdError(dir / "huge_point.pcd").find("a point of 8000000256 bytes"), std::string::npos);
  // SIZE/TYPE/COUNT entries that do not match FIELDS, a bad TYPE, a COUNT that is no count.
  std::ofstream(dir / "short_size.pcd", std::ios::binary) << GaussianPcdHeader("SIZE 4 4", kCounts, 1, "binary") << body;
  EXPECT_NE(PcdError(dir / "short_size.pcd").find("18 FIELDS but 2 SIZE"), std::string::npos);
  std::ofstream(dir / "neg_count.pcd", std::ios::binary)
      << GaussianPcdHeader(kSizes, "COUNT 1 1 1 1 1 1 3 -45 1 3 4 32 1 8 2 2 2 2", 1, "binary") << body;
  EXPECT_NE(PcdError(dir / "neg_count.pcd").find("COUNT '-45' of field 'f_rest'"), std::string::npos);
  // binary_compressed: the declared sizes against the file and the header.
  auto compressed = [&](const std::string& name, std::uint32_t packed, std::uint32_t unpacked, std::size_t present) {
    std::ofstream out(dir / name, std::ios::binary);
    out << GaussianPcdHeader(kSizes, kCounts, 2, "binary_compressed");
    out.write(reinterpret_cast<const char*>(&packed), 4);
    out.write(reinterpret_cast<const char*>(&unpacked), 4);
    out << std::string(present, '\0');
    return dir / name;
  };
  EXPECT_NE(PcdError(compressed("lz_short.pcd", 500, 888, 100)).find("500 compressed bytes promised, 100 present"),
            std::string::npos);
  EXPECT_NE(PcdError(compressed("lz_size.pcd", 50, 4000000000u, 50)).find("holds 4000000000 bytes, header promises 2 points of 444 bytes"),
            std::string::npos);
}

// A header with no points is an empty cloud (PCL's fromPCLPointCloud2 would take &cloud[0]
// of it); a grid PCL parses differently from the WIDTH/HEIGHT lines is refused (fuzz_pcd:
// NUL bytes in FIELDS and a stray line left PCL with an empty grid for POINTS 1,
// fuzz/regressions/pcd_nul_in_fields_empty_grid.pcd, loaded by FuzzerFindingsAreDataErrors).
TEST(PcdBadInput, EmptyGridIsAnEmptyCloudAndAGridPclReadsDifferentlyIsRefused) {
  TempDir dir("pcd_empty_grid");
  std::ofstream(dir / "empty.pcd", std::ios::binary) << GaussianPcdHeader(kSizes, kCounts, 0, "binary");
  EXPECT_TRUE(LoadGaussianPcd(dir / "empty.pcd").empty());
  const auto regression = std::filesystem::path(PUGS_SOURCE_DIR) / "fuzz" / "regressions" / "pcd_nul_in_fields_empty_grid.pcd";
  EXPECT_NE(PcdError(regression).find("not a valid PCD file"), std::string::npos);
}

TEST(PcdBadInput, NaNPositionIsRefused) {
  TempDir dir("pcd_nan");
  WriteCustomPcd(dir / "nan.pcd", 32, true, std::numeric_limits<float>::quiet_NaN());
  try {
    LoadGaussianPcd(dir / "nan.pcd");
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("point 0 has a non-finite"), std::string::npos) << e.what();
  }
}

class PlyRoundTrip : public ::testing::TestWithParam<std::tuple<int, bool>> {};

TEST_P(PlyRoundTrip, PlyToPcdToPlyIsByteIdentical) {
  const auto [degree, binary] = GetParam();
  TempDir dir("ply_roundtrip");
  GaussianCloud cloud = testing::RandomGaussians(120, 5, degree);
  PlyWriteOptions options;
  options.binary = binary;
  SaveGaussianPly(dir / "a.ply", cloud, options);
  int read_degree = -1;
  const GaussianCloud from_ply = LoadGaussianPly(dir / "a.ply", &read_degree);
  EXPECT_EQ(read_degree, degree);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    ASSERT_EQ(std::memcmp(from_ply[i].f_rest, cloud[i].f_rest, sizeof(cloud[i].f_rest)), 0);
    ASSERT_EQ(from_ply[i].x, cloud[i].x);
    ASSERT_EQ(from_ply[i].normal_y, cloud[i].normal_y);
    ASSERT_EQ(std::memcmp(from_ply[i].rot, cloud[i].rot, 16), 0);
  }
  SaveGaussianPcd(dir / "b.pcd", from_ply);
  SaveGaussianPly(dir / "c.ply", LoadGaussianPcd(dir / "b.pcd"), options);
  EXPECT_EQ(ReadBytes(dir / "a.ply"), ReadBytes(dir / "c.ply"));
}

INSTANTIATE_TEST_SUITE_P(DegreesAndEncodings, PlyRoundTrip,
                         ::testing::Combine(::testing::Values(0, 1, 2, 3), ::testing::Bool()));

std::string InriaHeader(int vertices, const std::string& format, bool normals, int rest) {
  std::ostringstream h;
  h << "ply\nformat " << format << " 1.0\nelement vertex " << vertices << "\n";
  for (const char* n : {"x", "y", "z"}) h << "property float " << n << "\n";
  if (normals)
    for (const char* n : {"nx", "ny", "nz"}) h << "property float " << n << "\n";
  for (int i = 0; i < 3; ++i) h << "property float f_dc_" << i << "\n";
  for (int i = 0; i < rest; ++i) h << "property float f_rest_" << i << "\n";
  h << "property float opacity\n";
  for (int i = 0; i < 3; ++i) h << "property float scale_" << i << "\n";
  for (int i = 0; i < 4; ++i) h << "property float rot_" << i << "\n";
  h << "end_header\n";
  return h.str();
}

TEST(Ply, DegreeOneRestCoefficientsAreChannelMajor) {
  TempDir dir("ply_layout");
  // ascii, no normals (gsplat style): f_rest_0..8 = R1 R2 R3 G1 G2 G3 B1 B2 B3.
  std::string text = InriaHeader(1, "ascii", false, 9);
  text += "1 2 3  0.1 0.2 0.3  10 11 12 20 21 22 30 31 32  0.5  -1 -2 -3  1 0 0 0\n";
  WriteBytes(dir / "d1.ply", text);
  int degree = -1;
  const GaussianCloud cloud = LoadGaussianPly(dir / "d1.ply", &degree);
  ASSERT_EQ(cloud.size(), 1u);
  EXPECT_EQ(degree, 1);
  EXPECT_EQ(cloud[0].f_rest[0], 10.0f);
  EXPECT_EQ(cloud[0].f_rest[2], 12.0f);
  EXPECT_EQ(cloud[0].f_rest[15], 20.0f);  // green, coefficient 1
  EXPECT_EQ(cloud[0].f_rest[30 + 2], 32.0f);
  EXPECT_EQ(cloud[0].f_rest[3], 0.0f);  // degree-2 slots stay empty
  EXPECT_EQ(cloud[0].normal_x, 0.0f);
  EXPECT_EQ(cloud[0].scale[2], -3.0f);
}

TEST(Ply, BigEndianAndExtraElementsAndUnknownProperties) {
  TempDir dir("ply_be");
  std::string header =
      "ply\nformat binary_big_endian 1.0\ncomment made by hand\nelement camera 1\nproperty float fov\n"
      "element vertex 1\nproperty double x\nproperty float y\nproperty float z\nproperty uchar red\n"
      "property float f_dc_0\nproperty float f_dc_1\nproperty float f_dc_2\nproperty float opacity\n"
      "property float scale_0\nproperty float scale_1\nproperty float scale_2\nproperty float rot_0\n"
      "property float rot_1\nproperty float rot_2\nproperty float rot_3\nend_header\n";
  std::string body;
  auto put_float = [&](float v) {
    std::uint32_t u;
    std::memcpy(&u, &v, 4);
    u = __builtin_bswap32(u);
    body.append(reinterpret_cast<const char*>(&u), 4);
  };
  put_float(0.7f);  // camera element, skipped
  double x = 1.5;
  std::uint64_t ux;
  std::memcpy(&ux, &x, 8);
  ux = __builtin_bswap64(ux);
  body.append(reinterpret_cast<const char*>(&ux), 8);
  put_float(2.5f);
  put_float(3.5f);
  body.push_back(static_cast<char>(200));
  for (float v : {0.1f, 0.2f, 0.3f, 0.4f, -1.0f, -2.0f, -3.0f, 1.0f, 0.0f, 0.0f, 0.0f}) put_float(v);
  WriteBytes(dir / "be.ply", header + body);
  const GaussianCloud cloud = LoadGaussianPly(dir / "be.ply");
  ASSERT_EQ(cloud.size(), 1u);
  EXPECT_EQ(cloud[0].x, 1.5f);
  EXPECT_EQ(cloud[0].y, 2.5f);
  EXPECT_EQ(cloud[0].f_dc[2], 0.3f);
  EXPECT_EQ(cloud[0].scale[1], -2.0f);
}

TEST(PlyBadInput, EachMalformationGivesADataErrorNamingTheFile) {
  TempDir dir("ply_bad");
  const GaussianCloud cloud = testing::RandomGaussians(20, 6, 0);
  SaveGaussianPly(dir / "good.ply", cloud);
  const std::string good = ReadBytes(dir / "good.ply");
  const std::string header_end = "end_header\n";
  const std::size_t body_at = good.find(header_end) + header_end.size();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"not_ply.ply", "plx\n" + good.substr(4)},
      {"truncated.ply", good.substr(0, body_at + 100)},
      {"lying.ply", [&] {
         std::string s = good;
         s.replace(s.find("element vertex 20"), 17, "element vertex 99");
         return s;
       }()},
      {"no_end.ply", good.substr(0, good.find(header_end))},
      {"missing_opacity.ply", [&] {
         std::string s = good;
         s.replace(s.find("property float opacity"), 22, "property float opacitx");
         return s;
       }()},
      {"bad_rest.ply", InriaHeader(1, "ascii", true, 10) + std::string(60, '0')},
      {"list.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty list uchar float x\nend_header\n1 1\n"},
      {"bad_type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n1\n"},
      {"nan.ply", InriaHeader(1, "ascii", false, 0) + "nan 0 0 0 0 0 0 0 0 0 1 0 0 0\n"},
      {"word.ply", InriaHeader(1, "ascii", false, 0) + "1 0 0 0 zero 0 0 0 0 0 1 0 0 0\n"},
      {"chunked.ply", "ply\nformat binary_little_endian 1.0\nelement chunk 1\nproperty float min_x\nelement vertex 0\n"
                      "property float x\nend_header\n"},
  };
  for (const auto& [name, bytes] : cases) {
    WriteBytes(dir / name, bytes);
    try {
      LoadGaussianPly(dir / name);
      ADD_FAILURE() << name << " was accepted";
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << "multi-line error: " << e.what();
    }
  }
}

TEST(Splat, WritesThirtyTwoBytesPerSplatSortedAndReadsBack) {
  TempDir dir("splat");
  GaussianCloud cloud;
  for (int i = 0; i < 3; ++i) {
    GaussianPoint p;
    p.x = static_cast<float>(i);
    SetActivated(p, 0.5f + 0.2f * i, Eigen::Vector3f::Constant(0.01f * (i + 1)),
                 Eigen::Quaternionf(Eigen::AngleAxisf(0.3f * i, Eigen::Vector3f::UnitZ())));
    SetDcColour(p, Eigen::Vector3f(0.1f * i, 0.5f, 0.9f));
    cloud.push_back(p);
  }
  SaveSplat(dir / "c.splat", cloud);
  EXPECT_EQ(std::filesystem::file_size(dir / "c.splat"), 96u);
  const GaussianCloud back = LoadSplat(dir / "c.splat");
  ASSERT_EQ(back.size(), 3u);
  // Largest volume x opacity first: i = 2, 1, 0.
  EXPECT_EQ(back[0].x, 2.0f);
  EXPECT_EQ(back[2].x, 0.0f);
  EXPECT_NEAR(ActivatedOpacity(back[0]), 0.9f, 1.0f / 255);
  EXPECT_NEAR(ActivatedScales(back[0])[1], 0.03f, 1e-7);
  EXPECT_NEAR(DcColour(back[0])[0], 0.2f, 0.5f / 255 + 1e-6);
  EXPECT_LT(UnitRotation(back[0]).angularDistance(UnitRotation(cloud[2])), 0.02f);
  WriteBytes(dir / "odd.splat", std::string(33, '\0'));
  EXPECT_THROW(LoadSplat(dir / "odd.splat"), DataError);
}

TEST(GaussianIo, DispatchByExtension) {
  TempDir dir("dispatch");
  const GaussianCloud cloud = testing::RandomGaussians(10, 7);
  for (const char* name : {"a.pcd", "a.ply", "a.PLY", "a.splat"}) {
    SaveGaussians(dir / name, cloud);
    EXPECT_EQ(LoadGaussians(dir / name).size(), cloud.size()) << name;
  }
  EXPECT_THROW(SaveGaussians(dir / "a.xyz", cloud), DataError);
  EXPECT_THROW(LoadGaussians(dir / "a.xyz"), DataError);
  EXPECT_FALSE(std::filesystem::exists(dir / "a.xyz"));
}

}  // namespace
}  // namespace pugs::io
