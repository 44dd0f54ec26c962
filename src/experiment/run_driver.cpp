// The run driver: config -> Simulation -> outputs (see run_driver.hpp).
//
// Output schedules are whole numbers of steps (interval / dt, rounded, at
// least 1), counted from step 0, so a restarted run writes its rows,
// snapshots and checkpoints at the same steps as the uninterrupted one. After
// each checkpoint the neighbour list is rebuilt at the next step, as it is in
// a run restarted from that checkpoint: that is what makes the two
// trajectories identical bit for bit (docs/checkpoints.md).
#include "crushdem/experiment/run_driver.hpp"
#include "crushdem/experiment/triaxial.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <sstream>

#include "crushdem/contact/broad_phase.hpp"
#include "crushdem/core/error.hpp"
#include "crushdem/engine/simulation.hpp"
#include "crushdem/experiment/diagnostics.hpp"
#include "crushdem/io/atomic_file.hpp"
#include "crushdem/io/checkpoint.hpp"
#include "crushdem/io/run_config.hpp"
#include "crushdem/io/vtu.hpp"

namespace crushdem::experiment {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Steps between outputs: interval / dt rounded (at least 1); 0 = never.
std::uint64_t steps_between(std::optional<double> interval, double default_interval, double dt,
                            bool zero_is_never) {
  const double t = interval.value_or(default_interval);
  if (t <= 0) {
    return zero_is_never ? 0 : 1;
  }
  return std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::llround(t / dt)));
}

std::string checkpoint_name(std::uint64_t step) { return fmt::format("step-{:012d}.ckpt", step); }

// Steps of the checkpoints in `dir`, ascending.
std::vector<std::pair<std::uint64_t, fs::path>> list_checkpoints(const fs::path& dir) {
  std::vector<std::pair<std::uint64_t, fs::path>> found;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    return found;
  }
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.size() != 22 || name.rfind("step-", 0) != 0 || name.substr(17) != ".ckpt") {
      continue;
    }
    const std::string digits = name.substr(5, 12);
    if (!std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      continue;
    }
    found.emplace_back(std::stoull(digits), entry.path());
  }
  std::sort(found.begin(), found.end());
  return found;
}

// Initial overlaps (pairs through the broad phase with no skin, and walls)
// deeper than the tolerance are input errors naming both lines. Returns the
// coordination of the initial state (for the first snapshot).
std::vector<std::int64_t> check_initial_overlaps(const io::ParticleInput& input,
                                                 const io::RunConfig& config) {
  const auto& p = input.particles;
  const double tol = config.particles.overlap_tolerance;
  contact::BroadPhase broad({.skin = 0, .threads = config.simulation.threads});
  broad.build({p.x.data(), p.y.data(), p.z.data(), p.radius.data(), p.size()});
  std::vector<std::int64_t> z(p.size(), 0);
  for (const auto& pair : broad.pairs()) {
    if (p.clump[pair.i] != state::ParticleStore::no_clump && p.clump[pair.i] == p.clump[pair.j]) {
      continue;  // sub-spheres of one clump overlap by design
    }
    const double d =
        std::hypot(p.x[pair.j] - p.x[pair.i], p.y[pair.j] - p.y[pair.i], p.z[pair.j] - p.z[pair.i]);
    const double overlap = p.radius[pair.i] + p.radius[pair.j] - d;
    if (overlap <= 0) {
      continue;
    }
    ++z[pair.i];
    ++z[pair.j];
    const double rel = overlap / std::min(p.radius[pair.i], p.radius[pair.j]);
    if (rel > tol) {
      throw InputError(fmt::format(
          "{}: the spheres of {} and {} overlap by {:.4g} m, {:.4g} of the smaller radius "
          "(allowed: up to particles.overlap_tolerance = {} in {})",
          input.where[pair.j], input.where[pair.i], input.where[pair.j], overlap, rel, tol,
          config.source.string()));
    }
  }
  for (const auto& wall : config.simulation.walls) {
    for (std::size_t i = 0; i < p.size(); ++i) {
      const double dist = dot(Vec3{p.x[i], p.y[i], p.z[i]} - wall.point, wall.normal);
      const double rel = (p.radius[i] - dist) / p.radius[i];
      if (rel > tol) {
        throw InputError(fmt::format(
            "{}: the sphere overlaps wall '{}' by {:.4g} m, {:.4g} of its radius (or lies "
            "behind it) (allowed: up to particles.overlap_tolerance = {} in {})",
            input.where[i], wall.name, p.radius[i] - dist, rel, tol, config.source.string()));
      }
    }
  }
  return z;
}

std::string hex(std::uint64_t v) { return fmt::format("{:016x}", v); }

// What a checkpoint must carry besides the Simulation so that the outputs of
// a restarted run are those of the uninterrupted one.
struct Recorder {
  std::string states;  // states.csv, header included
  std::vector<io::PvdEntry> snapshots;
  EscapeBox box;

  [[nodiscard]] std::map<std::string, std::string> attachments() const {
    std::string snaps;
    for (const auto& e : snapshots) {
      snaps += fmt::format("{:a} {}\n", e.time, e.file);
    }
    return {{"states.csv", states},
            {"snapshots", snaps},
            {"escape_box", fmt::format("{:a} {:a} {:a} {:a} {:a} {:a}", box.lo.x, box.lo.y,
                                       box.lo.z, box.hi.x, box.hi.y, box.hi.z)}};
  }

  void restore(const std::map<std::string, std::string>& a, const std::string& source) {
    auto get = [&](const char* name) -> const std::string& {
      const auto it = a.find(name);
      if (it == a.end()) {
        throw InputError(
            fmt::format("{}: not a checkpoint of `crushdem run` (no '{}' record)", source, name));
      }
      return it->second;
    };
    states = get("states.csv");
    std::istringstream snaps(get("snapshots"));
    std::string time;
    std::string file;
    snapshots.clear();
    while (snaps >> time >> file) {
      snapshots.push_back({std::strtod(time.c_str(), nullptr), file});
    }
    std::istringstream b(get("escape_box"));
    std::array<std::string, 6> v;
    for (auto& s : v) {
      b >> s;
    }
    auto num = [](const std::string& s) { return std::strtod(s.c_str(), nullptr); };
    box = {{num(v[0]), num(v[1]), num(v[2])}, {num(v[3]), num(v[4]), num(v[5])}};
  }
};

std::string states_header(const engine::Simulation& sim) {
  std::string h =
      "step,time,kinetic_energy,contacts,wall_contacts,max_overlap_rel,unbalanced_force_ratio";
  for (const auto& w : sim.wall_contacts().walls) {
    h += fmt::format(",{0}_fx,{0}_fy,{0}_fz", w.name);
  }
  return h + "\n";
}

std::string states_row(const engine::Simulation& sim, const StateDiagnostics& d) {
  std::string row = fmt::format("{},{:.12e},{:.12e},{},{},{:.12e},{:.12e}", sim.step_count(),
                                sim.time(), d.kinetic_energy, d.contacts, d.wall_contacts,
                                d.max_overlap_rel, d.unbalanced_force_ratio);
  for (const auto& f : d.wall_forces) {
    row += fmt::format(",{:.12e},{:.12e},{:.12e}", f.x, f.y, f.z);
  }
  return row + "\n";
}

std::string duration_text(double s) {
  if (!std::isfinite(s)) {
    return "?";
  }
  if (s < 120) {
    return fmt::format("{:.0f} s", s);
  }
  if (s < 7200) {
    return fmt::format("{:.1f} min", s / 60);
  }
  return fmt::format("{:.1f} h", s / 3600);
}

nlohmann::json diagnostics_json(const engine::Simulation& sim, const StateDiagnostics& d) {
  nlohmann::json walls = nlohmann::json::object();
  for (std::size_t w = 0; w < d.wall_forces.size(); ++w) {
    const Vec3 f = d.wall_forces[w];
    walls[sim.wall_contacts().walls[w].name] = {
        {"force", {f.x, f.y, f.z}},
        {"point",
         {sim.wall_contacts().walls[w].point.x, sim.wall_contacts().walls[w].point.y,
          sim.wall_contacts().walls[w].point.z}}};
  }
  nlohmann::json j = {{"kinetic_energy", d.kinetic_energy},
                      {"contacts", d.contacts},
                      {"wall_contacts", d.wall_contacts},
                      {"max_overlap_rel", d.max_overlap_rel},
                      {"mean_unbalanced_force", d.mean_unbalanced_force},
                      {"mean_contact_force", d.mean_contact_force},
                      {"walls", walls}};
  j["unbalanced_force_ratio"] = std::isfinite(d.unbalanced_force_ratio)
                                    ? nlohmann::json(d.unbalanced_force_ratio)
                                    : nlohmann::json(nullptr);
  return j;
}

}  // namespace

fs::path latest_checkpoint(const fs::path& run_directory) {
  const auto found = list_checkpoints(run_directory / "checkpoints");
  return found.empty() ? fs::path{} : found.back().second;
}

RunResult run(const RunOptions& options) {
  std::ostream* log = options.log;
  // ---- Input, all of it before any file is written.
  const io::RunConfig config = [&] {
    io::RunConfig c = io::read_run_config(options.config);
    // --threads: like simulation.threads, outside the physics hash (a run may be
    // resumed on another count; results then differ at rounding).
    if (options.threads) {
      if (*options.threads < 1 || *options.threads > 256) {
        throw InputError("command line", "--threads", std::to_string(*options.threads),
                         "an integer from 1 to 256");
      }
      c.simulation.threads = *options.threads;
    }
    return c;
  }();
  if (config.triaxial) {
    const TriaxialResult r = run_triaxial(options, config);
    return {r.directory, r.steps, 0.0, r.state_hash};
  }
  const std::string source = config.source.string();
  const fs::path dir = options.output.empty() ? config.output.directory : options.output;

  fs::path restart = options.restart;
  if (options.resume) {
    if (!restart.empty()) {
      throw InputError("command line", "--resume", "with --restart", "one of the two");
    }
    restart = latest_checkpoint(dir);
    if (restart.empty()) {
      throw InputError("command line", "--resume", (dir / "checkpoints").string(),
                       "a run directory holding a checkpoint (checkpoints/step-*.ckpt)");
    }
  }

  std::optional<engine::Simulation> sim;
  Recorder recorder;
  std::vector<std::int64_t> initial_coordination;
  std::uint32_t checkpoint_threads = 0;
  if (restart.empty()) {
    io::ParticleInput input = io::read_particle_file(config);
    initial_coordination = check_initial_overlaps(input, config);
    recorder.box = make_escape_box(input.particles, config.escape_factor);
    sim.emplace(config.simulation, std::move(input.particles), std::move(input.clumps), source);
  } else {
    io::Checkpoint checkpoint = io::read_checkpoint(restart);
    if (checkpoint.config_hash != config.physics_hash) {
      throw InputError(fmt::format(
          "{}: written by a run with other physics than {} (physics hash {} vs {}); a restart "
          "may change only simulation.duration/steps/threads and [output]",
          restart.string(), source, hex(checkpoint.config_hash), hex(config.physics_hash)));
    }
    recorder.restore(checkpoint.attachments, restart.string());
    checkpoint_threads = checkpoint.threads;
    state::ClumpStore clumps = checkpoint.clumps;
    clumps.shapes = io::read_shapes(config);
    sim.emplace(config.simulation, checkpoint.particles, std::move(clumps), source);
    if (std::bit_cast<std::uint64_t>(sim->timestep()) !=
        std::bit_cast<std::uint64_t>(checkpoint.timestep)) {
      throw InputError(fmt::format("{}: timestep {:.17g} s differs from this config's {:.17g} s",
                                   restart.string(), checkpoint.timestep, sim->timestep()));
    }
    io::restore_checkpoint(*sim, std::move(checkpoint), restart.string());
  }
  const double dt = sim->timestep();
  const std::uint64_t total =
      config.steps ? *config.steps
                   : std::max<std::uint64_t>(
                         1, static_cast<std::uint64_t>(std::llround(*config.duration / dt)));
  const double run_time = static_cast<double>(total) * dt;
  const std::uint64_t state_every =
      steps_between(config.output.state_interval, run_time / 100, dt, false);
  const std::uint64_t snapshot_every =
      steps_between(config.output.snapshot_interval, run_time / 20, dt, true);
  const std::uint64_t checkpoint_every =
      steps_between(config.output.checkpoint_interval, run_time / 10, dt, true);
  if (sim->step_count() > total) {
    throw InputError(config.source.string(), "simulation.duration", fmt::format("{} steps", total),
                     fmt::format("more than the checkpoint's {} steps", sim->step_count()));
  }

  // ---- The run directory.
  const bool previous = fs::exists(dir / "states.csv") || fs::exists(dir / "checkpoints");
  if (restart.empty() && previous) {
    if (!options.force) {
      throw InputError("command line", "output directory", dir.string(),
                       "a directory without a previous run (--force replaces it, --resume "
                       "continues it)");
    }
  }
  io::ensure_writable_directory(dir, "output.directory");
  if (restart.empty() && previous) {
    for (const char* name : {"states.csv", "summary.json", "snapshots.pvd"}) {
      fs::remove(dir / name);
    }
    fs::remove_all(dir / "snapshots");
    fs::remove_all(dir / "checkpoints");
  }
  fs::create_directories(dir / "snapshots");
  fs::create_directories(dir / "checkpoints");
  io::write_file_atomically(dir / "config.toml", [&](std::ostream& out) { out << config.text; });

  if (log != nullptr) {
    *log << fmt::format(
        "crushdem run {}: {} particles, {} walls, law {}, dt = {:.4g} s (critical {:.4g} s{}), "
        "{} steps to t = {:.6g} s, {} thread(s) -> {}\n",
        source, sim->particles().size(), sim->wall_contacts().walls.size(),
        config.simulation.contact.law, dt, sim->critical_timestep(),
        config.simulation.time.density_scaling ? ", density scaling" : "", total, run_time,
        config.simulation.threads, dir.string());
    if (!restart.empty()) {
      *log << fmt::format("  restarting from {} at step {}, t = {:.6g} s\n", restart.string(),
                          sim->step_count(), sim->time());
      if (checkpoint_threads != static_cast<std::uint32_t>(config.simulation.threads)) {
        *log << fmt::format(
            "  warning: the checkpoint was written with {} thread(s), this run uses {}: the "
            "continuation is valid but not bit-identical to an uninterrupted run\n",
            checkpoint_threads, config.simulation.threads);
      }
    }
    log->flush();
  }

  const Diagnostics diagnostics(*sim);
  if (restart.empty()) {
    recorder.states = states_header(*sim);
    if (snapshot_every > 0) {
      const std::string file = fmt::format("snapshots/step-{:012d}.vtu", 0);
      write_particle_vtu(dir / file, *sim, &initial_coordination);
      recorder.snapshots.push_back({0.0, file});
      io::write_pvd(dir / "snapshots.pvd", recorder.snapshots);
    }
  }
  if (!restart.empty() && !recorder.snapshots.empty()) {
    // Forget snapshots a previous attempt wrote after the checkpoint.
    io::write_pvd(dir / "snapshots.pvd", recorder.snapshots);
  }
  auto write_states = [&] {
    io::write_file_atomically(dir / "states.csv",
                              [&](std::ostream& out) { out << recorder.states; });
  };
  write_states();

  // ---- The loop.
  const std::uint64_t first_step = sim->step_count();
  fs::path last_checkpoint;
  const auto loop_start = Clock::now();
  auto last_progress = loop_start;
  auto last_states_write = loop_start;
  auto write_summary = [&](const std::string& status, const std::string& message) {
    const double wall = seconds_since(loop_start);
    const auto steps_done = sim->step_count() - first_step;
    nlohmann::json stages = nlohmann::json::object();
    for (int k = 0; k < static_cast<int>(engine::Stage::count); ++k) {
      stages[engine::stage_name(static_cast<engine::Stage>(k))] = sim->stage_times().seconds[k];
    }
    nlohmann::json j = {
        {"status", status},
        {"config", source},
        {"physics_hash", hex(config.physics_hash)},
        {"seed", config.seed},
        {"threads", config.simulation.threads},
        {"particles", sim->particles().size()},  // spheres, sub-spheres of clumps included
        {"clumps", sim->clumps().size()},
        {"steps", sim->step_count()},
        {"steps_planned", total},
        {"time", sim->time()},
        {"timestep", dt},
        {"critical_timestep", sim->critical_timestep()},
        {"density_scaling", config.simulation.time.density_scaling},
        {"neighbour_skin", sim->settings().neighbour_skin},
        {"adaptive_skin", sim->settings().adaptive_skin},
        {"neighbour_rebuilds_this_run", sim->broad_phase().builds()},
        {"steps_this_run", steps_done},
        {"wall_time_s", wall},
        {"particle_steps_per_s", wall > 0 ? static_cast<double>(sim->particles().size()) *
                                                static_cast<double>(steps_done) / wall
                                          : 0.0},
        {"stage_seconds", stages},
        {"neighbour_builds", sim->broad_phase().builds()},
        {"final", diagnostics_json(*sim, diagnostics.measure(*sim))},
        {"state_hash", hex(state_hash(sim->particles()))},
    };
    j["restarted_from"] =
        restart.empty() ? nlohmann::json(nullptr) : nlohmann::json(restart.string());
    j["last_checkpoint"] = last_checkpoint.empty()
                               ? nlohmann::json(nullptr)
                               : nlohmann::json(fs::relative(last_checkpoint, dir).string());
    if (!message.empty()) {
      j["message"] = message;
    }
    io::write_file_atomically(dir / "summary.json",
                              [&](std::ostream& out) { out << j.dump(2) << '\n'; });
  };

  try {
    while (sim->step_count() < total) {
      sim->step();
      const std::uint64_t s = sim->step_count();
      const bool final = s == total;
      const bool row = s % state_every == 0 || final;
      const bool snapshot = snapshot_every > 0 && (s % snapshot_every == 0 || final);
      const bool checkpoint = checkpoint_every > 0 && (s % checkpoint_every == 0 || final);
      if (row || snapshot || checkpoint) {
        check_state(*sim, recorder.box);
      }
      if (row) {
        recorder.states += states_row(*sim, diagnostics.measure(*sim));
      }
      if (snapshot) {
        const std::string file = fmt::format("snapshots/step-{:012d}.vtu", s);
        write_particle_vtu(dir / file, *sim);
        recorder.snapshots.push_back({sim->time(), file});
        io::write_pvd(dir / "snapshots.pvd", recorder.snapshots);
      }
      if (checkpoint) {
        write_states();
        last_states_write = Clock::now();
        io::Checkpoint c = io::capture_checkpoint(*sim, config.physics_hash);
        c.attachments = recorder.attachments();
        last_checkpoint = dir / "checkpoints" / checkpoint_name(s);
        io::write_checkpoint(last_checkpoint, c);
        sim->force_rebuild_next_step();  // as a run restarted from it will (bit for bit)
        const auto all = list_checkpoints(dir / "checkpoints");
        const int keep = config.output.keep_checkpoints;
        if (keep > 0 && all.size() > static_cast<std::size_t>(keep)) {
          for (std::size_t k = 0; k + static_cast<std::size_t>(keep) < all.size(); ++k) {
            fs::remove(all[k].second);
          }
        }
      }
      if ((s & 63) == 0 || final) {
        const auto now = Clock::now();
        if (row && std::chrono::duration<double>(now - last_states_write).count() >= 1.0) {
          write_states();
          last_states_write = now;
        }
        const double since = std::chrono::duration<double>(now - last_progress).count();
        if (log != nullptr && config.output.progress_interval > 0 &&
            (since >= config.output.progress_interval || final)) {
          last_progress = now;
          const double wall = seconds_since(loop_start);
          const double rate = static_cast<double>(s - first_step) / std::max(wall, 1e-9);
          *log << fmt::format("  t = {:.6g} s  {:5.1f}%  step {}/{}  {:.4g} steps/s  ETA {}\n",
                              sim->time(),
                              100.0 * static_cast<double>(s) / static_cast<double>(total), s, total,
                              rate, duration_text(static_cast<double>(total - s) / rate));
          log->flush();
        }
      }
    }
  } catch (const RuntimeFault& fault) {
    // Keep what is good: the rows so far, the last checkpoint, and a summary
    // that says what happened (all written whole).
    const fs::path kept = latest_checkpoint(dir);
    last_checkpoint = kept;
    const std::string message = fmt::format("{}; last good checkpoint: {}", fault.what(),
                                            kept.empty() ? std::string("none") : kept.string());
    try {
      write_states();
      write_summary("runtime_fault", fault.what());
    } catch (const std::exception&) {
      // The fault is what the user must see; a second I/O failure adds nothing.
    }
    throw RuntimeFault(message);
  }
  write_states();
  write_summary("completed", "");

  if (log != nullptr) {
    const double wall = seconds_since(loop_start);
    const auto steps_done = sim->step_count() - first_step;
    *log << fmt::format(
        "done: {} steps in {:.3g} s ({:.4g} particle-steps/s); stage profile:\n", steps_done, wall,
        wall > 0
            ? static_cast<double>(sim->particles().size()) * static_cast<double>(steps_done) / wall
            : 0.0);
    const double total_stage = sim->stage_times().total();
    for (int k = 0; k < static_cast<int>(engine::Stage::count); ++k) {
      const double t = sim->stage_times().seconds[k];
      *log << fmt::format("  {:<22} {:9.3f} s  {:5.1f}%\n",
                          engine::stage_name(static_cast<engine::Stage>(k)), t,
                          total_stage > 0 ? 100 * t / total_stage : 0.0);
    }
    *log << fmt::format("outputs in {}\n", dir.string());
    log->flush();
  }
  return {dir, sim->step_count(), sim->time(), state_hash(sim->particles())};
}

}  // namespace crushdem::experiment
