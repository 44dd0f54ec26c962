// `crushdem apollonian` as a user runs it: outputs and their stable columns,
// and bad input refused before any work with a message naming the option.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "cli_test_util.hpp"

namespace fs = std::filesystem;
using crushdem::test::fresh_directory;
using crushdem::test::run_crushdem;

namespace {
std::string first_line(const fs::path& file) {
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);
  return line;
}
std::size_t line_count(const fs::path& file) {
  std::ifstream in(file);
  std::size_t n = 0;
  std::string line;
  while (std::getline(in, line)) {
    ++n;
  }
  return n;
}
}  // namespace

TEST(CliApollonian, WritesTheRunDirectoryWithStableColumns) {
  const auto dir = fresh_directory("apollonian_ok");
  const auto result = run_crushdem("apollonian --iterations 5 --out " + (dir / "run").string());
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const fs::path run = dir / "run";
  EXPECT_EQ(first_line(run / "spheres.csv"), "id,x,y,z,r,iteration");
  EXPECT_EQ(line_count(run / "spheres.csv"), 1800u);  // header + 1,799 spheres
  EXPECT_EQ(first_line(run / "contacts.csv"), "i,j");
  EXPECT_EQ(line_count(run / "contacts.csv"), 7643u);  // header + 7,642 contacts
  EXPECT_EQ(first_line(run / "iterations.csv").rfind(
                "iteration,spheres,new_spheres,d_min,n_d_min,d_max,n_d_max,distinct_sizes,"
                "porosity,v_solid,v_sm,v_sm_star,n_smallest,contacts",
                0),
            0u);
  EXPECT_EQ(line_count(run / "iterations.csv"), 7u);  // header + iterations 0..5
  EXPECT_EQ(first_line(run / "psd.csv"), "diameter,count,percent_finer,number_larger");
  EXPECT_TRUE(fs::exists(run / "packing.vtp"));
  std::ifstream in(run / "summary.json");
  const auto summary = nlohmann::json::parse(in);
  EXPECT_EQ(summary["spheres"].get<int>(), 1799);
  EXPECT_EQ(summary["contacts"].get<int>(), 7642);
  EXPECT_EQ(summary["n_d_max"].get<int>(), 4);
  EXPECT_NEAR(summary["d_max"].get<double>(), 2.0, 1e-12);
  // porosity = 1 - V_S / V_T, V_T the enclosing sphere.
  const double v_total = summary["v_total"].get<double>();
  EXPECT_NEAR(v_total, 4.0 / 3.0 * M_PI * std::pow(1 + std::sqrt(1.5), 3), 1e-9);
  EXPECT_NEAR(summary["porosity"].get<double>(), 1 - summary["v_solid"].get<double>() / v_total,
              1e-12);
  for (const auto& entry : fs::directory_iterator(run)) {
    EXPECT_NE(entry.path().extension(), ".tmp") << entry.path();
  }
}

TEST(CliApollonian, RefusesOutOfRangeOptions) {
  const auto dir = fresh_directory("apollonian_bad");
  struct Case {
    std::string args;
    std::string must_mention;
  };
  for (const Case& c : {Case{"--iterations 20", "--iterations"}, Case{"--iterations -1", "--iterations"},
                        Case{"--min-radius 0", "--min-radius"}, Case{"--min-radius 1.5", "--min-radius"},
                        Case{"--iterations 3 --min-radius 0.1", "stopping rule"},
                        Case{"--tangency-tolerance 0.5", "--tangency-tolerance"},
                        Case{"--bogus 3", "bogus"}}) {
    const auto result = run_crushdem("apollonian " + c.args + " --out " + (dir / "run").string());
    EXPECT_EQ(result.exit_code, 2) << c.args << "\n" << result.output;
    EXPECT_NE(result.output.find(c.must_mention), std::string::npos) << c.args << "\n" << result.output;
    EXPECT_FALSE(fs::exists(dir / "run" / "summary.json")) << c.args;
  }
}

TEST(CliApollonian, RefusesAPackingThatWouldNotFitInMemoryNamingTheEstimate) {
  const auto dir = fresh_directory("apollonian_memory");
  const auto result = run_crushdem("apollonian --min-radius 1e-5 --out " + (dir / "run").string());
  EXPECT_EQ(result.exit_code, 2) << result.output;
  EXPECT_NE(result.output.find("--min-radius"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("GiB"), std::string::npos) << result.output;
  EXPECT_FALSE(fs::exists(dir / "run"));
}

TEST(CliApollonian, RefusesAnUnwritableOutputDirectory) {
  const auto dir = fresh_directory("apollonian_unwritable");
  { std::ofstream(dir / "a_file") << "x"; }
  const auto result = run_crushdem("apollonian --iterations 2 --out " + (dir / "a_file" / "run").string());
  EXPECT_EQ(result.exit_code, 2) << result.output;
  EXPECT_NE(result.output.find("--out"), std::string::npos) << result.output;
}
