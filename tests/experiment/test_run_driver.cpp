// The run driver: restart bit for bit, determinism, checkpoint round trip.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <tuple>

#include "../test_temp.hpp"
#include "crushdem/core/error.hpp"
#include "crushdem/engine/simulation.hpp"
#include "crushdem/experiment/diagnostics.hpp"
#include "crushdem/experiment/run_driver.hpp"
#include "crushdem/io/checkpoint.hpp"
#include "run_fixture.hpp"

namespace fs = std::filesystem;
using crushdem::experiment::RunOptions;
using crushdem::experiment::RunResult;

namespace {

fs::path fresh(const std::string& name) {
  const fs::path dir = crushdem::test::temp_root() / ("crushdem_run_driver_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// A case directory with bed.csv and config.toml (with spatial_sort: slots
// re-sorted in Morton order at every neighbour-list rebuild).
fs::path make_case(const std::string& name, int threads, int steps, bool spatial_sort = false) {
  const fs::path dir = fresh(name);
  crushdem::test::write_bed_csv(dir / "bed.csv", 300, 42);
  std::string text = crushdem::test::bed_config(threads, steps);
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

// (threads, spatial_sort)
class RestartTest : public ::testing::TestWithParam<std::tuple<int, bool>> {};

TEST_P(RestartTest, ContinuesBitForBitFromAMidRunCheckpoint) {
  const auto [threads, sorted] = GetParam();
  const fs::path dir = make_case("restart_" + std::to_string(threads) + (sorted ? "_sorted" : ""),
                                 threads, 20000, sorted);
  const RunResult whole = run_into(dir / "config.toml", dir / "whole");
  ASSERT_EQ(whole.steps, 20000u);
  const fs::path mid = dir / "whole" / "checkpoints" / "step-000000010000.ckpt";
  ASSERT_TRUE(fs::exists(mid));

  // The run must have made contacts with friction and walls to mean anything.
  const auto final_checkpoint =
      crushdem::io::read_checkpoint(dir / "whole" / "checkpoints" / "step-000000020000.ckpt");
  std::size_t springs = 0;
  for (std::size_t k = 0; k < final_checkpoint.pairs.size(); ++k) {
    springs += final_checkpoint.pairs.touching(k) && final_checkpoint.pairs.sx[k] != 0 ? 1 : 0;
  }
  EXPECT_GT(springs, 20u);
  // Only the contacts are stored (the candidates within the skin that do not
  // touch carry no history; docs/checkpoints.md), and the restart below still
  // continues bit for bit.
  std::size_t not_touching = 0;
  for (std::size_t k = 0; k < final_checkpoint.pairs.size(); ++k) {
    not_touching += final_checkpoint.pairs.touching(k) ? 0 : 1;
  }
  EXPECT_EQ(not_touching, 0u);
  std::size_t wall_touching = 0;
  for (auto t : final_checkpoint.walls.touching) {
    wall_touching += t;
  }
  EXPECT_GT(wall_touching, 10u);
  EXPECT_LT(final_checkpoint.walls.walls[5].point.z, 0.026);  // the lid moved
  // The sort must have moved spheres (the file's order is the handles' order).
  bool moved = false;
  for (std::size_t i = 0; i < final_checkpoint.particles.size(); ++i) {
    moved = moved || final_checkpoint.particles.handle[i].index != i;
  }
  EXPECT_EQ(moved, sorted);

  const RunResult again = run_into(dir / "config.toml", dir / "restarted", mid);
  EXPECT_EQ(again.steps, whole.steps);
  EXPECT_EQ(again.state_hash, whole.state_hash);
  const auto a = crushdem::io::read_checkpoint(dir / "whole/checkpoints/step-000000020000.ckpt");
  const auto b =
      crushdem::io::read_checkpoint(dir / "restarted/checkpoints/step-000000020000.ckpt");
  ASSERT_EQ(a.particles.size(), b.particles.size());
  for (std::size_t i = 0; i < a.particles.size(); ++i) {
    ASSERT_EQ(a.particles.x[i], b.particles.x[i]) << i;
    ASSERT_EQ(a.particles.y[i], b.particles.y[i]) << i;
    ASSERT_EQ(a.particles.z[i], b.particles.z[i]) << i;
    ASSERT_EQ(a.particles.vx[i], b.particles.vx[i]) << i;
    ASSERT_EQ(a.particles.vy[i], b.particles.vy[i]) << i;
    ASSERT_EQ(a.particles.vz[i], b.particles.vz[i]) << i;
    ASSERT_EQ(a.particles.wx[i], b.particles.wx[i]) << i;
    ASSERT_EQ(a.particles.fz[i], b.particles.fz[i]) << i;
  }
  // Everything else too: the checkpoint files (contacts, walls, recorded
  // outputs) and the time series are byte-identical.
  EXPECT_EQ(crushdem::test::read_text(dir / "whole/checkpoints/step-000000020000.ckpt"),
            crushdem::test::read_text(dir / "restarted/checkpoints/step-000000020000.ckpt"));
  EXPECT_EQ(crushdem::test::read_text(dir / "whole/states.csv"),
            crushdem::test::read_text(dir / "restarted/states.csv"));
  EXPECT_EQ(crushdem::test::read_text(dir / "whole/snapshots.pvd"),
            crushdem::test::read_text(dir / "restarted/snapshots.pvd"));
}

INSTANTIATE_TEST_SUITE_P(ThreadsAndSort, RestartTest,
                         ::testing::Combine(::testing::Values(1, 2), ::testing::Bool()));

TEST(RunDriver, IdenticalRunsGiveTheSameStateHash) {
  const fs::path dir = make_case("determinism", 2, 2500);
  const RunResult first = run_into(dir / "config.toml", dir / "first");
  const RunResult second = run_into(dir / "config.toml", dir / "second");
  EXPECT_EQ(first.state_hash, second.state_hash);
  EXPECT_EQ(crushdem::test::read_text(dir / "first/states.csv"),
            crushdem::test::read_text(dir / "second/states.csv"));
}

TEST(RunDriver, RefusesACheckpointOfOtherPhysics) {
  const fs::path dir = make_case("other_physics", 1, 2000);
  run_into(dir / "config.toml", dir / "whole");
  std::string text = crushdem::test::bed_config(1, 4000);
  text.replace(text.find("friction = 0.5"), 14, "friction = 0.3");
  crushdem::test::write_text(dir / "changed.toml", text);
  try {
    run_into(dir / "changed.toml", dir / "changed",
             dir / "whole/checkpoints/step-000000002000.ckpt");
    FAIL() << "expected an InputError";
  } catch (const crushdem::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("other physics"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "changed"));
}

TEST(RunDriver, ARestartMayRunLonger) {
  const fs::path dir = make_case("longer", 1, 2000);
  run_into(dir / "config.toml", dir / "short");
  crushdem::test::write_text(dir / "long.toml", crushdem::test::bed_config(1, 3000));
  const RunResult r =
      run_into(dir / "long.toml", dir / "short", dir / "short/checkpoints/step-000000002000.ckpt");
  EXPECT_EQ(r.steps, 3000u);
}

TEST(Checkpoint, RoundTripIsExactAndDamageIsDetected) {
  const fs::path dir = make_case("roundtrip", 1, 2000);
  run_into(dir / "config.toml", dir / "run");
  const fs::path file = dir / "run/checkpoints/step-000000002000.ckpt";
  const auto c = crushdem::io::read_checkpoint(file);
  EXPECT_EQ(c.step, 2000u);
  EXPECT_EQ(c.particles.size(), 300u);
  crushdem::io::write_checkpoint(dir / "copy.ckpt", c);
  EXPECT_EQ(crushdem::test::read_text(file), crushdem::test::read_text(dir / "copy.ckpt"));

  std::string bytes = crushdem::test::read_text(file);
  bytes[bytes.size() / 2] ^= 0x10;
  crushdem::test::write_text(dir / "damaged.ckpt", bytes);
  EXPECT_THROW(crushdem::io::read_checkpoint(dir / "damaged.ckpt"), crushdem::InputError);
  crushdem::test::write_text(dir / "short.ckpt", bytes.substr(0, 100));
  EXPECT_THROW(crushdem::io::read_checkpoint(dir / "short.ckpt"), crushdem::InputError);
}

}  // namespace
