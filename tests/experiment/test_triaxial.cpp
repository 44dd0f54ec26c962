// The triaxial experiment of `crushdem run` ([cell] configs): the stable
// columns of states.csv, isotropic stages in equilibrium, no leak in a fast
// compression, elastic unloading of a frictionless sample, bad configs,
// restarts from checkpoints (identical continuation, other physics refused).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <map>
#include <numbers>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "../test_temp.hpp"
#include "crushdem/core/error.hpp"
#include "crushdem/core/stop_request.hpp"
#include "crushdem/experiment/diagnostics.hpp"
#include "crushdem/experiment/run_driver.hpp"
#include "crushdem/experiment/triaxial.hpp"
#include "crushdem/io/checkpoint.hpp"
#include "run_fixture.hpp"
#include "states_fixture.hpp"

namespace fs = std::filesystem;

namespace {

fs::path fresh(const std::string& name) {
  const fs::path dir = crushdem::test::temp_root() / ("crushdem_triaxial_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// 110 spheres of 2 mm in a cell of radius 5 mm and height 20 mm (solid
// fraction 0.29 as placed), Hertz-Mindlin quartz, compressed from 0.1 MPa.
std::string config(const std::string& protocol, double friction = 0.5, double speed = 0.2,
                   const std::string& extra_cell = "") {
  return "[simulation]\nsafety_factor = 0.2\ngravity = [0, 0, 0]\nlocal_damping = 0.7\n"
         "threads = 1\nseed = 3\n"
         "[contact]\nlaw = \"hertz_mindlin\"\nshear_modulus = 28e9\npoisson_ratio = 0.25\n"
         "restitution = 0.5\nfriction = " +
         std::to_string(friction) +
         "\n[cell]\nradius = 0.005\nheight = 0.02\nn_around = 20\nn_rings = 11\n"
         "membrane_max_speed = " +
         std::to_string(speed) + "\nplaten_max_speed = " + std::to_string(speed) + "\n" +
         extra_cell +
         "[sample]\ncount = 110\nd = 0.002\npreparation_friction = 0.1\n"
         "[protocol]\n" +
         protocol +
         "[equilibrium]\nunbalanced_force_ratio = 5e-3\nservo_error = 0.01\n"
         "inertial_number = 1e-4\ncheck_interval = 500\nmax_steps = 400000\n"
         "[output]\nprogress_interval = 0\n";
}

// `text` with the first `from` replaced by `to`.
std::string replaced(std::string text, const std::string& from, const std::string& to) {
  text.replace(text.find(from), from.size(), to);
  return text;
}

// Runs `text` into dir/out; restart: a checkpoint to continue from.
crushdem::experiment::RunResult run(const fs::path& dir, const std::string& text,
                                    const fs::path& restart = {}, bool resume = false) {
  crushdem::test::write_text(dir / "config.toml", text);
  crushdem::experiment::RunOptions o;
  o.config = dir / "config.toml";
  o.output = dir / "out";
  o.restart = restart;
  o.resume = resume;
  return crushdem::experiment::run(o);
}

using crushdem::test::read_states;
using crushdem::test::States;
using crushdem::test::states_without_wall_time;

TEST(Triaxial, IsotropicStagesInEquilibriumWithTheStableColumns) {
  const fs::path dir = fresh("stages");
  // Snapshots at chosen stages: none listed here but the first and the last.
  std::string text = config("start_stress = 1e5\nend_stress = 1e6\nstages = 2\n");
  text.replace(text.find("[output]\n"), 9, "[output]\nsnapshot_stages = [7]\n");
  run(dir, text);
  EXPECT_FALSE(fs::exists(dir / "out/snapshots/stage-001.vtu")) << "stage 1 was not chosen";
  const States s = read_states(dir / "out/states.csv");
  const std::vector<std::string> stable{"stage", "sigma_axial", "sigma_radial", "p", "q", "v_total",
                                        "v_solid", "e", "n", "particles", "coordination",
                                        "unbalanced_force_ratio", "inertial_number", "steps", "wall_s"};
  ASSERT_GE(s.header.size(), stable.size());
  for (std::size_t c = 0; c < stable.size(); ++c) {
    EXPECT_EQ(s.header[c], stable[c]);
  }
  ASSERT_EQ(s.rows.size(), 3U);  // stage 0 (prepared) + 2 stages
  const double targets[] = {1e5, std::sqrt(1e5 * 1e6), 1e6};
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_NEAR(s.at(k, "sigma_axial") / targets[k], 1, 0.01) << k;
    EXPECT_NEAR(s.at(k, "sigma_radial") / targets[k], 1, 0.01) << k;  // the membrane's target
    EXPECT_NEAR(s.at(k, "sigma_axial") / s.at(k, "sigma_radial"), 1, 0.02) << k;  // isotropic
    EXPECT_NEAR(s.at(k, "p"), (s.at(k, "sigma_axial") + 2 * s.at(k, "sigma_radial")) / 3, 1e-6 * targets[k]);
    EXPECT_LT(s.at(k, "unbalanced_force_ratio"), 5e-3);
    EXPECT_EQ(s.at(k, "converged"), 1.0);
    const double e = s.at(k, "e");
    EXPECT_NEAR(e, (s.at(k, "v_total") - s.at(k, "v_solid")) / s.at(k, "v_solid"), 1e-9);
    EXPECT_NEAR(s.at(k, "n"), e / (1 + e), 1e-9);
    EXPECT_GT(e, 0.45);  // a random packing of equal spheres: e between about 0.55 and 0.9
    EXPECT_LT(e, 1.0);
    EXPECT_EQ(s.at(k, "particles"), 110.0);
    EXPECT_GT(s.at(k, "coordination"), 3.5);
  }
  // Compression: the voids ratio falls and the coordination rises.
  EXPECT_LT(s.at(2, "e"), s.at(0, "e"));
  EXPECT_GE(s.at(2, "coordination"), s.at(0, "coordination"));
  for (const char* f : {"snapshots/stage-000.vtu", "snapshots/stage-002.vtu",
                        "snapshots/membrane-stage-002.vtu", "snapshots.pvd",
                        "membrane.pvd", "summary.json", "config.toml"}) {
    EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;
  }
}

TEST(Triaxial, FastCompressionLeaksNothing) {
  // Membrane and platens 10x faster than the example's: the preparation closes
  // the cell on the loose sample by more than 40% in volume, then a jump to
  // 20 MPa. The engine checks for leaks every 100 steps and would stop with a
  // RuntimeFault naming the particle.
  const fs::path dir = fresh("fast");
  std::string text = config("stresses = [1e5, 2e7]\n", 0.5, 0.5);
  text.replace(text.find("max_steps = 400000"), 18, "max_steps = 60000");
  EXPECT_NO_THROW(run(dir, text));
  const States s = read_states(dir / "out/states.csv");
  ASSERT_EQ(s.rows.size(), 2U);
  const double cylinder = 3.14159265358979 * 0.005 * 0.005 * 0.02;
  EXPECT_LT(s.at(0, "v_total"), 0.6 * cylinder) << "compressed by more than 40% in volume";
  EXPECT_NEAR(s.at(1, "p") / 2e7, 1, 0.05);
}

TEST(Triaxial, FrictionlessSampleUnloadsElastically) {
  // Frictionless spheres still rearrange on the first loading (the prepared
  // packing is not at its densest); once loaded, a cycle 0.1 -> 10 -> 0.1 MPa
  // is elastic (Hertz contacts, no friction): the second cycle ends where the
  // first did and reaches the same e at 10 MPa.
  const fs::path dir = fresh("elastic");
  std::string text = config("stresses = [1e5, 1e7, 1e5, 1e7, 1e5]\n", 0.0);
  text.replace(text.find("preparation_friction = 0.1"), 26, "preparation_friction = 0.0");
  // A frictionless sample creeps for long at 0.1 MPa: cap the stages (the
  // assertions below do not need stage 0 in equilibrium).
  text.replace(text.find("max_steps = 400000"), 18, "max_steps = 100000");
  run(dir, text);
  const States s = read_states(dir / "out/states.csv");
  ASSERT_EQ(s.rows.size(), 5U);
  EXPECT_NEAR(s.at(4, "p") / 1e5, 1, 0.01);
  const double swing = s.at(2, "e") - s.at(3, "e");  // elastic change of e over the cycle
  EXPECT_GT(swing, 0.005) << "10 MPa must compress the contacts";
  EXPECT_NEAR(s.at(4, "e"), s.at(2, "e"), 0.1 * swing) << "the second unloading returns";
  EXPECT_NEAR(s.at(3, "e"), s.at(1, "e"), 0.1 * swing) << "the second loading repeats the first";
}

TEST(Triaxial, ClumpSampleReachesAnIsotropicStage) {
  // 60 clumps, half of shape C (3 sub-spheres) and half of shape A (2), d_e = 2 mm:
  // sample generation with random orientations, compaction and a stage at
  // 0.3 MPa, as for spheres; sub-spheres of a clump never count as contacts.
  const fs::path dir = fresh("clumps");
  const fs::path shapes = fs::path(CRUSHDEM_SOURCE_DIR) / "examples" / "shapes";
  std::string text = config("stresses = [1e5, 3e5]\n");
  text.replace(text.find("[sample]\ncount = 110"), 20,
               "[sample]\nshapes = [\"" + (shapes / "C.toml").string() + "\", \"" +
                   (shapes / "A.toml").string() + "\"]\nfractions = [1, 1]\ncount = 60");
  // (The low-friction compaction of clumps takes the full 400,000 steps here:
  // the longest test of the suite, some 40 s.)
  run(dir, text);
  const States s = read_states(dir / "out/states.csv");
  ASSERT_EQ(s.rows.size(), 2U);
  EXPECT_EQ(s.at(1, "particles"), 60.0);
  EXPECT_NEAR(s.at(1, "sigma_axial") / 3e5, 1, 0.01);
  EXPECT_NEAR(s.at(1, "sigma_radial") / 3e5, 1, 0.01);
  EXPECT_EQ(s.at(1, "converged"), 1.0);
  EXPECT_GT(s.at(1, "coordination"), 4.0);  // clumps interlock: more contact points than spheres
  const std::string summary = crushdem::test::read_text(dir / "out/summary.json");
  EXPECT_NE(summary.find("\"clumps\": 60"), std::string::npos);
  // The solid volume is the clumps' exact union volume: 60 x pi/6 d^3.
  EXPECT_NEAR(s.at(1, "v_solid") / (60 * 3.14159265358979 / 6 * 8e-9), 1, 1e-9);
}

void expect_bad(const std::string& name, const std::string& text, const std::vector<std::string>& fragments) {
  const fs::path dir = fresh(name);
  try {
    run(dir, text);
    FAIL() << "no error for " << name;
  } catch (const crushdem::InputError& e) {
    for (const auto& f : fragments) {
      EXPECT_NE(std::string(e.what()).find(f), std::string::npos) << e.what() << "\nmissing " << f;
    }
  }
  EXPECT_FALSE(fs::exists(dir / "out" / "states.csv"));
}

TEST(Triaxial, BadConfigsAreRefusedBeforeAnyWork) {
  expect_bad("negative", config("start_stress = -1e5\nend_stress = 1e6\nstages = 2\n"),
             {"protocol.start_stress", "-100000"});
  expect_bad("facets",
             [] {
               std::string t = config("start_stress = 1e5\nend_stress = 1e6\nstages = 2\n");
               t.replace(t.find("n_around = 20"), 13, "n_around = 4");
               return t;
             }(),
             {"cell.n_around", "4", ">= 8"});
  expect_bad("hold",
             config("start_stress = 1e5\nend_stress = 1e6\nstages = 2\n", 0.5, 0.2,
                    "membrane_hold_depth = -1e-3\n"),
             {"cell.membrane_hold_depth", "-0.001", "a finite length >= 0 [m]"});
  expect_bad("order", config("start_stress = 1e6\nend_stress = 1e5\nstages = 2\n"),
             {"protocol.end_stress", "above start_stress"});
  expect_bad("unknown", config("start_stress = 1e5\nend_stress = 1e6\nstages = 2\nspeed = 3\n"),
             {"protocol.speed", "start_stress"});
}

TEST(Triaxial, TheMembraneHoldsFinesByDefaultOnlyUnderBallSeries) {
  // docs/membrane.md, "Holding fines": a quarter of the facet width (2 pi
  // 5 mm / 20 / 4 = 0.393 mm) under ball_series, where coarse grains squeeze
  // fines through the membrane; 0 under the default scaling; the key wins.
  const fs::path dir = fresh("hold_default");
  const std::string base = config("start_stress = 1e5\nend_stress = 1e6\nstages = 2\n", 0.5, 0.2);
  auto hold = [&](const std::string& text) {
    crushdem::test::write_text(dir / "config.toml", text);
    return crushdem::experiment::membrane_hold_depth(
        crushdem::io::read_run_config(dir / "config.toml"));
  };
  const std::string linear =
      replaced(base, "law = \"hertz_mindlin\"\nshear_modulus = 28e9\npoisson_ratio = 0.25",
               "law = \"linear\"\neffective_modulus = 5e9\nstiffness_ratio = 1.0");
  const std::string series = replaced(linear, "stiffness_ratio = 1.0",
                                      "stiffness_ratio = 1.0\nstiffness_scaling = \"ball_series\"");
  EXPECT_EQ(hold(base), 0.0);
  EXPECT_EQ(hold(linear), 0.0);
  EXPECT_NEAR(hold(series), 0.25 * 2 * std::numbers::pi * 0.005 / 20, 1e-15);
  EXPECT_EQ(hold(replaced(series, "n_rings = 11", "n_rings = 11\nmembrane_hold_depth = 2e-4")),
            2e-4);
}

// Three stages after the preparation, each leg capped at 8000 steps (they end
// unconverged, at 0.8 to 0.98 of the targets with 3.5 to 4 contacts a sphere:
// enough for the identity of the continuation), the servos at 1 m/s so that
// the cell closes within the preparation and stage 0, and a checkpoint every
// 1500 steps or so within the legs besides those at the ends of the stages,
// all kept.
std::string restart_config(double friction = 0.5) {
  std::string text = config("stresses = [1e5, 3e5, 1e6]\n", friction, 1.0);
  text.replace(text.find("max_steps = 400000"), 18, "max_steps = 8000");
  return text + "checkpoint_interval = 3e-4\nkeep_checkpoints = 0\n";
}


void expect_same_run(const fs::path& a, const fs::path& b) {
  using crushdem::test::read_text;
  const auto rows = states_without_wall_time(a / "states.csv");
  EXPECT_EQ(rows.size(), 4U);  // header + stages 0, 1, 2
  EXPECT_EQ(rows, states_without_wall_time(b / "states.csv"));
  const auto final_a = read_text(a / "checkpoints/stage-002.ckpt");
  EXPECT_FALSE(final_a.empty());
  EXPECT_TRUE(final_a == read_text(b / "checkpoints/stage-002.ckpt")) << "final checkpoints differ";
  for (const char* f : {"snapshots/stage-002.vtu", "snapshots/membrane-stage-002.vtu",
                        "snapshots.pvd", "membrane.pvd"}) {
    EXPECT_TRUE(read_text(a / f) == read_text(b / f)) << f << " differs";
  }
}

// A restart from `checkpoint` whose sidecar file (".wall", ".breaks") holds
// `bad`: refused before any file is written in `dir`, naming the file and the
// way on (delete it).
void expect_sidecar_refused(const fs::path& dir, const std::string& text,
                            const fs::path& checkpoint, const std::string& suffix,
                            const std::string& bad) {
  crushdem::test::write_text(checkpoint.string() + suffix, bad);
  fs::create_directories(dir);
  try {
    run(dir, text, checkpoint);
    ADD_FAILURE() << "no error for " << bad;
  } catch (const crushdem::InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(checkpoint.filename().string() + suffix), std::string::npos) << what;
    EXPECT_NE(what.find("delete the file"), std::string::npos) << what;
  }
  EXPECT_FALSE(fs::exists(dir / "out")) << bad;  // refused before any file
}

TEST(Triaxial, RestartsFromCheckpointsContinueIdentically) {
  using crushdem::test::read_text;
  const fs::path dir = fresh("restart");
  const std::string text = restart_config();
  fs::create_directories(dir / "whole");
  const auto whole = run(dir / "whole", text);
  const fs::path checkpoints = dir / "whole/out/checkpoints";
  for (const char* f : {"stage-000.ckpt", "stage-001.ckpt", "stage-002.ckpt"}) {
    ASSERT_TRUE(fs::exists(checkpoints / f)) << f;
  }
  std::vector<fs::path> within;  // checkpoints within a stage: stage-NNN-step-SSSSSSSSSSSS.ckpt
  for (const auto& entry : fs::directory_iterator(checkpoints)) {
    if (entry.path().filename().string().find("-step-") != std::string::npos &&
        entry.path().extension() == ".ckpt") {  // not their .wall files
      within.push_back(entry.path());
    }
  }
  std::sort(within.begin(), within.end());
  ASSERT_GT(within.size(), 10U);
  EXPECT_EQ(within.front().filename().string().rfind("stage-000-step-", 0), 0U);

  // A stop request (SIGTERM, as the handler records it): a checkpoint at the
  // next equilibrium check and StopRequested, no summary; --resume then ends
  // as the uninterrupted run, bit for bit.
  fs::create_directories(dir / "stopped");
  crushdem::request_stop(SIGTERM);
  try {
    run(dir / "stopped", text);
    ADD_FAILURE() << "the run did not stop";
  } catch (const crushdem::StopRequested& e) {
    EXPECT_EQ(e.signal(), SIGTERM);
    EXPECT_NE(std::string(e.what()).find("stopped by SIGTERM"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--resume"), std::string::npos) << e.what();
  }
  EXPECT_EQ(crushdem::stop_requested(), 0);
  EXPECT_FALSE(fs::exists(dir / "stopped/out/summary.json"));
  EXPECT_TRUE(fs::exists(dir / "stopped/out/checkpoints/stage-000-step-000000000500.ckpt"));
  const auto stopped = run(dir / "stopped", text, {}, true);
  EXPECT_EQ(stopped.state_hash, whole.state_hash);

  // From the end of stage 1, into another directory.
  fs::create_directories(dir / "from_stage_1");
  const auto a = run(dir / "from_stage_1", text, checkpoints / "stage-001.ckpt");
  EXPECT_EQ(a.state_hash, whole.state_hash);
  EXPECT_EQ(a.steps, whole.steps);
  expect_same_run(dir / "whole/out", dir / "from_stage_1/out");

  // From within the preparation (the first checkpoint: low friction).
  const auto early = crushdem::io::read_checkpoint(within.front());
  ASSERT_TRUE(early.cell.has_value());
  EXPECT_EQ(early.cell->membrane.nodes.size(), 20U * 11U);
  EXPECT_NE(early.attachments.at("triaxial").find("leg 0\n"), std::string::npos)
      << early.attachments.at("triaxial");
  EXPECT_NE(early.attachments.at("triaxial").find("friction_restored 0"), std::string::npos);
  fs::create_directories(dir / "from_preparation");
  const auto b = run(dir / "from_preparation", text, within.front());
  EXPECT_EQ(b.state_hash, whole.state_hash);
  expect_same_run(dir / "whole/out", dir / "from_preparation/out");

  // A restart within a leg adds the seconds of its .wall file to that leg's row
  // and to no later leg's: from within the preparation (stage 0's row, which
  // adds the preparation's time), within stage 0 and within stage 1. Each later
  // row is as long as the whole run's (until this was fixed, every later leg of
  // a resumed run counted the restored seconds again: clump B's record).
  const States whole_walls = read_states(dir / "whole/out/states.csv");
  auto last_within = [&](const std::string& prefix) {
    fs::path last;
    for (const auto& w : within) {
      if (w.filename().string().rfind(prefix, 0) == 0) {
        last = w;
      }
    }
    return last;
  };
  const std::vector<std::pair<fs::path, std::size_t>> restarts = {
      {within.front(), 0},
      {last_within("stage-000-step-"), 0},
      {last_within("stage-001-step-"), 1}};
  ASSERT_NE(
      crushdem::io::read_checkpoint(restarts[1].first).attachments.at("triaxial").find("leg 1\n"),
      std::string::npos)
      << restarts[1].first << " is not within stage 0's leg";
  for (std::size_t k = 0; k < restarts.size(); ++k) {
    const auto& [from, stage] = restarts[k];
    ASSERT_FALSE(from.empty());
    const std::string wall = read_text(from.string() + ".wall");
    crushdem::test::write_text(from.string() + ".wall",
                               "leg_wall_s 1000.5\npreparation_wall_s 7\n");
    const fs::path into = dir / ("wall_within_" + std::to_string(k));
    fs::create_directories(into);
    run(into, text, from);
    crushdem::test::write_text(from.string() + ".wall", wall);
    const States resumed = read_states(into / "out/states.csv");
    EXPECT_GE(resumed.at(stage, "wall_s"), 1000.5) << from;
    EXPECT_LT(resumed.at(stage, "wall_s"), 1000.5 + whole_walls.at(stage, "wall_s") + 60) << from;
    for (std::size_t later = stage + 1; later <= 2; ++later) {
      EXPECT_LT(resumed.at(later, "wall_s"), whole_walls.at(later, "wall_s") + 60)
          << from << ", stage " << later;
    }
  }

  // --resume after an interruption in stage 2: the newest checkpoint left is
  // the last one within stage 2; earlier rows keep their wall times.
  const std::string states = read_text(dir / "whole/out/states.csv");
  const auto rows = states_without_wall_time(dir / "whole/out/states.csv");
  const std::string final_checkpoint = read_text(checkpoints / "stage-002.ckpt");
  fs::remove(checkpoints / "stage-002.ckpt");
  // Each within-leg checkpoint has its leg's wall time so far beside it (checkpoints
  // hold none); the resumed stage's row adds it to the time after the restart.
  const fs::path newest = within.back();
  ASSERT_EQ(newest.filename().string().rfind("stage-002-step-", 0), 0U) << newest;
  for (const auto& w : within) {
    EXPECT_TRUE(fs::exists(w.string() + ".wall")) << w;
  }
  EXPECT_EQ(read_text(newest.string() + ".wall").rfind("leg_wall_s ", 0), 0U);
  const States whole_states = read_states(dir / "whole/out/states.csv");
  const double stage_2_wall = whole_states.at(2, "wall_s");
  crushdem::test::write_text(newest.string() + ".wall",
                             "leg_wall_s 1000.5\npreparation_wall_s 7\n");
  const auto c = run(dir / "whole", text, {}, true);
  EXPECT_EQ(c.state_hash, whole.state_hash);
  {
    const States resumed = read_states(dir / "whole/out/states.csv");
    EXPECT_GE(resumed.at(2, "wall_s"), 1000.5);
    EXPECT_LT(resumed.at(2, "wall_s"), 1000.5 + stage_2_wall + 60);
    EXPECT_EQ(resumed.at(1, "wall_s"),
              whole_states.at(1, "wall_s"));  // recovered rows as they were
  }
  // A .wall file that is not one: refused, naming the file, the key and the value.
  for (const char* bad : {"leg_wall_s -3\n", "leg_wall_s soon\n", "wall 5\n"}) {
    expect_sidecar_refused(dir / "bad_wall", text, newest, ".wall", bad);
  }
  EXPECT_TRUE(read_text(checkpoints / "stage-002.ckpt") == final_checkpoint);
  EXPECT_EQ(states_without_wall_time(dir / "whole/out/states.csv"), rows);
  std::istringstream in(states);
  std::string line;
  std::getline(in, line);
  for (int row = 0; row < 2; ++row) {  // stages 0 and 1: whole rows, wall_s included
    std::getline(in, line);
    EXPECT_NE(read_text(dir / "whole/out/states.csv").find(line + "\n"), std::string::npos) << line;
  }
}

TEST(Triaxial, RefusesACheckpointOfOtherPhysics) {
  const fs::path dir = fresh("other_physics");
  std::string text = restart_config();
  text.replace(text.find("stresses = [1e5, 3e5, 1e6]"), 26, "stresses = [1e5]");
  fs::create_directories(dir / "whole");
  run(dir / "whole", text);
  const fs::path checkpoint = dir / "whole/out/checkpoints/stage-000.ckpt";
  ASSERT_TRUE(fs::exists(checkpoint));
  auto changed = [&](const std::string& from, const std::string& to) {
    return replaced(text, from, to);
  };
  std::string other_friction = restart_config(0.4);
  other_friction.replace(other_friction.find("stresses = [1e5, 3e5, 1e6]"), 26, "stresses = [1e5]");
  const std::vector<std::string> others = {
      other_friction,                                                       // [contact] friction
      changed("preparation_friction = 0.1", "preparation_friction = 0.2"),  // [sample]
      changed("stresses = [1e5]", "stresses = [1e5, 2e5]"),                 // [protocol]
      changed("n_rings = 11", "n_rings = 13"),                              // [cell]
      // A hold depth given (only the default, which holds only what would have
      // leaked, is left out of the physics)
      changed("n_rings = 11", "n_rings = 11\nmembrane_hold_depth = 1e-4"),
  };
  for (std::size_t k = 0; k < others.size(); ++k) {
    const fs::path other = dir / ("other_" + std::to_string(k));
    fs::create_directories(other);
    try {
      run(other, others[k], checkpoint);
      ADD_FAILURE() << "no error for change " << k;
    } catch (const crushdem::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("other physics"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(other / "out"));
  }
  // restore_triaxial_checkpoint (crushdem bench-checkpoint's state) is the
  // restart's: the checkpoint's clock and particles, the same refusal, and
  // two restores step to the same state.
  crushdem::test::write_text(dir / "whole/config.toml", text);
  const auto config = crushdem::io::read_run_config(dir / "whole/config.toml");
  const auto stored = crushdem::io::read_checkpoint(checkpoint);
  auto restored = crushdem::experiment::restore_triaxial_checkpoint(config, checkpoint);
  EXPECT_EQ(restored.step_count(), stored.step);
  EXPECT_EQ(restored.particles().size(), stored.particles.size());
  EXPECT_EQ(crushdem::experiment::state_hash(restored.particles()),
            crushdem::experiment::state_hash(stored.particles));
  auto again = crushdem::experiment::restore_triaxial_checkpoint(config, checkpoint);
  restored.run(200);
  again.run(200);
  EXPECT_NE(crushdem::experiment::state_hash(restored.particles()),
            crushdem::experiment::state_hash(stored.particles));
  EXPECT_EQ(crushdem::experiment::state_hash(restored.particles()),
            crushdem::experiment::state_hash(again.particles()));
  crushdem::test::write_text(dir / "other_0/config.toml", others[0]);
  try {
    crushdem::experiment::restore_triaxial_checkpoint(
        crushdem::io::read_run_config(dir / "other_0/config.toml"), checkpoint);
    ADD_FAILURE() << "no error for other physics";
  } catch (const crushdem::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("other physics"), std::string::npos) << e.what();
  }

  // The same physics with other outputs and threads is accepted.
  std::string same = changed("keep_checkpoints = 0", "keep_checkpoints = 2");
  same.replace(same.find("threads = 1"), 11, "threads = 2");
  fs::create_directories(dir / "same");
  EXPECT_NO_THROW(run(dir / "same", same, checkpoint));
  EXPECT_TRUE(fs::exists(dir / "same/out/summary.json"));
}

}  // namespace

namespace {

// Crushing in the cell (issue 6): weak spheres (q0 = 0.6 MPa at 2 mm) so that
// they break in stages of 0.2 and 0.4 MPa. The loop, the crushing columns and
// PSD files, mass conservation, and a restart from the end of stage 1 that
// continues identically through the breaks.
std::string crushing_config() {
  std::string text = config("start_stress = 1e5\nend_stress = 4e5\nstages = 2\n");
  const std::string seed = "seed = 3\n";
  text.replace(text.find(seed), seed.size(), seed + "density_scaling = true\n");
  // The membrane holds a steady ~1.2 % radial offset around fragments (a known
  // servo weakness, docs/membrane.md): 2 % is the equilibrium tolerance here.
  const std::string servo = "servo_error = 0.01";
  text.replace(text.find(servo), servo.size(), "servo_error = 0.02");
  const std::string cap = "max_steps = 400000";
  text.replace(text.find(cap), cap.size(), "max_steps = 60000");
  // Stage 1 without a snapshot: its checkpoint has fewer snapshots than stages
  // (a resume refused that before).
  const std::string output = "progress_interval = 0\n";
  text.replace(text.find(output), output.size(), output + "snapshot_stages = [0]\n");
  // A push cap of 1 (not the default 0.3): the fragments separate within the
  // test's 60,000-step stages.
  return text + "[breakage]\nq0 = 0.6e6\nd_ref = 0.002\nseed = 5\npush_force_factor = 1.0\n";
}

TEST(Triaxial, TheCrushingSkinIsATwentiethOfTheSmallestMember) {
  // Spheres: d / 20. The D cycle: a twentieth of D2's members, whose radius
  // 0.75215658165 (box cells) and union volume = its 2 x 4 x 4 box's give
  // 2 r / d_e = 1.5043 / (6 x 32 / pi)^(1/3) = 0.38190.
  const fs::path dir = fresh("skin");
  crushdem::test::write_text(dir / "spheres.toml", crushing_config());
  EXPECT_DOUBLE_EQ(
      crushdem::experiment::crushing_skin(crushdem::io::read_run_config(dir / "spheres.toml")),
      0.05 * 2e-3);
  const fs::path shapes = fs::path(CRUSHDEM_SOURCE_DIR) / "examples" / "shapes";
  std::string text = crushing_config();
  text.replace(text.find("[sample]\n"), 9,
               "[sample]\nshapes = [\"" + (shapes / "D1.toml").string() + "\", \"" +
                   (shapes / "D2.toml").string() + "\", \"" + (shapes / "D3.toml").string() +
                   "\"]\nfractions = [1, 0, 0]\n");
  crushdem::test::write_text(dir / "d.toml", text);
  const double d2 = 2 * 0.75215658165 / std::cbrt(6 * 32 / 3.14159265358979);
  EXPECT_NEAR(d2, 0.38190, 1e-5);
  EXPECT_NEAR(crushdem::experiment::crushing_skin(crushdem::io::read_run_config(dir / "d.toml")) /
                  (0.05 * 2e-3 * d2),
              1, 1e-3);
}

TEST(Triaxial, CrushingStagesBreakConserveMassAndRestartIdentically) {
  const fs::path dir = fresh("crushing");
  std::string text = crushing_config();
  // Checkpoints within the stages too, all kept (a restart from within stage 2 below).
  text.insert(text.find("[breakage]"), "checkpoint_interval = 1e-3\nkeep_checkpoints = 0\n");
  fs::create_directories(dir / "whole");
  const auto whole = run(dir / "whole", text);
  const States s = read_states(dir / "whole/out/states.csv");
  ASSERT_EQ(s.rows.size(), 3U);
  EXPECT_EQ(s.at(0, "breaks"), 0.0);  // no crushing in the preparation and stage 0
  const double breaks = s.at(2, "breaks");
  EXPECT_GT(breaks, 0.0);
  EXPECT_GE(breaks, s.at(1, "breaks"));
  EXPECT_EQ(s.at(2, "particles"), 110.0 + breaks);
  EXPECT_LT(s.at(2, "d_min"), 2e-3 * 0.8);
  EXPECT_EQ(s.at(2, "d_max"), 2e-3);
  for (std::size_t row = 0; row < 3; ++row) {
    EXPECT_EQ(s.at(row, "v_solid"), s.at(0, "v_solid"));  // fragments keep the mass
    if (row < 2) {  // stage 2 may still be breaking at the 60,000-step cap
      EXPECT_EQ(s.at(row, "converged"), 1.0) << row;
      EXPECT_GT(s.at(row, "elastic_energy"), 0.0);
      EXPECT_LT(s.at(row, "kinetic_elastic_ratio"), 1e-2) << row;  // quasi-static
    }
    EXPECT_GE(s.at(row, "v_sm_star"), 0.0);
    EXPECT_LE(s.at(row, "v_sm_star"), 1.0);
    EXPECT_LT(s.at(row, "v_overlap_star"), 0.05);
  }
  EXPECT_GT(s.at(2, "overlap_energy"), 0.0);
  // e_before_breaks, the voids ratio at a stage's first check: a stage that broke
  // nothing ends at that check (the same e); loading the previous stage's grading
  // to the new stress compresses it; a stage that broke bodies ends elsewhere.
  for (std::size_t row = 0; row < 3; ++row) {
    const double before = s.at(row, "e_before_breaks");
    ASSERT_FALSE(std::isnan(before)) << row;
    if (row > 0) {
      EXPECT_LT(before, s.at(row - 1, "e")) << row;
    }
    if (s.at(row, "breaks") == (row == 0 ? 0.0 : s.at(row - 1, "breaks"))) {
      EXPECT_DOUBLE_EQ(before, s.at(row, "e")) << row;
    } else {
      EXPECT_GT(std::abs(before - s.at(row, "e")), 1e-6) << row;
    }
  }
  // The automatic skin of a crushing run, in summary.json: d / 20.
  EXPECT_NE(
      crushdem::test::read_text(dir / "whole/out/summary.json").find("\"neighbour_skin\": 0.0001"),
      std::string::npos);
  // And the adaptive skin (on by default) with the count of rebuilds.
  {
    const std::string summary = crushdem::test::read_text(dir / "whole/out/summary.json");
    EXPECT_NE(summary.find("\"adaptive_skin\": true"), std::string::npos);
    const auto at = summary.find("\"neighbour_rebuilds_this_run\": ");
    ASSERT_NE(at, std::string::npos);
    EXPECT_GT(std::stol(summary.substr(at + 31)), 10);
    // The bodies at the end, fragments counted, and at the start.
    const auto count_of = [&](const std::string& key) {
      const auto k = summary.find("\"" + key + "\": ");
      EXPECT_NE(k, std::string::npos) << key;
      return k == std::string::npos ? -1.0 : std::stod(summary.substr(k + key.size() + 4));
    };
    EXPECT_EQ(count_of("particles"), 110.0 + breaks);
    EXPECT_EQ(count_of("particles_at_start"), 110.0);
  }
  // The PSD of the last stage: every body once, 100 % finer at the top.
  std::istringstream psd(crushdem::test::read_text(dir / "whole/out/psd/stage-002.csv"));
  std::string line;
  std::getline(psd, line);
  EXPECT_EQ(line, "diameter,count,percent_finer,number_larger");
  double count = 0;
  double finer = 0;
  while (std::getline(psd, line)) {
    std::istringstream r(line);
    std::string f[4];
    for (auto& x : f) {
      std::getline(r, x, ',');
    }
    count += std::stod(f[1]);
    finer = std::stod(f[2]);
  }
  EXPECT_EQ(count, s.at(2, "particles"));
  EXPECT_NEAR(finer, 100.0, 1e-9);

  // breaks/stage-NNN.csv: one row per break, as many as states.csv counts, each at or over
  // its strength, with its lineage, contacts and place in the force network.
  // A fragment's parent is a body that broke at an earlier check, one split before.
  // A stage file of the run's FOLDER: its header checked, then each row and its fields.
  auto stage_rows = [&](const std::string& folder, int stage, const std::string& header) {
    std::istringstream in(crushdem::test::read_text(dir / "whole/out" / folder /
                                                    ("stage-00" + std::to_string(stage) + ".csv")));
    std::string row;
    std::getline(in, row);
    EXPECT_EQ(row, header) << folder;
    std::vector<std::pair<std::string, std::vector<std::string>>> rows;
    while (std::getline(in, row)) {
      std::istringstream r(row);
      std::vector<std::string> fields;
      for (std::string x; std::getline(r, x, ',');) {
        fields.push_back(x);
      }
      EXPECT_EQ(fields.size(), static_cast<std::size_t>(std::ranges::count(header, ',') + 1))
          << row;
      fields.resize(std::ranges::count(header, ',') + 1);
      rows.emplace_back(row, fields);
    }
    return rows;
  };
  double listed = 0;
  std::map<std::string, std::pair<long, int>> broken;  // id -> (step, splits)
  std::size_t with_parent = 0;
  for (int stage = 0; stage < 3; ++stage) {
    for (const auto& [row_text, f] :
         stage_rows("breaks", stage,
                    "step,id,kind,splits,d_e,q,stress_ratio,contacts,pair_contacts,max_force,"
                    "max_force_ratio,largest_neighbour,releasing,parent")) {
      const long step = std::stol(f[0]);
      const int splits = std::stoi(f[3]);
      if (splits == 0) {
        EXPECT_EQ(f[13], "-1") << row_text;
      } else {
        const auto parent = broken.find(f[13]);
        ASSERT_NE(parent, broken.end()) << "parent never broke: " << row_text;
        EXPECT_LT(parent->second.first, step) << row_text;
        EXPECT_EQ(parent->second.second + 1, splits) << row_text;
        ++with_parent;
      }
      broken[f[1]] = {step, splits};
      EXPECT_EQ(f[2], "sphere");
      const double d = std::stod(f[4]);
      EXPECT_NEAR(d, 2e-3 * std::pow(0.5, std::stod(f[3]) / 3), 1e-12)
          << row_text;  // d x 2^(-splits/3)
      EXPECT_GE(std::stod(f[6]), 1.0) << row_text;
      EXPECT_GT(std::stod(f[5]), 0.0) << row_text;
      EXPECT_GE(std::stod(f[7]), std::stod(f[8])) << row_text;
      EXPECT_GT(std::stod(f[9]), 0.0) << row_text;
      EXPECT_GT(std::stod(f[10]), 0.0) << row_text;
      ++listed;
    }
  }
  EXPECT_EQ(listed, breaks);
  EXPECT_GT(with_parent, 0U) << "some fragment should have broken again";

  // loads/stage-NNN.csv: the check's view by size class. Every body in one class; a
  // crushing stage (stage 0 does not crush) in equilibrium that ended because nothing
  // broke has nothing overstressed.
  for (int stage = 0; stage < 3; ++stage) {
    double bodies = 0;
    double overstressed = 0;
    int classes = 0;
    for (const auto& [row_text, f] :
         stage_rows("loads", stage,
                    "splits,diameter,bodies,checked,overstressed,smallest,median_contacts,"
                    "median_mean_stress,median_q,median_strength,median_ratio,p90_ratio,max_ratio,"
                    "p10_q,p90_q,p10_strength,p90_strength")) {
      EXPECT_NEAR(std::stod(f[1]), 2e-3 * std::pow(0.5, std::stod(f[0]) / 3), 1e-12) << row_text;
      bodies += std::stod(f[2]);
      overstressed += std::stod(f[4]);
      EXPECT_LE(std::stod(f[3]), std::stod(f[2])) << row_text;
      EXPECT_GT(std::stod(f[9]), 0.0) << row_text;                // strength
      EXPECT_LE(std::stod(f[10]), std::stod(f[11])) << row_text;  // median <= p90 <= max
      EXPECT_LE(std::stod(f[11]), std::stod(f[12])) << row_text;
      // The two sides' spread about their medians: p10 <= median <= p90.
      EXPECT_LE(std::stod(f[13]), std::stod(f[8])) << row_text;
      EXPECT_LE(std::stod(f[8]), std::stod(f[14])) << row_text;
      if (std::stod(f[3]) > 0) {
        EXPECT_GT(std::stod(f[15]), 0.0) << row_text;
        EXPECT_LE(std::stod(f[15]), std::stod(f[16])) << row_text;
      }
      if (stage == 0) {
        // The intact sample at the stage's stress: the mean stress of a typical grain
        // is of the order of the sample's (~1.6 MPa with the void space).
        EXPECT_GT(std::stod(f[7]), 0.5 * s.at(0, "p")) << row_text;
        EXPECT_LT(std::stod(f[7]), 4.0 * s.at(0, "p")) << row_text;
      }
      ++classes;
    }
    EXPECT_EQ(bodies, s.at(stage, "particles")) << stage;
    EXPECT_EQ(classes > 1, stage > 0 && s.at(stage, "breaks") > 0) << stage;
    if (stage > 0 && s.at(stage, "converged") == 1.0) {
      EXPECT_EQ(overstressed, 0.0) << stage;
    }
  }

  fs::create_directories(dir / "from_stage_1");
  const auto a = run(dir / "from_stage_1", text, dir / "whole/out/checkpoints/stage-001.ckpt");
  EXPECT_EQ(a.state_hash, whole.state_hash);
  EXPECT_EQ(a.steps, whole.steps);
  expect_same_run(dir / "whole/out", dir / "from_stage_1/out");
  EXPECT_EQ(crushdem::test::read_text(dir / "whole/out/breaks/stage-002.csv"),
            crushdem::test::read_text(dir / "from_stage_1/out/breaks/stage-002.csv"));
  EXPECT_EQ(crushdem::test::read_text(dir / "whole/out/loads/stage-002.csv"),
            crushdem::test::read_text(dir / "from_stage_1/out/loads/stage-002.csv"));

  // From within stage 2 (its newest checkpoint): the checkpoint's .breaks file
  // holds the stage's breaks so far, so the resumed stage lists every break of
  // the stage, as the uninterrupted run does.
  fs::path newest;
  for (const auto& entry : fs::directory_iterator(dir / "whole/out/checkpoints")) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("stage-002-step-", 0) == 0 && entry.path().extension() == ".ckpt" &&
        name > newest.filename().string()) {
      newest = entry.path();
    }
  }
  ASSERT_FALSE(newest.empty()) << "no checkpoint within stage 2";
  const std::string before = crushdem::test::read_text(newest.string() + ".breaks");
  const std::string all = crushdem::test::read_text(dir / "whole/out/breaks/stage-002.csv");
  const auto rows_of = [](const std::string& t) { return std::count(t.begin(), t.end(), '\n'); };
  EXPECT_GT(rows_of(before), 1) << "no break in stage 2 before " << newest;
  EXPECT_EQ(all.rfind(before, 0), 0U) << "the .breaks file is not the start of the stage's file";
  fs::create_directories(dir / "from_within_2");
  const auto w = run(dir / "from_within_2", text, newest);
  EXPECT_EQ(w.state_hash, whole.state_hash);
  EXPECT_EQ(crushdem::test::read_text(dir / "from_within_2/out/breaks/stage-002.csv"), all);
  // A .breaks file that is not one: refused before any file is written,
  // naming the file, the line and what is allowed.
  const std::string row = before.substr(before.find('\n') + 1);
  const std::string header = before.substr(0, before.find('\n') + 1);
  for (const std::string& bad : {std::string("step,id\n") + row, header + "1,2,3\n",
                                 header + "99999999," + row.substr(row.find(',') + 1),
                                 header + "-4," + row.substr(row.find(',') + 1)}) {
    expect_sidecar_refused(dir / "bad_breaks", text, newest, ".breaks", bad);
  }
}

TEST(Triaxial, SpatiallySortedCrushingRunRestartsIdentically) {
  // simulation.spatial_sort re-sorts the slots at every neighbour-list rebuild
  // (fragments are appended at the end of the store, so a crushing run loses
  // its locality otherwise). A checkpoint forces the same rebuild, and so the
  // same sort, in the uninterrupted run: a restart still continues bit for bit.
  const fs::path dir = fresh("crushing_sorted");
  std::string text = crushing_config();
  const std::string seed = "seed = 3\n";
  text.replace(text.find(seed), seed.size(), seed + "spatial_sort = true\n");
  fs::create_directories(dir / "whole");
  const auto whole = run(dir / "whole", text);
  const States s = read_states(dir / "whole/out/states.csv");
  ASSERT_EQ(s.rows.size(), 3U);
  const double breaks = s.at(2, "breaks");
  EXPECT_GT(breaks, 0.0);
  EXPECT_EQ(s.at(2, "particles"), 110.0 + breaks);
  EXPECT_EQ(s.at(2, "v_solid"), s.at(0, "v_solid"));  // fragments keep the mass
  fs::create_directories(dir / "from_stage_1");
  const auto a = run(dir / "from_stage_1", text, dir / "whole/out/checkpoints/stage-001.ckpt");
  EXPECT_EQ(a.state_hash, whole.state_hash);
  EXPECT_EQ(a.steps, whole.steps);
  expect_same_run(dir / "whole/out", dir / "from_stage_1/out");
}

}  // namespace

TEST(Triaxial, MembranePressureCorrectionLeavesTransientsAndRecoversFromABound) {
  using crushdem::experiment::corrected_membrane_pressure;
  const double target = 10e6;
  // A steady 3 % offset: the pressure moves against it by a fifth (0.6 %).
  EXPECT_NEAR(corrected_membrane_pressure(1.03 * target, target, target, 0.02), 0.994 * target,
              1e-6);
  EXPECT_NEAR(corrected_membrane_pressure(0.97 * target, target, target, 0.02), 1.006 * target,
              1e-6);
  // Within half the servo error: left alone.
  EXPECT_EQ(corrected_membrane_pressure(1.009 * target, target, target, 0.02), target);
  // A transient: the sample reads 30 % over the membrane's pressure and 30 % over
  // the target; the membrane's own servo has not caught up: left alone.
  EXPECT_EQ(corrected_membrane_pressure(1.3 * target, target, target, 0.02), target);
  // At most 2 % a check, and never beyond [0.8, 1.25] x target.
  EXPECT_NEAR(corrected_membrane_pressure(1.09 * target, target, target, 0.02), 0.982 * target,
              1e-6);
  EXPECT_EQ(corrected_membrane_pressure(1.05 * target, target, 0.8 * target, 0.02), 0.8 * target);
  // Latched at the lower bound (a clump B run, eighth session): the sample is in
  // balance with the membrane (7.98 MPa read at 8.0 MPa applied) but 20 % under the
  // target. The correction brings the pressure back, 2 % a check, to the target.
  double pressure = 0.8 * target;
  EXPECT_NEAR(corrected_membrane_pressure(0.798 * target, target, pressure, 0.02), 0.816 * target,
              1e-6);
  int checks = 0;
  while (checks < 100) {
    const double measured = 0.9975 * pressure;  // the membrane's small offset
    const double next = corrected_membrane_pressure(measured, target, pressure, 0.02);
    if (next == pressure) {
      break;
    }
    pressure = next;
    ++checks;
  }
  EXPECT_LT(std::abs(0.9975 * pressure / target - 1), 0.01) << checks << " checks";
  EXPECT_GT(checks, 10);
  EXPECT_LT(checks, 40);
}
