// `crushdem run` with clumps: a clump file and shape templates in the config,
// restart bit for bit, the snapshot's body arrays, and bad clump input.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <sstream>
#include <string>
#include <tuple>

#include "../test_temp.hpp"
#include "crushdem/core/error.hpp"
#include "crushdem/experiment/run_driver.hpp"
#include "crushdem/io/checkpoint.hpp"
#include "run_fixture.hpp"

namespace fs = std::filesystem;
using crushdem::experiment::RunOptions;
using crushdem::experiment::RunResult;

namespace {

const fs::path shapes_dir = fs::path(CRUSHDEM_SOURCE_DIR) / "examples" / "shapes";

fs::path fresh(const std::string& name) {
  const fs::path dir = crushdem::test::temp_root() / ("crushdem_clump_run_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// 100 clumps (shapes A and C alternating, d_e = 2 mm) on a 5 x 5 x 4 lattice of
// spacing 3 mm with random orientations and velocities, falling into the
// fixture's 16.8 mm box.
void write_clumps_csv(const fs::path& path) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> speed(-1.0, 1.0);
  std::ofstream out(path);
  out << "shape,x,y,z,d,qw,qx,qy,qz,vx,vy,vz\n";
  out.precision(17);
  const double a = 3.0e-3;
  for (int k = 0; k < 100; ++k) {
    const int layer = k / 25;
    const int ix = k % 5;
    const int iy = (k % 25) / 5;
    out << k % 2 << ',' << (ix + 0.5) * a << ',' << (iy + 0.5) * a << ',' << (layer + 0.6) * a
        << ",2e-3," << gauss(rng) << ',' << gauss(rng) << ',' << gauss(rng) << ',' << gauss(rng)
        << ',' << speed(rng) << ',' << speed(rng) << ',' << speed(rng) - 0.5 << '\n';
  }
}

std::string clump_config(int threads, int steps) {
  std::string text = crushdem::test::bed_config(threads, steps);
  const std::string from = "file = \"bed.csv\"\n";
  text.replace(text.find(from), from.size(),
               "clump_file = \"clumps.csv\"\nshapes = [\"" + (shapes_dir / "A.toml").string() +
                   "\", \"" + (shapes_dir / "C.toml").string() + "\"]\n");
  // The box of the fixture is 16.8 mm wide: the lattice above fits it.
  return text;
}

// spatial_sort: slots and bodies re-sorted at every rebuild (a clump's members
// side by side, the bodies in their members' order).
fs::path make_case(const std::string& name, int threads, int steps, bool spatial_sort = false) {
  const fs::path dir = fresh(name);
  write_clumps_csv(dir / "clumps.csv");
  std::string text = clump_config(threads, steps);
  if (spatial_sort) {
    const std::string seed = "seed = 7\n";
    text.replace(text.find(seed), seed.size(), seed + "spatial_sort = true\n");
  }
  crushdem::test::write_text(dir / "config.toml", text);
  return dir;
}

RunResult run_into(const fs::path& config, const fs::path& out, const fs::path& restart = {}) {
  RunOptions o;
  o.config = config;
  o.output = out;
  o.restart = restart;
  return crushdem::experiment::run(o);
}

class ClumpRestart : public ::testing::TestWithParam<std::tuple<int, bool>> {};

TEST_P(ClumpRestart, ContinuesBitForBit) {
  const auto [threads, sorted] = GetParam();
  const fs::path dir = make_case("restart_" + std::to_string(threads) + (sorted ? "_sorted" : ""),
                                 threads, 20000, sorted);
  const RunResult whole = run_into(dir / "config.toml", dir / "whole");
  const fs::path mid = dir / "whole" / "checkpoints" / "step-000000010000.ckpt";
  ASSERT_TRUE(fs::exists(mid));
  const auto end = crushdem::io::read_checkpoint(dir / "whole/checkpoints/step-000000020000.ckpt");
  ASSERT_EQ(end.clumps.size(), 100U);
  ASSERT_EQ(end.particles.size(), 50U * 2 + 50U * 3);
  // Something happened: the (dilute, fast) clumps collided — contacts last some
  // 30 us, so states.csv sees a few at a time — and spun up (they start
  // without spin: only contacts turn them).
  std::istringstream states(crushdem::test::read_text(dir / "whole/states.csv"));
  std::string line;
  std::getline(states, line);
  long most_contacts = 0;
  while (std::getline(states, line)) {
    std::istringstream row(line);
    std::string field;
    for (int k = 0; k < 4; ++k) {
      std::getline(row, field, ',');
    }
    most_contacts = std::max(most_contacts, std::stol(field));
  }
  EXPECT_GE(most_contacts, 3);
  double spin = 0;
  for (std::size_t c = 0; c < end.clumps.size(); ++c) {
    spin = std::max(spin, std::hypot(end.clumps.wx[c], end.clumps.wy[c], end.clumps.wz[c]));
  }
  EXPECT_GT(spin, 10.0);

  const RunResult again = run_into(dir / "config.toml", dir / "restarted", mid);
  EXPECT_EQ(again.state_hash, whole.state_hash);
  EXPECT_EQ(crushdem::test::read_text(dir / "whole/checkpoints/step-000000020000.ckpt"),
            crushdem::test::read_text(dir / "restarted/checkpoints/step-000000020000.ckpt"));
  EXPECT_EQ(crushdem::test::read_text(dir / "whole/states.csv"),
            crushdem::test::read_text(dir / "restarted/states.csv"));
}

INSTANTIATE_TEST_SUITE_P(ThreadsAndSort, ClumpRestart,
                         ::testing::Combine(::testing::Values(1, 2), ::testing::Bool()));

TEST(ClumpRun, SnapshotsCarryBodyIdDiameterAndOrientation) {
  const fs::path dir = make_case("snapshot", 1, 2500);
  run_into(dir / "config.toml", dir / "out");
  const std::string vtu = crushdem::test::read_text(dir / "out/snapshots/step-000000002500.vtu");
  for (const char* array : {"Name=\"body\"", "Name=\"d_e\"", "Name=\"orientation\""}) {
    EXPECT_NE(vtu.find(array), std::string::npos) << array;
  }
  EXPECT_NE(vtu.find("Name=\"orientation\" NumberOfComponents=\"4\""), std::string::npos);
  const std::string summary = crushdem::test::read_text(dir / "out/summary.json");
  EXPECT_NE(summary.find("\"clumps\": 100"), std::string::npos) << summary;
}

// Bad clump input: an InputError naming the file, key and value, before any output.
void expect_error(const fs::path& dir, const std::vector<std::string>& fragments) {
  try {
    run_into(dir / "config.toml", dir / "out");
    FAIL() << "no error";
  } catch (const crushdem::InputError& e) {
    const std::string what = e.what();
    for (const auto& f : fragments) {
      EXPECT_NE(what.find(f), std::string::npos) << what << "\nmissing: " << f;
    }
  }
  EXPECT_FALSE(fs::exists(dir / "out" / "states.csv"));
}

TEST(ClumpRun, ShapeIndexBeyondTheShapesIsRefusedWithTheLine) {
  const fs::path dir = make_case("bad_shape", 1, 100);
  std::ofstream(dir / "clumps.csv") << "shape,x,y,z,d,qw,qx,qy,qz\n0,0.005,0.005,0.005,2e-3,1,0,0,0\n"
                                       "2,0.010,0.005,0.005,2e-3,1,0,0,0\n";
  expect_error(dir, {"clumps.csv:3", "shape", "'2'", "below 2"});
}

TEST(ClumpRun, ZeroQuaternionIsRefused) {
  const fs::path dir = make_case("bad_quaternion", 1, 100);
  std::ofstream(dir / "clumps.csv") << "shape,x,y,z,d,qw,qx,qy,qz\n1,0.005,0.005,0.005,2e-3,0,0,0,0\n";
  expect_error(dir, {"clumps.csv:2", "qw,qx,qy,qz", "non-zero"});
}

TEST(ClumpRun, ClumpFileWithoutShapesIsRefused) {
  const fs::path dir = make_case("no_shapes", 1, 100);
  std::string text = clump_config(1, 100);
  text.replace(text.find("shapes = ["), 10, "# shapes = [");
  crushdem::test::write_text(dir / "config.toml", text);
  expect_error(dir, {"config.toml", "particles.shapes", "(missing)"});
}

TEST(ClumpRun, ShapeWithNoSubSpheresIsRefusedNamingTheShapeFile) {
  const fs::path dir = make_case("empty_shape", 1, 100);
  crushdem::test::write_text(dir / "empty.toml", "name = \"empty\"\n");
  std::string text = clump_config(1, 100);
  const std::string a = (shapes_dir / "A.toml").string();
  text.replace(text.find(a), a.size(), (dir / "empty.toml").string());
  crushdem::test::write_text(dir / "config.toml", text);
  expect_error(dir, {"empty.toml", "sphere"});
}

TEST(ClumpRun, OverlappingClumpsAreRefusedNamingBothLines) {
  const fs::path dir = make_case("overlap", 1, 100);
  std::ofstream(dir / "clumps.csv") << "shape,x,y,z,d,qw,qx,qy,qz\n0,0.005,0.005,0.005,2e-3,1,0,0,0\n"
                                       "0,0.0055,0.005,0.005,2e-3,1,0,0,0\n";
  expect_error(dir, {"clumps.csv:2", "clumps.csv:3", "overlap"});
}

}  // namespace
