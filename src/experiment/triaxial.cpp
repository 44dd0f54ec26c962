#include "crushdem/experiment/triaxial.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <ostream>
#include <string>
#include <vector>

#include "crushdem/core/error.hpp"
#include "crushdem/engine/simulation.hpp"
#include "crushdem/experiment/diagnostics.hpp"
#include "crushdem/geometry/shape_template.hpp"
#include "crushdem/io/atomic_file.hpp"
#include "crushdem/io/vtu.hpp"
#include "crushdem/packing/random_sample.hpp"

namespace crushdem::experiment {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// The sample: random bodies in the cell's cylinder, as free spheres when every
// shape is a single sphere, else as clumps.
struct Sample {
  state::ParticleStore particles;
  state::ClumpStore clumps;
};

Sample make_sample(const io::RunConfig& config) {
  const auto& t = *config.triaxial;
  const std::string source = config.source.string();
  std::vector<geometry::ShapeTemplate> templates;
  for (const auto& path : t.shapes) {
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) {
      throw InputError(source, "sample.shapes", path.string(), "existing shape files (docs/shapes.md)");
    }
    templates.push_back(geometry::load_shape_template(path));
  }
  if (templates.empty()) {
    templates.emplace_back("sphere", std::vector<geometry::SubSphere>{{{0, 0, 0}, 0.5}});
  }
  packing::RandomSampleSettings s;
  s.region = packing::CylinderRegion{0, 0, t.radius, 0, t.height};
  s.count = t.count;
  s.d_min = t.d_min;
  s.d_max = t.d_max;
  s.shape_fractions = t.fractions;
  s.seed = config.seed;
  s.max_attempts_per_body = 100000;
  s.wall_fit = packing::WallFit::sub_spheres;
  const auto bodies = packing::random_sample(templates, s, source);
  bool spheres = true;
  for (const auto& shape : templates) {
    spheres = spheres && shape.spheres().size() == 1;
  }
  Sample out;
  const double density = config.particles.density;
  if (spheres) {
    for (const auto& b : bodies) {
      const auto world = packing::world_spheres(templates[b.shape], b);
      out.particles.add({.x = world[0].centre.x, .y = world[0].centre.y, .z = world[0].centre.z,
                         .radius = world[0].radius, .density = density});
    }
    return out;
  }
  out.clumps.shapes = templates;
  for (const auto& b : bodies) {
    state::ClumpInit init;
    init.shape = b.shape;
    init.diameter = b.diameter;
    init.density = density;
    init.position = b.position;
    init.orientation = b.orientation;  // body frame -> world, as ClumpInit
    out.clumps.add(init, out.particles);
  }
  return out;
}

engine::SimulationSettings cell_simulation(const io::RunConfig& config, double first_stress) {
  const auto& t = *config.triaxial;
  engine::SimulationSettings s = config.simulation;
  s.walls = {boundary::PlaneWall{"bottom", {0, 0, 0}, {0, 0, 1}, {}},
             boundary::PlaneWall{"top", {0, 0, t.height}, {0, 0, -1}, {}}};
  engine::CellSettings c;
  c.membrane.radius = t.radius;
  c.membrane.n_around = t.n_around;
  c.membrane.n_rings = t.n_rings;
  c.membrane.confining_pressure = first_stress;
  c.membrane.max_speed = t.membrane_max_speed;
  c.membrane.relaxation = t.membrane_relaxation;
  c.membrane.source = config.source.string() + " [cell]";
  c.bottom_wall = 0;
  c.top_wall = 1;
  c.axial_stress = first_stress;
  c.platen_max_speed = t.platen_max_speed;
  c.platen_relaxation = t.platen_relaxation;
  s.cell = c;
  return s;
}

double solid_volume(const engine::Simulation& sim) {
  const auto& p = sim.particles();
  double v = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.clump[i] == state::ParticleStore::no_clump) {
      v += 4.0 / 3.0 * std::numbers::pi * p.radius[i] * p.radius[i] * p.radius[i];
    }
  }
  for (const double cv : sim.clumps().volume) {
    v += cv;
  }
  return v;
}

std::size_t body_count(const engine::Simulation& sim) {
  std::size_t n = sim.clumps().size();
  for (const auto owner : sim.particles().clump) {
    n += owner == state::ParticleStore::no_clump ? 1 : 0;
  }
  return n;
}

double mean_diameter(const engine::Simulation& sim) {
  const auto& p = sim.particles();
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.clump[i] == state::ParticleStore::no_clump) {
      sum += 2 * p.radius[i];
      ++n;
    }
  }
  for (const double d : sim.clumps().diameter) {
    sum += d;
    ++n;
  }
  return n > 0 ? sum / static_cast<double>(n) : 0.0;
}

// One equilibrated stage's state: the stable columns of states.csv first.
struct StageState {
  int stage = 0;
  double target = 0;  // [Pa]
  double sigma_axial = 0, sigma_radial = 0, p = 0, q = 0;
  double v_total = 0, v_solid = 0, e = 0, n = 0;
  std::size_t particles = 0;
  double coordination = 0;
  double unbalanced_force_ratio = 0;
  double inertial_number = 0;
  std::uint64_t steps = 0;  // of this stage
  double wall_s = 0;        // of this stage
  double time = 0;          // [s] simulated, at the end of the stage
  double kinetic_energy = 0;
  std::size_t membrane_contacts = 0;
  bool converged = false;
};

const char* states_header =
    "stage,sigma_axial,sigma_radial,p,q,v_total,v_solid,e,n,particles,coordination,"
    "unbalanced_force_ratio,inertial_number,steps,wall_s,target_stress,time,kinetic_energy,"
    "membrane_contacts,converged\n";

std::string states_row(const StageState& s) {
  return fmt::format(
      "{},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{},{:.6f},{:.6e},{:.6e},{},{:.3f},"
      "{:.9e},{:.9e},{:.6e},{},{}\n",
      s.stage, s.sigma_axial, s.sigma_radial, s.p, s.q, s.v_total, s.v_solid, s.e, s.n, s.particles,
      s.coordination, s.unbalanced_force_ratio, s.inertial_number, s.steps, s.wall_s, s.target, s.time,
      s.kinetic_energy, s.membrane_contacts, s.converged ? 1 : 0);
}

class StageRunner {
 public:
  StageRunner(engine::Simulation& sim, const io::RunConfig& config, std::ostream* log)
      : sim_(sim), config_(config), t_(*config.triaxial), log_(log),
        diagnostics_(std::make_unique<Diagnostics>(sim)), d_mean_(mean_diameter(sim)),
        v_solid_(solid_volume(sim)), bodies_(body_count(sim)) {}

  void reset_diagnostics() { diagnostics_ = std::make_unique<Diagnostics>(sim_); }

  // Runs at `target` [Pa] until equilibrium (docs/triaxial.md) or max_steps.
  StageState run(int stage, double target, const std::string& label) {
    sim_.set_cell_targets(target, target);
    const auto start = Clock::now();
    auto last_progress = start;
    const double dt = sim_.timestep();
    std::uint64_t steps = 0;
    double volume = sim_.cell_state().volume;
    StageState s;
    s.stage = stage;
    s.target = target;
    const double rho = config_.particles.density;
    while (true) {
      sim_.run(t_.check_interval);
      steps += t_.check_interval;
      check_state(sim_, box_);
      const auto& c = sim_.cell_state();
      const double rate = std::abs(std::log(c.volume / volume)) / (static_cast<double>(t_.check_interval) * dt);
      volume = c.volume;
      const double p = (c.axial_stress + 2 * c.radial_stress) / 3;
      s.inertial_number = p > 0 ? rate * d_mean_ * std::sqrt(rho / p) : HUGE_VAL;
      const double err_a = std::abs(c.axial_stress / target - 1);
      const double err_r = std::abs(c.radial_stress / target - 1);
      const bool servo_ok = err_a < t_.servo_error && err_r < t_.servo_error;
      bool done = false;
      if (servo_ok && s.inertial_number < t_.inertial_number) {
        const auto d = diagnostics_->measure(sim_);
        s.unbalanced_force_ratio = d.unbalanced_force_ratio;
        done = d.unbalanced_force_ratio < t_.unbalanced_force_ratio;
      }
      s.converged = done;
      if (done || steps >= t_.max_steps) {
        break;
      }
      if (log_ != nullptr && seconds_since(last_progress) > config_.output.progress_interval &&
          config_.output.progress_interval > 0) {
        last_progress = Clock::now();
        *log_ << fmt::format("  {} target {:.4g} MPa: axial {:.4g} radial {:.4g} MPa, V_T {:.5g} cm^3, "
                             "I {:.2g}, {} steps, {:.3g} steps/s\n",
                             label, target * 1e-6, c.axial_stress * 1e-6, c.radial_stress * 1e-6,
                             c.volume * 1e6, s.inertial_number, steps,
                             static_cast<double>(steps) / seconds_since(start));
        log_->flush();
      }
    }
    if (!s.converged) {
      const auto d = diagnostics_->measure(sim_);
      s.unbalanced_force_ratio = d.unbalanced_force_ratio;
    }
    const auto& c = sim_.cell_state();
    s.sigma_axial = c.axial_stress;
    s.sigma_radial = c.radial_stress;
    s.p = (c.axial_stress + 2 * c.radial_stress) / 3;
    s.q = c.axial_stress - c.radial_stress;
    s.v_total = c.volume;
    s.v_solid = v_solid_;
    s.e = (c.volume - v_solid_) / v_solid_;
    s.n = (c.volume - v_solid_) / c.volume;
    s.particles = bodies_;
    s.coordination = 2.0 * static_cast<double>(sim_.contact_count()) / static_cast<double>(bodies_);
    s.steps = steps;
    s.wall_s = seconds_since(start);
    s.time = sim_.time();
    s.kinetic_energy = sim_.kinetic_energy();
    s.membrane_contacts = c.membrane_contacts;
    if (log_ != nullptr) {
      *log_ << fmt::format("{} {:.4g} MPa: e = {:.4f}, axial {:.4g} radial {:.4g} MPa, Z = {:.2f}, "
                           "unbalanced {:.2g}, I {:.2g}, {} steps in {:.1f} s{}\n",
                           label, target * 1e-6, s.e, s.sigma_axial * 1e-6, s.sigma_radial * 1e-6,
                           s.coordination, s.unbalanced_force_ratio, s.inertial_number, steps, s.wall_s,
                           s.converged ? "" : "  (max_steps reached: NOT in equilibrium)");
      log_->flush();
    }
    return s;
  }

  EscapeBox box_;

 private:
  engine::Simulation& sim_;
  const io::RunConfig& config_;
  const io::TriaxialSettings& t_;
  std::ostream* log_;
  std::unique_ptr<Diagnostics> diagnostics_;
  double d_mean_;
  double v_solid_;
  std::size_t bodies_;
};

void write_membrane_vtu(const fs::path& path, const boundary::Membrane& m) {
  const auto nodes = m.nodes();
  std::vector<double> x(nodes.size()), y(nodes.size()), z(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    x[i] = nodes[i].x;
    y[i] = nodes[i].y;
    z[i] = nodes[i].z;
  }
  std::vector<io::VtuTriangle> triangles(m.triangles().begin(), m.triangles().end());
  io::VtuArray ring{"ring", 1, {}, std::vector<std::int64_t>(nodes.size())};
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    ring.int64[i] = m.ring_of(i);
  }
  io::write_triangle_vtu(path, x, y, z, triangles, {ring}, {});
}

}  // namespace

TriaxialResult run_triaxial(const RunOptions& options, const io::RunConfig& config) {
  std::ostream* log = options.log;
  const auto& t = *config.triaxial;
  const std::string source = config.source.string();
  if (!options.restart.empty() || options.resume) {
    throw InputError("command line", options.resume ? "--resume" : "--restart", "with a [cell] config",
                     "a fresh run: triaxial runs do not restart from checkpoints yet (docs/triaxial.md)");
  }
  const fs::path dir = options.output.empty() ? config.output.directory : options.output;
  // ---- Input, all of it before any file is written.
  Sample sample = make_sample(config);
  engine::SimulationSettings settings = cell_simulation(config, t.stresses.front());
  const double friction = settings.contact.friction;
  auto preparation_law = settings.contact;
  preparation_law.friction = t.preparation_friction;
  settings.contact = preparation_law;
  engine::Simulation sim(settings, std::move(sample.particles), std::move(sample.clumps), source);

  const bool previous = fs::exists(dir / "states.csv");
  if (previous && !options.force) {
    throw InputError("command line", "output directory", dir.string(),
                     "a directory without a previous run (--force replaces it)");
  }
  io::ensure_writable_directory(dir, "output.directory");
  for (const char* name : {"states.csv", "summary.json", "snapshots.pvd", "membrane.pvd"}) {
    fs::remove(dir / name);
  }
  fs::remove_all(dir / "snapshots");
  fs::create_directories(dir / "snapshots");
  io::write_file_atomically(dir / "config.toml", [&](std::ostream& out) { out << config.text; });

  const auto run_start = Clock::now();
  const std::size_t bodies = body_count(sim);
  const double v_solid = solid_volume(sim);
  const double cylinder = std::numbers::pi * t.radius * t.radius * t.height;
  if (log != nullptr) {
    *log << fmt::format("triaxial cell: {} {} (d_e {:.4g} to {:.4g} mm) in a cylinder R = {:.4g} mm, "
                        "H = {:.4g} mm: solid fraction {:.3f} as placed; dt = {:.4g} s; {} stages "
                        "{:.4g} to {:.4g} MPa\n",
                        bodies, sim.clumps().empty() ? "spheres" : "clumps", t.d_min * 1e3,
                        t.d_max * 1e3, t.radius * 1e3, t.height * 1e3, v_solid / cylinder,
                        sim.timestep(), t.stresses.size(), t.stresses.front() * 1e-6,
                        t.stresses.back() * 1e-6);
  }
  StageRunner runner(sim, config, log);
  {
    EscapeBox box;
    const double margin = 2 * std::max(t.radius, t.height);
    box.lo = {-margin, -margin, -margin};
    box.hi = {margin, margin, margin + t.height};
    runner.box_ = box;
  }

  std::vector<io::PvdEntry> particle_series;
  std::vector<io::PvdEntry> membrane_series;
  std::string states = states_header;
  auto record = [&](const StageState& s) {
    states += states_row(s);
    io::write_file_atomically(dir / "states.csv", [&](std::ostream& out) { out << states; });
    const std::string stem = fmt::format("stage-{:03d}", s.stage);
    write_particle_vtu(dir / "snapshots" / (stem + ".vtu"), sim);
    write_membrane_vtu(dir / "snapshots" / ("membrane-" + stem + ".vtu"), *sim.membrane());
    particle_series.push_back({static_cast<double>(s.stage), "snapshots/" + stem + ".vtu"});
    membrane_series.push_back({static_cast<double>(s.stage), "snapshots/membrane-" + stem + ".vtu"});
    io::write_pvd(dir / "snapshots.pvd", particle_series);
    io::write_pvd(dir / "membrane.pvd", membrane_series);
  };

  // ---- Sample preparation: compaction with low friction, then friction restored.
  const StageState compacted = runner.run(0, t.stresses.front(), "preparation (low friction)");
  auto law = sim.settings().contact;
  law.friction = friction;
  sim.set_contact_law(law, source);
  runner.reset_diagnostics();
  std::vector<StageState> stage_states;
  stage_states.push_back(runner.run(0, t.stresses.front(), "stage 0"));
  stage_states.back().steps += compacted.steps;
  stage_states.back().wall_s += compacted.wall_s;
  record(stage_states.back());
  // ---- Isotropic stages.
  for (std::size_t k = 1; k < t.stresses.size(); ++k) {
    stage_states.push_back(
        runner.run(static_cast<int>(k), t.stresses[k], fmt::format("stage {}", k)));
    record(stage_states.back());
  }

  const double wall = seconds_since(run_start);
  nlohmann::json stages = nlohmann::json::array();
  for (const auto& s : stage_states) {
    stages.push_back({{"stage", s.stage}, {"target_stress", s.target}, {"e", s.e}, {"p", s.p},
                      {"q", s.q}, {"steps", s.steps}, {"wall_s", s.wall_s}, {"converged", s.converged}});
  }
  std::uint64_t steps = sim.step_count();
  const nlohmann::json summary = {
      {"status", "completed"},
      {"experiment", "isotropic compression in a triaxial cell"},
      {"config", source},
      {"physics_hash", fmt::format("{:016x}", config.physics_hash)},
      {"seed", config.seed},
      {"threads", config.simulation.threads},
      {"particles", bodies},
      {"spheres", sim.particles().size()},
      {"clumps", sim.clumps().size()},
      {"timestep", sim.timestep()},
      {"critical_timestep", sim.critical_timestep()},
      {"steps", steps},
      {"time", sim.time()},
      {"wall_s", wall},
      {"particle_steps_per_s", static_cast<double>(sim.particles().size()) * static_cast<double>(steps) / wall},
      {"solid_fraction_placed", v_solid / cylinder},
      {"initial_voids_ratio", stage_states.front().e},
      {"final_voids_ratio", stage_states.back().e},
      {"preparation", {{"friction", t.preparation_friction}, {"steps", compacted.steps},
                       {"voids_ratio", compacted.e}}},
      {"stages", stages},
      {"state_hash", fmt::format("{:016x}", state_hash(sim.particles()))},
  };
  io::write_file_atomically(dir / "summary.json", [&](std::ostream& out) { out << summary.dump(2) << "\n"; });
  if (log != nullptr) {
    *log << fmt::format("done: {} stages, e {:.4f} -> {:.4f}, {} steps in {:.1f} s ({:.3g} particle-steps/s); "
                        "outputs in {}\n",
                        stage_states.size(), stage_states.front().e, stage_states.back().e, steps, wall,
                        static_cast<double>(sim.particles().size()) * static_cast<double>(steps) / wall,
                        dir.string());
    for (int k = 0; k < static_cast<int>(engine::Stage::count); ++k) {
      *log << fmt::format("  {:<24} {:9.3f} s\n", engine::stage_name(static_cast<engine::Stage>(k)),
                          sim.stage_times().seconds[k]);
    }
  }
  return {dir, stage_states.size(), stage_states.front().e, stage_states.back().e, steps,
          state_hash(sim.particles())};
}

}  // namespace crushdem::experiment
