// `crushdem analyze` run as a user would, on a hand-checkable sphere set.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <string>

#include "cli_test_util.hpp"

namespace fs = std::filesystem;
using crushdem::test::fresh_directory;
using crushdem::test::run_crushdem;

namespace {

void write(const fs::path& file, const std::string& content) { std::ofstream(file) << content; }

std::string read(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// 10: r = 1 touching 11, 12 (r = 0.5) and 13 (r = 0.25); 11 and 12 touch;
// 13 touches 11 at two points (listed twice); 14 (r = 1) is a rattler.
//   Z_sm / Z_bg:  10: 3/0   11: 2/1 (12 is equal)   12: 0/1   13: 0/3   14: 0/0
//   smallest: 12, 13, 14.   In units of 4 pi / 3: V_S = 1 + 2/8 + 1/64 + 1
//   = 2.265625, V_sm = 1/8 + 1/64 + 1 = 1.140625.
const char* spheres_csv =
    "id,x,y,z,r,iteration\n"
    "10,0,0,0,1,0\n"
    "11,2,0,0,0.5,1\n"
    "12,0,2,0,0.5,1\n"
    "13,0,0,2,0.25,2\n"
    "14,5,5,5,1,0\n";
const char* contacts_csv = "i,j\n10,11\n10,12\n11,12\n10,13\n13,11\n13,11\n";

std::string args_for(const fs::path& dir, const std::string& container) {
  return "analyze --spheres " + (dir / "spheres.csv").string() + " --contacts " +
         (dir / "contacts.csv").string() + " --container " + container + " --out " +
         (dir / "out").string();
}

}  // namespace

TEST(CliAnalyze, HandMadeSetGivesTheHandComputedSummary) {
  const fs::path dir = fresh_directory("analyze_ok");
  write(dir / "spheres.csv", spheres_csv);
  write(dir / "contacts.csv", contacts_csv);
  const auto result = run_crushdem(args_for(dir, "box:10,10,10"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_NE(result.output.find("smallest particles"), std::string::npos) << result.output;

  const auto summary = nlohmann::json::parse(read(dir / "out" / "summary.json"));
  const double unit = 4.0 / 3.0 * std::numbers::pi;
  const double v_solid = 2.265625 * unit;
  EXPECT_EQ(summary["particles"], 5);
  EXPECT_EQ(summary["contacts"], 6);
  EXPECT_NEAR(summary["v_solid"].get<double>(), v_solid, 1e-12);
  EXPECT_DOUBLE_EQ(summary["v_total"].get<double>(), 1000.0);
  EXPECT_NEAR(summary["v_voids"].get<double>(), 1000.0 - v_solid, 1e-10);
  EXPECT_NEAR(summary["voids_ratio"].get<double>(), (1000.0 - v_solid) / v_solid, 1e-10);
  EXPECT_NEAR(summary["porosity"].get<double>(), (1000.0 - v_solid) / 1000.0, 1e-14);
  EXPECT_DOUBLE_EQ(summary["mean_coordination"].get<double>(), 12.0 / 5.0);
  EXPECT_DOUBLE_EQ(summary["mean_distinct_neighbours"].get<double>(), 10.0 / 5.0);
  EXPECT_EQ(summary["distinct_sizes"], 3);
  EXPECT_EQ(summary["smallest"]["count"], 3);
  EXPECT_NEAR(summary["smallest"]["v_sm"].get<double>(), 1.140625 * unit, 1e-12);
  EXPECT_NEAR(summary["smallest"]["v_sm_star"].get<double>(), 1.140625 / 2.265625, 1e-14);
  EXPECT_EQ(summary["z_le_5"]["count"], 5);
  EXPECT_NEAR(summary["z_le_5"]["v_sm_star"].get<double>(), 1.0, 1e-14);
  EXPECT_EQ(summary["physically_smallest"]["count"], 1);
  EXPECT_NEAR(summary["physically_smallest"]["v_sm_star"].get<double>(), 0.015625 / 2.265625,
              1e-14);
  EXPECT_EQ(summary["fractal_fit"]["points"], 0);  // too few particles for the automatic range

  EXPECT_EQ(read(dir / "out" / "particles.csv"),
            "id,d,contact_points,distinct_neighbours,z_smaller,z_bigger,is_smallest\n"
            "10,2,3,3,3,0,0\n"
            "11,1,4,3,2,1,0\n"
            "12,1,2,2,0,1,1\n"
            "13,0.5,3,2,0,3,1\n"
            "14,2,0,0,0,0,1\n");
  const std::string psd = read(dir / "out" / "psd.csv");
  EXPECT_EQ(psd.substr(0, psd.find('\n')), "diameter,count,percent_finer,number_larger");
  EXPECT_NE(psd.find("\n0.5,1,0.6896551724137"), std::string::npos) << psd;
  EXPECT_NE(psd.find("\n2,2,100,0\n"), std::string::npos) << psd;
}

TEST(CliAnalyze, EnclosingSphereAndRowNumbersWithoutIds) {
  // No id column: contacts refer to 0-based rows. One sphere of radius 1 in a
  // sphere of radius 2: porosity 7/8.
  const fs::path dir = fresh_directory("analyze_rows");
  write(dir / "spheres.csv", "x,y,z,r\n0,0,0,1\n");
  write(dir / "contacts.csv", "i,j\n");
  const auto result = run_crushdem(args_for(dir, "sphere:2"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const auto summary = nlohmann::json::parse(read(dir / "out" / "summary.json"));
  EXPECT_NEAR(summary["porosity"].get<double>(), 0.875, 1e-15);
  EXPECT_DOUBLE_EQ(summary["smallest"]["v_sm_star"].get<double>(), 1.0);  // a rattler
}

TEST(CliAnalyze, MalformedCsvIsRefusedNamingTheLineAndWritesNothing) {
  const fs::path dir = fresh_directory("analyze_bad_csv");
  write(dir / "spheres.csv", "id,x,y,z,r\n0,0,0,0,1\n1,1,0,0,1\n2,0,1,0,abc\n");
  write(dir / "contacts.csv", "i,j\n0,1\n");
  const auto result = run_crushdem(args_for(dir, "box:10,10,10"));
  EXPECT_EQ(result.exit_code, 2) << result.output;
  EXPECT_NE(result.output.find("spheres.csv:4: column r = 'abc'"), std::string::npos)
      << result.output;
  EXPECT_FALSE(fs::exists(dir / "out" / "summary.json"));
  EXPECT_FALSE(fs::exists(dir / "out" / "psd.csv"));
  EXPECT_FALSE(fs::exists(dir / "out" / "particles.csv"));
}

TEST(CliAnalyze, ContactWithUnknownIdNamesContactFileAndLine) {
  const fs::path dir = fresh_directory("analyze_bad_id");
  write(dir / "spheres.csv", spheres_csv);
  write(dir / "contacts.csv", "i,j\n10,11\n10,99\n");
  const auto result = run_crushdem(args_for(dir, "box:10,10,10"));
  EXPECT_EQ(result.exit_code, 2) << result.output;
  EXPECT_NE(result.output.find("contacts.csv:3: column j = '99'"), std::string::npos)
      << result.output;
  EXPECT_FALSE(fs::exists(dir / "out" / "summary.json"));
}

TEST(CliAnalyze, UnknownContainerKindAndBadDimensionsAreRefused) {
  const fs::path dir = fresh_directory("analyze_bad_container");
  write(dir / "spheres.csv", spheres_csv);
  write(dir / "contacts.csv", contacts_csv);
  for (const std::string container : {"tube:1,2", "sphere:-1", "box:1,2", "cylinder:1,x"}) {
    const auto result = run_crushdem(args_for(dir, container));
    EXPECT_EQ(result.exit_code, 2) << container << "\n" << result.output;
    EXPECT_NE(result.output.find("--container = '" + container + "'"), std::string::npos)
        << result.output;
    EXPECT_NE(result.output.find("sphere:R"), std::string::npos) << result.output;
  }
  EXPECT_FALSE(fs::exists(dir / "out" / "summary.json"));
}

TEST(CliAnalyze, NeedsExactlyOneContainer) {
  const fs::path dir = fresh_directory("analyze_no_container");
  write(dir / "spheres.csv", spheres_csv);
  write(dir / "contacts.csv", contacts_csv);
  const std::string base = "analyze --spheres " + (dir / "spheres.csv").string() + " --contacts " +
                           (dir / "contacts.csv").string() + " --out " + (dir / "out").string();
  EXPECT_EQ(run_crushdem(base).exit_code, 2);
  EXPECT_EQ(run_crushdem(base + " --container box:1,1,1 --container-volume 3").exit_code, 2);
  const auto by_volume = run_crushdem(base + " --container-volume 1000");
  ASSERT_EQ(by_volume.exit_code, 0) << by_volume.output;
  const auto summary = nlohmann::json::parse(read(dir / "out" / "summary.json"));
  EXPECT_DOUBLE_EQ(summary["v_total"].get<double>(), 1000.0);
}

TEST(CliAnalyze, HelpDescribesTheFormats) {
  const auto result = run_crushdem("analyze --help");
  EXPECT_EQ(result.exit_code, 0);
  for (const char* needle : {"x,y,z,r", "i,j", "sphere:R", "cylinder:R,H", "box:LX,LY,LZ",
                             "summary.json", "psd.csv", "particles.csv", "docs/analysis.md"}) {
    EXPECT_NE(result.output.find(needle), std::string::npos) << needle;
  }
}
