#include "crushdem/experiment/triaxial.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <ostream>
#include <sstream>
#include <string>
#include <string_view>
#include <tuple>
#include <utility>
#include <vector>

#include "crushdem/core/error.hpp"
#include "crushdem/core/stop_request.hpp"
#include "crushdem/engine/simulation.hpp"
#include "crushdem/experiment/crushing.hpp"
#include "crushdem/experiment/diagnostics.hpp"
#include "crushdem/geometry/shape_template.hpp"
#include "crushdem/io/atomic_file.hpp"
#include "crushdem/io/checkpoint.hpp"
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

// The shape templates of [sample] (a single sphere when none is named).
std::vector<geometry::ShapeTemplate> load_templates(const io::RunConfig& config) {
  std::vector<geometry::ShapeTemplate> templates;
  for (const auto& path : config.triaxial->shapes) {
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) {
      throw InputError(config.source.string(), "sample.shapes", path.string(),
                       "existing shape files (docs/shapes.md)");
    }
    templates.push_back(geometry::load_shape_template(path));
  }
  if (templates.empty()) {
    templates.emplace_back("sphere", std::vector<geometry::SubSphere>{{{0, 0, 0}, 0.5}});
  }
  return templates;
}

// Every shape a single sphere: the sample is free spheres (no ClumpStore shapes).
bool all_spheres(const std::vector<geometry::ShapeTemplate>& templates) {
  bool spheres = true;
  for (const auto& shape : templates) {
    spheres = spheres && shape.spheres().size() == 1;
  }
  return spheres;
}

Sample make_sample(const io::RunConfig& config,
                   const std::vector<geometry::ShapeTemplate>& templates) {
  const auto& t = *config.triaxial;
  const std::string source = config.source.string();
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
  Sample out;
  const double density = config.particles.density;
  if (all_spheres(templates)) {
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
  c.membrane.hold_depth = membrane_hold_depth(config);
  c.membrane.source = config.source.string() + " [cell]";
  c.bottom_wall = 0;
  c.top_wall = 1;
  c.axial_stress = first_stress;
  c.platen_max_speed = t.platen_max_speed;
  c.platen_relaxation = t.platen_relaxation;
  s.cell = c;
  if (config.breakage && s.neighbour_skin == 0) {
    // The engine's default skin is a quarter of the smallest particle it is
    // given; a restart of a crushing run is given fragments, so the skin is
    // fixed from the config's sample instead (the same for both). A twentieth
    // of it, not a quarter: fragments down to a thirtieth of it soon make most
    // of the bodies, and each lists every body within the skin (a quarter of
    // the sample's size listed 12 pairs per body at 20,000 bodies, a twentieth
    // 4.3; the run is 30 % faster in spite of more frequent rebuilds:
    // docs/benchmarks.md, "Membrane facet lists by distance, and the crushing skin").
    // For clumps, a twentieth of the smallest member's diameter instead: a
    // member's candidates are the members within the skin, and members are
    // spaced by their own size (D2: 32 members 0.38 d_e across; a skin of
    // d_e / 20 listed 34 candidates per contact in the clump D case at 40 MPa,
    // and the run stepped 1.4-2x slower: docs/benchmarks.md, "The skin of clump
    // runs").
    s.neighbour_skin = crushing_skin(config);
  }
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

// A crushing check that broke bodies, as the log says it, in a compression or
// a shear stage alike: "N of M checked bodies broke (K at or over their
// strength, largest q / strength R[; E embedded, not checked])".
std::string check_summary(const CrushCheck& check) {
  return fmt::format(
      "{} of {} checked bodies broke ({} at or over their strength, largest q / strength {:.3g}{})",
      check.breaks, check.checked, check.overstressed, check.max_stress_ratio,
      check.embedded > 0 ? fmt::format("; {} embedded, not checked", check.embedded)
                         : std::string());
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

enum class Phase { isotropic, path, shear };

const char* phase_name(Phase p) {
  return p == Phase::isotropic ? "isotropic" : p == Phase::path ? "path" : "shear";
}

// The legs of a run: leg 0 the preparation, then one per stage: the isotropic
// stages, the path targets, the shear increments.
struct Protocol {
  std::size_t isotropic = 0, path = 0, shear = 0;
  std::uint64_t shear_leg_steps = 0;  // steps of each shear increment
  [[nodiscard]] std::size_t legs() const { return 1 + isotropic + path + shear; }
  [[nodiscard]] Phase phase_of(std::size_t stage) const {
    return stage < isotropic ? Phase::isotropic : stage < isotropic + path ? Phase::path : Phase::shear;
  }
};

Protocol protocol_of(const io::TriaxialSettings& t, double dt) {
  Protocol p;
  p.isotropic = t.stresses.size();
  p.path = t.path_targets.size();
  if (t.shear) {
    p.shear = static_cast<std::size_t>(
        std::max<long long>(1, std::llround(t.shear->axial_strain / t.shear->record_interval)));
    p.shear_leg_steps = static_cast<std::uint64_t>(
        std::max<long long>(1, std::llround(t.shear->record_interval / (t.shear->strain_rate * dt))));
  }
  return p;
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
  // Crushing (zero without [breakage]): cumulative breaks, packing measures.
  std::size_t breaks = 0;
  double d_min = 0, d_max = 0;  // [m]
  double v_sm_star = 0, v_z5_star = 0;
  double fractal_d = 0, fractal_r2 = 0, fractal_decades = 0;
  double overlap_energy = 0;  // [J] cumulative elastic energy of the fragments' birth overlaps
  double v_overlap_star = 0;  // lens volume of fragment pairs still overlapping / V_S
  double elastic_energy = 0;  // [J] in the contacts' normal springs
  // The voids ratio at the stage's first equilibrium check, before any of its
  // breaks: what loading the stage's grading alone did to e (e_before_breaks
  // - e is what its breaks did). e with no check (no [breakage]); NaN when
  // the stage never reached a check, or under check = "interval", whose
  // breaks come during the loading.
  double e_before_breaks = std::numeric_limits<double>::quiet_NaN();
  // The loading path (docs/shear.md): the phase, the target q of a path stage
  // [Pa], the height between the platens [m] and the strains from stage 0
  // (1 - H / H_0, 1 - V_T / V_T0; compression positive).
  Phase phase = Phase::isotropic;
  double target_q = 0;
  double height = 0;
  double axial_strain = 0, volumetric_strain = 0;
};

const char* states_header =
    "stage,sigma_axial,sigma_radial,p,q,v_total,v_solid,e,n,particles,coordination,"
    "unbalanced_force_ratio,inertial_number,steps,wall_s,target_stress,time,kinetic_energy,"
    "membrane_contacts,converged,breaks,d_min,v_sm_star,v_z5_star,fractal_d,fractal_r2,"
    "fractal_decades,d_max,overlap_energy,v_overlap_star,elastic_energy,kinetic_elastic_ratio,"
    "phase,axial_strain,volumetric_strain,target_q,e_before_breaks\n";

std::string states_row(const StageState& s) {
  return fmt::format(
      "{},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{},{:.6f},{:.6e},{:.6e},{},"
      "{:.3f},{:.9e},{:.9e},{:.6e},{},{},{},{:.9e},{:.9e},{:.9e},{:.6f},{:.6f},{:.6f},{:.9e},"
      "{:.6e},{:.6e},{:.6e},{:.6e},{},{:.9e},{:.9e},{:.9e},{:.9e}\n",
      s.stage, s.sigma_axial, s.sigma_radial, s.p, s.q, s.v_total, s.v_solid, s.e, s.n, s.particles,
      s.coordination, s.unbalanced_force_ratio, s.inertial_number, s.steps, s.wall_s, s.target,
      s.time, s.kinetic_energy, s.membrane_contacts, s.converged ? 1 : 0, s.breaks, s.d_min,
      s.v_sm_star, s.v_z5_star, s.fractal_d, s.fractal_r2, s.fractal_decades, s.d_max,
      s.overlap_energy, s.v_overlap_star, s.elastic_energy,
      s.elastic_energy > 0 ? s.kinetic_energy / s.elastic_energy : 0.0, phase_name(s.phase),
      s.axial_strain, s.volumetric_strain, s.target_q, s.e_before_breaks);
}

// Where a stage (or the preparation) stands between two equilibrium checks:
// all a run restarted there needs besides the Simulation.
struct StageProgress {
  std::uint64_t steps = 0;  // of the stage so far (whole check intervals)
  double volume = 0;        // [m^3] V_T at the last check (0: none yet): the inertial number's
                            //       reference; the previous stage's last one at a stage start
  // Wall-clock time, which checkpoints do not hold (they stay byte for byte the
  // uninterrupted run's): the leg's seconds before this process took it up (a
  // restart within the leg reads them from the checkpoint's .wall file), and at
  // the last check, that plus this process's part.
  double wall_before = 0;  // [s]
  double wall_s = 0;       // [s]
  // e at the leg's first equilibrium check (NaN: none yet): StageState::e_before_breaks.
  double e_before_breaks = std::numeric_limits<double>::quiet_NaN();
};

class StageRunner {
 public:
  // d_mean [m], v_solid [m^3]: the sample's (fixed for the run; a restart
  // takes them from the checkpoint, not re-summed in a possibly other slot order).
  StageRunner(engine::Simulation& sim, const io::RunConfig& config, std::ostream* log,
              double d_mean, double v_solid)
      : sim_(sim),
        config_(config),
        t_(*config.triaxial),
        log_(log),
        diagnostics_(std::make_unique<Diagnostics>(sim)),
        d_mean_(d_mean),
        v_solid_(v_solid),
        bodies_(body_count(sim)) {
    if (config.breakage) {
      sim_.set_push_steps(config.breakage->policy.push_steps);  // fresh or restarted alike
    }
  }

  void reset_diagnostics() { diagnostics_ = std::make_unique<Diagnostics>(sim_); }
  // Crushing on (from stage 1: the preparation and stage 0 do not break),
  // adding the birth-overlap energy of every break to *overlap_energy [J].
  void enable_crushing(double* overlap_energy) { overlap_energy_ = overlap_energy; }

  // Runs at the targets [Pa] until equilibrium (docs/triaxial.md) or
  // max_steps, from `progress` (a fresh stage: steps 0), which it keeps up to
  // date; `at_check` is called after every check that does not end the stage.
  // `previous_radial` [Pa]: the radial target of the leg before (0: none).
  StageState run(int stage, double target_axial, double target_radial, double previous_radial,
                 const std::string& label, StageProgress& progress,
                 const std::function<void(const StageProgress&)>& at_check) {
    sim_.set_platen_speed(std::nullopt);
    boundary::Membrane& membrane = *sim_.membrane();
    membrane.set_feed_forward(0);
    // The membrane's pressure: the target, times the correction learnt so far
    // (correct_membrane) carried over from the leg before; resumed within a
    // stage, the corrected pressure the checkpoint holds.
    double pressure = target_radial;
    if (progress.steps > 0) {
      pressure = membrane.confining_pressure();
    } else if (previous_radial > 0) {
      pressure = target_radial * membrane.confining_pressure() / previous_radial;
    }
    sim_.set_cell_targets(target_axial,
                          std::clamp(pressure, 0.8 * target_radial, 1.25 * target_radial));
    const auto start = Clock::now();
    auto last_progress = start;
    const double dt = sim_.timestep();
    std::uint64_t& steps = progress.steps;
    const std::uint64_t steps_before = steps;  // a restart's, for the rate of this process's part
    double& volume = progress.volume;
    StageState s;
    s.stage = stage;
    s.target = (target_axial + 2 * target_radial) / 3;
    s.target_q = target_axial - target_radial;
    const double target = s.target;
    const double rho = config_.particles.density;
    while (true) {
      const std::size_t breaks = advance(t_.check_interval);
      steps += t_.check_interval;
      check_state(sim_, box_);
      const auto& c = sim_.cell_state();
      if (previous_radial > 0) {  // not in the preparation: its membrane closes on a loose sample
        correct_membrane(target_radial);
      }
      const double rate = std::abs(std::log(c.volume / volume)) / (static_cast<double>(t_.check_interval) * dt);
      volume = c.volume;
      const double p = (c.axial_stress + 2 * c.radial_stress) / 3;
      s.inertial_number = p > 0 ? rate * d_mean_ * std::sqrt(rho / p) : HUGE_VAL;
      const double err_a = std::abs(c.axial_stress / target_axial - 1);
      const double err_r = std::abs(c.radial_stress / target_radial - 1);
      const bool servo_ok = err_a < t_.servo_error && err_r < t_.servo_error;
      // Equilibrium also needs the crushing to have stopped: no break in the
      // interval, and no fragment overlap still under a forced release (those
      // still push; overlaps only being followed apart push nothing).
      bool done = false;
      const bool crushing_ok = breaks == 0 && !forced_releases(sim_);
      if (servo_ok && kinetic_settled(p, c.volume) && crushing_ok && s.inertial_number < t_.inertial_number) {
        const auto d = diagnostics_->measure(sim_);
        s.unbalanced_force_ratio = d.unbalanced_force_ratio;
        done = d.unbalanced_force_ratio < t_.unbalanced_force_ratio;
        if (done && crushing_at_equilibrium()) {
          // The quasi-static protocol (McDowell & de Bono): bodies are checked
          // only in equilibrium; if any broke, the stage goes on to the next
          // equilibrium and is checked again.
          note_first_check(progress);
          const CrushCheck check = crush();
          done = check.breaks == 0;
          if (log_ != nullptr && check.breaks > 0) {
            *log_ << fmt::format(
                "  {} in equilibrium after {} steps: {}; {} particles, on to the next "
                "equilibrium\n",
                label, steps, check_summary(check), body_count(sim_));
            log_->flush();
          }
        }
      }
      s.converged = done;
      if (done || steps >= t_.max_steps) {
        break;
      }
      if (at_check) {
        progress.wall_s = progress.wall_before + seconds_since(start);
        at_check(progress);
      }
      if (log_ != nullptr && seconds_since(last_progress) > config_.output.progress_interval &&
          config_.output.progress_interval > 0) {
        last_progress = Clock::now();
        *log_ << fmt::format(
            "  {} target p {:.4g} MPa: axial {:.4g} radial {:.4g} MPa, V_T {:.5g} cm^3, "
            "I {:.2g}, {} steps, {:.3g} steps/s{}\n",
            label, target * 1e-6, c.axial_stress * 1e-6, c.radial_stress * 1e-6, c.volume * 1e6,
            s.inertial_number, steps,
            static_cast<double>(steps - steps_before) / seconds_since(start),
            overlap_energy_ != nullptr ? fmt::format(", {} particles ({} breaks so far)",
                                                     body_count(sim_), body_count(sim_) - t_.count)
                                       : std::string());
        log_->flush();
      }
    }
    if (!s.converged) {
      const auto d = diagnostics_->measure(sim_);
      s.unbalanced_force_ratio = d.unbalanced_force_ratio;
    }
    finish(s, start, progress);
    if (log_ != nullptr) {
      *log_ << fmt::format("{} p {:.4g} MPa: e = {:.4f}, axial {:.4g} radial {:.4g} MPa, Z = {:.2f}, "
                           "unbalanced {:.2g}, I {:.2g}, {} steps in {:.1f} s{}\n",
                           label, target * 1e-6, s.e, s.sigma_axial * 1e-6, s.sigma_radial * 1e-6,
                           s.coordination, s.unbalanced_force_ratio, s.inertial_number, steps, s.wall_s,
                           s.converged ? "" : "  (max_steps reached: NOT in equilibrium)");
      log_->flush();
    }
    return s;
  }

  // One increment of drained shear (docs/shear.md): the platens move towards
  // each other at `speed` [m/s] for `strain_steps` steps with the membrane
  // holding `radial` [Pa]; with crushing checked in equilibrium the platens
  // then stop and the sample is held (breaking, re-equilibrating) until no
  // body breaks. Resumable from `progress` like run().
  // The membrane keeps the corrected pressure it has (the radial target is
  // the last isotropic stage's).
  StageState shear(int stage, double radial, double speed, double rate, std::uint64_t strain_steps,
                   const std::string& label, StageProgress& progress,
                   const std::function<void(const StageProgress&)>& at_check) {
    boundary::Membrane& membrane = *sim_.membrane();
    // The axial target is not used under strain control.
    sim_.set_cell_targets(radial, membrane.confining_pressure());
    membrane.set_feed_forward(t_.shear->membrane_feed_forward);
    const auto start = Clock::now();
    auto last_progress = start;
    std::uint64_t& steps = progress.steps;
    StageState s;
    s.stage = stage;
    s.target = radial;
    const double rho = config_.particles.density;
    bool held = false;
    while (true) {
      const bool straining = steps < strain_steps;
      sim_.set_platen_speed(straining ? speed : 0.0);
      const std::uint64_t chunk =
          straining ? std::min<std::uint64_t>(t_.check_interval, strain_steps - steps) : t_.check_interval;
      const std::size_t breaks = advance(chunk);
      steps += chunk;
      check_state(sim_, box_);
      const auto& c = sim_.cell_state();
      progress.volume = c.volume;
      const double p = (c.axial_stress + 2 * c.radial_stress) / 3;
      s.inertial_number = p > 0 ? rate * d_mean_ * std::sqrt(rho / p) : HUGE_VAL;
      correct_membrane(radial);
      bool done = false;
      if (steps >= strain_steps) {
        if (!crushing_at_equilibrium()) {
          done = true;
        } else {
          // Held: equilibrium of the radial servo and the forces, then a check.
          held = true;
          const bool servo_ok = std::abs(c.radial_stress / radial - 1) < t_.servo_error;
          if (servo_ok && kinetic_settled(p, c.volume) && breaks == 0 && !forced_releases(sim_)) {
            const auto d = diagnostics_->measure(sim_);
            s.unbalanced_force_ratio = d.unbalanced_force_ratio;
            if (d.unbalanced_force_ratio < t_.unbalanced_force_ratio) {
              note_first_check(progress);
              const CrushCheck check = crush();
              done = check.breaks == 0;
              s.converged = done;
              if (log_ != nullptr && check.breaks > 0) {
                *log_ << fmt::format("  {} held in equilibrium: {}; {} particles\n", label,
                                     check_summary(check), body_count(sim_));
              }
            }
          }
          if (!done && steps >= strain_steps + t_.max_steps) {
            done = true;  // recorded, flagged not converged
          }
        }
      }
      if (done) {
        break;
      }
      if (at_check) {
        progress.wall_s = progress.wall_before + seconds_since(start);
        at_check(progress);
      }
      if (log_ != nullptr && seconds_since(last_progress) > config_.output.progress_interval &&
          config_.output.progress_interval > 0) {
        last_progress = Clock::now();
        *log_ << fmt::format("  {}: axial {:.4g} radial {:.4g} MPa, height {:.5g} mm, {} steps{}\n",
                             label, c.axial_stress * 1e-6, c.radial_stress * 1e-6, c.height * 1e3,
                             steps, held ? " (held for crushing)" : "");
        log_->flush();
      }
    }
    sim_.set_platen_speed(0.0);  // between increments (the next one sets its speed)
    {
      const auto d = diagnostics_->measure(sim_);
      s.unbalanced_force_ratio = d.unbalanced_force_ratio;
    }
    finish(s, start, progress);
    s.phase = Phase::shear;
    return s;
  }

  // One breakage check (experiment::check_crushing), adding the birth-overlap
  // energy of its breaks to the run's total.
  CrushCheck crush() {
    const CrushCheck check = check_crushing(sim_, *config_.breakage);
    *overlap_energy_ += check.report.overlap_energy;
    for (const auto& r : check.records) {
      break_log_.push_back({sim_.step_count(), r});
    }
    return check;
  }

  // The kinetic-energy part of equilibrium: below kinetic_energy_ratio x p V_T,
  // rattlers left out (experiment::rattler_kinetic_energy).
  [[nodiscard]] bool kinetic_settled(double p, double volume) const {
    return sim_.kinetic_energy() - rattler_kinetic_energy(sim_) <
           t_.kinetic_energy_ratio * std::max(p, 0.0) * volume;
  }

  // The sample's radial stress (radial forces over the equivalent cylinder,
  // Simulation::cell_state) differs from the pressure the membrane balances
  // on its facets (a wrinkled mesh around fragments: ~1-2 %; a barrelling
  // sample under shear: up to 7 %): a slow integral correction of the
  // pressure the membrane servoes to, at every check: a fifth of the relative
  // error, at most 2 % per check (a transient jam must not wind it up), within
  // 0.8-1.25 x the target, and only for an error between half the
  // equilibrium's servo_error (a sample the plain servo holds is left as it
  // was) and 10 % (larger: a transient, a stage start, for the plain servo).
  // Not in the preparation. The pressure is the membrane's state (checkpoints).
  void correct_membrane(double radial_target) {
    boundary::Membrane& membrane = *sim_.membrane();
    membrane.set_confining_pressure(
        corrected_membrane_pressure(sim_.cell_state().radial_stress, radial_target,
                                    membrane.confining_pressure(), t_.servo_error));
  }

  // The voids ratio before the leg's first break, at its first check.
  void note_first_check(StageProgress& progress) const {
    if (std::isnan(progress.e_before_breaks)) {
      progress.e_before_breaks = voids_ratio(sim_.cell_state().volume);
    }
  }

  // The measured state at the end of a stage.
  void finish(StageState& s, Clock::time_point start, StageProgress& progress) {
    std::uint64_t& steps = progress.steps;
    if (sim_.broke_since_last_step()) {
      // The stage ended (max_steps, a shear increment) right after breaks:
      // one step, so that the forces and the membrane's loads are the
      // fragments' (the measures below and the contact-force list need them).
      sim_.run(1);
      ++steps;
    }
    bodies_ = body_count(sim_);
    const PackingMeasures packing = measure_packing(sim_);
    s.breaks = bodies_ - t_.count;  // each break adds one body
    s.d_min = packing.d_min;
    s.d_max = packing.d_max;
    s.v_sm_star = packing.v_sm_star;
    s.v_z5_star = packing.v_z5_star;
    s.v_overlap_star = packing.v_overlap_star;
    s.fractal_d = packing.fractal.dimension;
    s.fractal_r2 = packing.fractal.r2;
    s.fractal_decades = packing.fractal.decades;
    s.overlap_energy = overlap_energy_ != nullptr ? *overlap_energy_ : 0.0;
    last_psd_ = packing.psd;
    const auto& c = sim_.cell_state();
    s.sigma_axial = c.axial_stress;
    s.sigma_radial = c.radial_stress;
    s.p = (c.axial_stress + 2 * c.radial_stress) / 3;
    s.q = c.axial_stress - c.radial_stress;
    s.v_total = c.volume;
    s.v_solid = v_solid_;
    s.e = voids_ratio(c.volume);
    s.n = porosity(c.volume);
    s.e_before_breaks = crushing_at_equilibrium()  ? progress.e_before_breaks
                        : crushing_while_loading() ? std::numeric_limits<double>::quiet_NaN()
                                                   : s.e;
    s.particles = bodies_;
    s.coordination = 2.0 * static_cast<double>(sim_.contact_count()) / static_cast<double>(bodies_);
    s.steps = steps;
    s.wall_s = progress.wall_before + seconds_since(start);
    s.time = sim_.time();
    s.kinetic_energy = sim_.kinetic_energy();
    s.elastic_energy = elastic_energy(sim_);
    s.membrane_contacts = c.membrane_contacts;
    s.height = c.height;
  }

  EscapeBox box_;
  [[nodiscard]] const std::vector<analysis::PsdRow>& last_psd() const { return last_psd_; }
  // The breaks since the last clear (step of the check, record), for breaks/stage-NNN.csv.
  [[nodiscard]] const std::vector<std::pair<std::uint64_t, BreakRecord>>& break_log() const {
    return break_log_;
  }
  void clear_break_log() { break_log_.clear(); }

 private:
  // Breakage on, and checked in equilibrium (check = "equilibrium") or every
  // check_interval steps while loading (check = "interval").
  [[nodiscard]] bool crushing_at_equilibrium() const {
    return overlap_energy_ != nullptr && config_.breakage &&
           config_.breakage->check == breakage::CheckSchedule::equilibrium;
  }
  [[nodiscard]] bool crushing_while_loading() const {
    return overlap_energy_ != nullptr && config_.breakage &&
           config_.breakage->check == breakage::CheckSchedule::interval;
  }
  [[nodiscard]] double voids_ratio(double total_volume) const {
    return (total_volume - v_solid_) / v_solid_;
  }
  [[nodiscard]] double porosity(double total_volume) const {
    return (total_volume - v_solid_) / total_volume;
  }
  // Runs `steps` steps, checking for breaks at every multiple of the
  // breakage check interval (absolute step counts, so a restart checks at the
  // same steps); returns the number of breaks.
  std::size_t advance(std::uint64_t steps) {
    if (!crushing_while_loading()) {
      sim_.run(steps);
      return 0;
    }
    const std::uint64_t every = config_.breakage->check_interval;
    std::size_t breaks = 0;
    while (steps > 0) {
      const std::uint64_t chunk = std::min(steps, every - sim_.step_count() % every);
      sim_.run(chunk);
      steps -= chunk;
      if (sim_.step_count() % every == 0) {
        breaks += crush().breaks;
      }
    }
    return breaks;
  }

  engine::Simulation& sim_;
  const io::RunConfig& config_;
  const io::TriaxialSettings& t_;
  std::ostream* log_;
  std::unique_ptr<Diagnostics> diagnostics_;
  double d_mean_;
  double v_solid_;
  std::size_t bodies_;
  double* overlap_energy_ = nullptr;
  std::vector<analysis::PsdRow> last_psd_;
  std::vector<std::pair<std::uint64_t, BreakRecord>> break_log_;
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

// ---- Checkpoints (docs/checkpoints.md, "Triaxial runs").
//
// The run is a sequence of legs: leg 0 is the preparation (low friction) at
// stresses[0], leg k + 1 is stage k. A checkpoint is written at the end of
// every stage (checkpoints/stage-NNN.ckpt) and, with output.checkpoint_interval,
// at the first equilibrium check after each multiple of that interval
// (checkpoints/stage-NNN-step-SSSSSSSSSSSS.ckpt; counted in steps from step 0).
// Its attachments hold the driver's state and no wall-clock time, so the
// checkpoints of a restarted run are byte for byte the uninterrupted run's.

// What a checkpoint carries for the driver besides the Simulation.
struct DriverState {
  std::size_t leg = 0;   // the leg to run next, or the one in progress
  StageProgress within;  // of that leg (steps 0: not begun)
  double d_mean = 0;     // [m] the sample's mean equivalent diameter
  double v_solid = 0;    // [m^3] its solid volume
  std::uint64_t preparation_steps = 0;
  double preparation_e = 0;
  double overlap_energy = 0;  // [J] cumulative, of the fragments' birth overlaps
  std::vector<StageState> records;  // the recorded stages (wall_s not stored)
  std::vector<io::PvdEntry> particle_series;
  std::vector<io::PvdEntry> membrane_series;
};

std::string bit_pattern(double v) {
  return fmt::format("{:016x}", std::bit_cast<std::uint64_t>(v));
}

// The doubles of a stage record, in their fixed order (the format).
template <class State, class F>
void for_each_record_number(State& s, F&& f) {
  for (auto* v : {&s.target,
                  &s.sigma_axial,
                  &s.sigma_radial,
                  &s.p,
                  &s.q,
                  &s.v_total,
                  &s.v_solid,
                  &s.e,
                  &s.n,
                  &s.coordination,
                  &s.unbalanced_force_ratio,
                  &s.inertial_number,
                  &s.time,
                  &s.kinetic_energy,
                  &s.d_min,
                  &s.d_max,
                  &s.v_sm_star,
                  &s.v_z5_star,
                  &s.fractal_d,
                  &s.fractal_r2,
                  &s.fractal_decades,
                  &s.overlap_energy,
                  &s.v_overlap_star,
                  &s.elastic_energy,
                  &s.height,
                  &s.target_q,
                  &s.axial_strain,
                  &s.volumetric_strain,
                  &s.e_before_breaks}) {
    f(*v);
  }
}
// Checkpoints written before [path] and [shear] end their records after elastic_energy,
// those before e_before_breaks after volumetric_strain (read back as NaN).
constexpr int record_numbers_before_paths = 24;

std::string series_text(const std::vector<io::PvdEntry>& series) {
  std::string text;
  for (const auto& e : series) {
    text += fmt::format("{} {}\n", bit_pattern(e.time), e.file);
  }
  return text;
}

std::map<std::string, std::string> driver_attachments(const DriverState& d) {
  const std::string progress = fmt::format(
      "leg {}\nleg_steps {}\ncheck_volume {}\nd_mean {}\nv_solid {}\npreparation_steps {}\n"
      "preparation_e {}\nfriction_restored {}\noverlap_energy {}\nleg_e_before_breaks {}\n",
      d.leg, d.within.steps, bit_pattern(d.within.volume), bit_pattern(d.d_mean),
      bit_pattern(d.v_solid), d.preparation_steps, bit_pattern(d.preparation_e), d.leg >= 1 ? 1 : 0,
      bit_pattern(d.overlap_energy), bit_pattern(d.within.e_before_breaks));
  std::string stages;
  for (const StageState& s : d.records) {
    stages += fmt::format("{} {} {} {} {} {}", s.stage, s.particles, s.steps, s.membrane_contacts,
                          s.converged ? 1 : 0, s.breaks);
    for_each_record_number(s,
                           [&](const double& v) { stages += fmt::format(" {}", bit_pattern(v)); });
    stages += '\n';
  }
  return {{"triaxial", progress},
          {"stages", stages},
          {"snapshots", series_text(d.particle_series)},
          {"membrane_snapshots", series_text(d.membrane_series)}};
}

[[noreturn]] void not_triaxial(const std::string& source, const std::string& what) {
  throw InputError(fmt::format("{}: not a usable checkpoint of a triaxial run ({})", source, what));
}

std::uint64_t parse_integer(const std::string& text, int base, const std::string& source,
                            const std::string& what) {
  std::uint64_t v = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v, base);
  if (ec != std::errc{} || end != text.data() + text.size()) {
    not_triaxial(source, fmt::format("bad {} '{}'", what, text));
  }
  return v;
}

double parse_bit_pattern(const std::string& text, const std::string& source,
                         const std::string& what) {
  return std::bit_cast<double>(parse_integer(text, 16, source, what));
}

// `protocol`: the config's legs, to check the checkpoint against.
DriverState read_driver_state(const std::map<std::string, std::string>& a,
                              const std::string& source, const Protocol& protocol) {
  const std::size_t legs = protocol.legs();
  auto get = [&](const char* name) -> const std::string& {
    const auto it = a.find(name);
    if (it == a.end()) {
      not_triaxial(source, fmt::format("no '{}' record", name));
    }
    return it->second;
  };
  std::map<std::string, std::string> kv;
  {
    std::istringstream in(get("triaxial"));
    for (std::string key, value; in >> key >> value;) {
      kv[key] = value;
    }
  }
  auto field = [&](const char* key) -> const std::string& {
    const auto it = kv.find(key);
    if (it == kv.end()) {
      not_triaxial(source, fmt::format("no '{}' in the 'triaxial' record", key));
    }
    return it->second;
  };
  DriverState d;
  d.leg = parse_integer(field("leg"), 10, source, "leg");
  d.within.steps = parse_integer(field("leg_steps"), 10, source, "leg_steps");
  d.within.volume = parse_bit_pattern(field("check_volume"), source, "check_volume");
  d.d_mean = parse_bit_pattern(field("d_mean"), source, "d_mean");
  d.v_solid = parse_bit_pattern(field("v_solid"), source, "v_solid");
  d.preparation_steps = parse_integer(field("preparation_steps"), 10, source, "preparation_steps");
  d.preparation_e = parse_bit_pattern(field("preparation_e"), source, "preparation_e");
  d.overlap_energy = parse_bit_pattern(field("overlap_energy"), source, "overlap_energy");
  if (kv.contains("leg_e_before_breaks")) {  // older checkpoints: none (NaN)
    d.within.e_before_breaks =
        parse_bit_pattern(field("leg_e_before_breaks"), source, "leg_e_before_breaks");
  }
  const bool restored =
      parse_integer(field("friction_restored"), 10, source, "friction_restored") == 1;
  {
    std::istringstream in(get("stages"));
    for (std::string line; std::getline(in, line);) {
      std::istringstream f(line);
      std::string w[6];
      f >> w[0] >> w[1] >> w[2] >> w[3] >> w[4] >> w[5];
      StageState s;
      s.stage = static_cast<int>(parse_integer(w[0], 10, source, "stage"));
      s.particles = parse_integer(w[1], 10, source, "stage particles");
      s.steps = parse_integer(w[2], 10, source, "stage steps");
      s.membrane_contacts = parse_integer(w[3], 10, source, "stage membrane contacts");
      s.converged = parse_integer(w[4], 10, source, "stage converged flag") == 1;
      s.breaks = parse_integer(w[5], 10, source, "stage breaks");
      int numbers = 0;
      for_each_record_number(s, [&](double& v) {
        std::string x;
        if (!(f >> x) && numbers >= record_numbers_before_paths) {
          return;  // an older checkpoint: no height, target_q, strains (0), e_before_breaks (NaN)
        }
        v = parse_bit_pattern(x, source, "stage record");
        ++numbers;
      });
      s.phase = protocol.phase_of(static_cast<std::size_t>(s.stage));
      d.records.push_back(s);
    }
  }
  for (auto [name, series] : {std::pair{"snapshots", &d.particle_series},
                              std::pair{"membrane_snapshots", &d.membrane_series}}) {
    std::istringstream in(get(name));
    for (std::string time, file; in >> time >> file;) {
      series->push_back({parse_bit_pattern(time, source, name), file});
    }
  }
  const std::size_t done = d.leg == 0 ? 0 : d.leg - 1;  // stages recorded before leg `leg`
  // (With output.snapshot_stages not every stage has a snapshot.)
  if (d.leg > legs || d.records.size() != done || d.particle_series.size() > done ||
      d.membrane_series.size() != d.particle_series.size() || restored != (d.leg >= 1)) {
    not_triaxial(source,
                 fmt::format("leg {} of {} with {} recorded stages: not this config's protocol",
                             d.leg, legs, d.records.size()));
  }
  return d;
}

// A checkpoint of a triaxial run by its name: stage-NNN-step-S.ckpt (within
// stage N, at step S) or stage-NNN.ckpt (the end of stage N).
struct CheckpointName {
  std::uint64_t stage = 0;
  bool stage_end = false;
  std::uint64_t step = 0;
  fs::path path;
  [[nodiscard]] auto order() const { return std::tuple(stage, stage_end, step); }
};

// The triaxial checkpoints in `dir`, oldest first.
std::vector<CheckpointName> list_checkpoints(const fs::path& dir) {
  std::vector<CheckpointName> found;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    return found;
  }
  auto digits = [](const std::string& s, std::size_t& pos, std::uint64_t& value) {
    const auto [end, err] = std::from_chars(s.data() + pos, s.data() + s.size(), value);
    if (err != std::errc{} || end == s.data() + pos) {
      return false;
    }
    pos = static_cast<std::size_t>(end - s.data());
    return true;
  };
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    CheckpointName c;
    c.path = entry.path();
    std::size_t pos = 6;
    if (name.rfind("stage-", 0) != 0 || !digits(name, pos, c.stage)) {
      continue;
    }
    const std::string rest = name.substr(pos);
    if (rest == ".ckpt") {
      c.stage_end = true;
    } else if (rest.rfind("-step-", 0) == 0) {
      pos += 6;
      if (!digits(name, pos, c.step) || name.substr(pos) != ".ckpt") {
        continue;
      }
    } else {
      continue;
    }
    found.push_back(c);
  }
  std::sort(found.begin(), found.end(),
            [](const CheckpointName& a, const CheckpointName& b) { return a.order() < b.order(); });
  return found;
}

// The wall-clock times a restart within a leg needs, which checkpoints do not
// hold: CHECKPOINT.wall beside a within-leg checkpoint, two lines
// "leg_wall_s S" (the leg's seconds up to the checkpoint) and
// "preparation_wall_s S" (the preparation's, added to stage 0's row).
fs::path wall_file(const fs::path& checkpoint) { return checkpoint.string() + ".wall"; }

void write_wall_file(const fs::path& checkpoint, double leg_wall_s, double preparation_wall_s) {
  io::write_file_atomically(wall_file(checkpoint), [&](std::ostream& out) {
    out << fmt::format("leg_wall_s {:.6f}\npreparation_wall_s {:.6f}\n", leg_wall_s,
                       preparation_wall_s);
  });
}

// breaks/stage-NNN.csv: its header and one row per break (docs/breakage.md).
constexpr std::string_view break_header =
    "step,id,kind,splits,d_e,q,stress_ratio,contacts,pair_contacts,max_force,"
    "max_force_ratio,largest_neighbour,releasing,parent\n";
constexpr std::size_t break_fields = std::ranges::count(break_header, ',') + 1;

std::string break_row(std::uint64_t step, const BreakRecord& r) {
  const std::string parent =
      r.parent == BreakRecord::no_parent ? std::string("-1") : std::to_string(r.parent);
  return fmt::format("{},{},{},{},{:.9e},{:.9e},{:.6f},{},{},{:.9e},{:.6f},{:.6f},{},{}\n", step,
                     r.id, r.clump ? "clump" : "sphere", r.splits, r.diameter, r.q, r.stress_ratio,
                     r.contacts, r.pair_contacts, r.max_force, r.max_force_ratio,
                     r.largest_neighbour, r.releasing ? 1 : 0, parent);
}

// loads/stage-NNN.csv: the breakage check's view of the recorded state by size
// class (experiment::loads_by_size, docs/breakage.md "Loads by size").
void write_loads_by_size(const fs::path& file, const engine::Simulation& sim,
                         const std::vector<BodyLoad>& loads) {
  const BodyContacts bodies = body_contacts(sim);
  const auto classes =
      loads_by_size(loads, analysis::smallest_particles(bodies.set, bodies.contacts).is_smallest);
  io::write_file_atomically(file, [&](std::ostream& out) { out << loads_by_size_csv(classes); });
}

// The leg's breaks up to a within-leg checkpoint, which checkpoints do not
// hold either: CHECKPOINT.breaks, breaks/stage-NNN.csv's header and rows so
// far, so that a stage resumed from within lists every break of the stage.
fs::path breaks_file(const fs::path& checkpoint) { return checkpoint.string() + ".breaks"; }

// breaks/stage-NNN.csv or a .breaks file: the header, then `rows`.
void write_break_rows(const fs::path& file, const std::string& rows) {
  io::write_file_atomically(file, [&](std::ostream& out) { out << break_header << rows; });
}

// A checkpoint's .breaks file, its rows (no header); empty when there is none
// (a checkpoint written before crushdem wrote them: the stage's file then
// lists the breaks after the restart only). Every row must have the
// header's fields and a step no later than the checkpoint's.
std::string read_breaks_file(const fs::path& checkpoint, std::uint64_t checkpoint_step) {
  const fs::path file = breaks_file(checkpoint);
  std::ifstream in(file);
  if (!in) {
    return {};
  }
  const std::string remedy =
      " (delete the file to resume with the stage's breaks listed from the restart only)";
  std::string line;
  const std::string header(break_header.substr(0, break_header.size() - 1));
  if (!std::getline(in, line) || line != header) {
    throw InputError(file.string(), "header", line, "'" + header + "'" + remedy);
  }
  std::string rows;
  for (std::size_t n = 2; std::getline(in, line); ++n) {
    const std::string key = fmt::format("line {}", n);
    if (static_cast<std::size_t>(std::count(line.begin(), line.end(), ',')) + 1 != break_fields) {
      throw InputError(file.string(), key, line,
                       fmt::format("a row of {} comma-separated fields", break_fields) + remedy);
    }
    std::uint64_t step = 0;
    const char* const first = line.data();
    const char* const comma = first + line.find(',');
    const auto [end, ec] = std::from_chars(first, comma, step);
    if (ec != std::errc{} || end != comma || step > checkpoint_step) {
      throw InputError(file.string(), key, line,
                       fmt::format("a row whose step is a whole number <= the checkpoint's step {}",
                                   checkpoint_step) +
                           remedy);
    }
    rows += line;
    rows += '\n';
  }
  return rows;
}

struct WallTimes {
  double leg = 0;          // [s]
  double preparation = 0;  // [s]
};

// A checkpoint's .wall file; zeros when there is none (a checkpoint written
// before crushdem wrote them: the leg's wall time then counts from the restart).
WallTimes read_wall_file(const fs::path& checkpoint) {
  WallTimes w;
  const fs::path file = wall_file(checkpoint);
  std::ifstream in(file);
  if (!in) {
    return w;
  }
  const std::string remedy =
      " (delete the file to resume with the leg's wall time from the restart)";
  std::string key;
  std::string value;
  while (in >> key) {
    in >> value;
    double* const target = key == "leg_wall_s"           ? &w.leg
                           : key == "preparation_wall_s" ? &w.preparation
                                                         : nullptr;
    if (target == nullptr) {
      throw InputError(file.string(), key, value, "leg_wall_s or preparation_wall_s" + remedy);
    }
    double v = 0;
    const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), v);
    if (ec != std::errc{} || end != value.data() + value.size() || !std::isfinite(v) || v < 0) {
      throw InputError(file.string(), key, value, "a number of seconds >= 0" + remedy);
    }
    *target = v;
  }
  return w;
}

// The wall times of the stages before a restart are not in the checkpoint:
// they come from the states.csv of the checkpoint's run directory, row by row
// while its rows are the checkpoint's stages (all other columns equal).
void recover_wall_times(std::vector<StageState>& records, const fs::path& states_file) {
  std::ifstream in(states_file);
  std::string line;
  if (!in || !std::getline(in, line)) {
    return;
  }
  auto fields = [](const std::string& row) {
    std::vector<std::string> f;
    std::istringstream r(row);
    for (std::string x; std::getline(r, x, ',');) {
      f.push_back(x);
    }
    return f;
  };
  constexpr std::size_t wall_column = 14;
  for (auto& record : records) {
    if (!std::getline(in, line)) {
      return;
    }
    std::string expected = states_row(record);
    expected.pop_back();  // the newline
    auto have = fields(line);
    auto want = fields(expected);
    if (have.size() + 1 == want.size()) {
      want.pop_back();  // a states.csv written before e_before_breaks
    }
    if (have.size() != want.size() || have.size() <= wall_column) {
      return;
    }
    const std::string wall = have[wall_column];
    have[wall_column] = want[wall_column];
    if (have != want) {
      return;
    }
    record.wall_s = std::strtod(wall.c_str(), nullptr);
  }
}

// The drained shear's critical state (docs/shear.md): over the shear states
// in the last `window` of axial strain, the least-squares slopes of q/p and of
// e against the shear's axial strain; steady when each drifts (|slope| x
// window) by at most 5 % of the mean q/p and 0.005 in e, over >= 4 states.
struct CriticalState {
  bool reached = false;
  std::size_t states = 0;
  double p = 0, q = 0, q_over_p = 0, e = 0, v_sm_star = 0;
  double from = 0, to = 0;  // [-] shear axial strains of the window
  double drift_q_over_p = 0, drift_e = 0;
  double peak_q_over_p = 0, peak_axial_strain = 0;
};

CriticalState critical_state(const std::vector<StageState>& records, std::size_t shear_begin,
                             double window) {
  CriticalState cs;
  if (shear_begin == 0 || records.size() <= shear_begin) {
    return cs;
  }
  const StageState& before = records[shear_begin - 1];
  auto strain = [&](const StageState& s) { return 1 - s.height / before.height; };
  const double last = strain(records.back());
  cs.to = last;
  cs.from = last - window;
  std::vector<const StageState*> rows;
  for (std::size_t k = shear_begin; k < records.size(); ++k) {
    const StageState& s = records[k];
    const double qp = s.p > 0 ? s.q / s.p : 0.0;
    if (qp > cs.peak_q_over_p) {
      cs.peak_q_over_p = qp;
      cs.peak_axial_strain = strain(s);
    }
    if (strain(s) >= cs.from - 1e-9) {
      rows.push_back(&s);
    }
  }
  cs.states = rows.size();
  const double n = static_cast<double>(rows.size());
  double sx = 0, sxx = 0, sqp = 0, sxqp = 0, se = 0, sxe = 0;
  for (const StageState* s : rows) {
    const double x = strain(*s);
    const double qp = s->p > 0 ? s->q / s->p : 0.0;
    sx += x;
    sxx += x * x;
    sqp += qp;
    sxqp += x * qp;
    se += s->e;
    sxe += x * s->e;
    cs.p += s->p / n;
    cs.q += s->q / n;
    cs.v_sm_star += s->v_sm_star / n;
  }
  cs.q_over_p = sqp / n;
  cs.e = se / n;
  const double denominator = n * sxx - sx * sx;
  if (rows.size() >= 2 && denominator > 0) {
    cs.drift_q_over_p = std::abs((n * sxqp - sx * sqp) / denominator) * window;
    cs.drift_e = std::abs((n * sxe - sx * se) / denominator) * window;
  }
  cs.reached = rows.size() >= 4 && cs.drift_q_over_p <= 0.05 * std::abs(cs.q_over_p) &&
               cs.drift_e <= 0.005;
  return cs;
}

// A triaxial run at one of its checkpoints: the simulation built as the fresh
// run was (preparation friction: the same critical timestep), the state
// restored, then the friction of the phase reached. With breakage the particles
// are no longer the sample's (fragments have smaller critical steps): the run's
// timestep, fixed at its start (density scaling keeps it), is the checkpoint's.
struct RestoredRun {
  engine::Simulation sim;
  DriverState state;
  std::uint32_t checkpoint_threads = 0;
};
RestoredRun restore_run(const io::RunConfig& config, const fs::path& restart,
                        const std::vector<geometry::ShapeTemplate>& templates,
                        const Protocol& protocol) {
  const std::string source = config.source.string();
  engine::SimulationSettings settings = cell_simulation(config, config.triaxial->stresses.front());
  const contact::ContactLawSettings law = settings.contact;
  settings.contact.friction = config.triaxial->preparation_friction;
  io::Checkpoint checkpoint = io::read_checkpoint(restart);
  if (checkpoint.config_hash != config.physics_hash) {
    throw InputError(fmt::format(
        "{}: written by a run with other physics than {} (physics hash {:016x} vs {:016x}); a "
        "restart of a triaxial run may change only simulation.threads and [output]",
        restart.string(), source, checkpoint.config_hash, config.physics_hash));
  }
  DriverState state = read_driver_state(checkpoint.attachments, restart.string(), protocol);
  const std::uint32_t checkpoint_threads = checkpoint.threads;
  state::ClumpStore clumps = checkpoint.clumps;
  if (!all_spheres(templates)) {
    clumps.shapes = templates;
  }
  if (config.breakage) {
    settings.time.timestep = checkpoint.timestep;
  }
  engine::Simulation sim(settings, checkpoint.particles, std::move(clumps), source);
  if (std::bit_cast<std::uint64_t>(sim.timestep()) !=
      std::bit_cast<std::uint64_t>(checkpoint.timestep)) {
    throw InputError(fmt::format("{}: timestep {:.17g} s differs from this config's {:.17g} s",
                                 restart.string(), checkpoint.timestep, sim.timestep()));
  }
  io::restore_checkpoint(sim, std::move(checkpoint), restart.string());
  if (state.leg >= 1) {
    sim.set_contact_law(law, source);
  }
  return {std::move(sim), std::move(state), checkpoint_threads};
}

}  // namespace

double membrane_hold_depth(const io::RunConfig& config) {
  const auto& t = *config.triaxial;
  // Unless given: under ball_series, a quarter of a facet's width, deep enough
  // for the fines a coarse grain squeezes through (126 um seen) and a centre
  // that deep is still over its nearest facet; under the deformability scaling
  // no fine is squeezed through, and the hold would cost ~12 % of a crushing
  // step (docs/benchmarks.md): none.
  const bool squeezes_fines =
      contact::loads_pinched_fines_by_their_own_stiffness(config.simulation.contact);
  return t.membrane_hold_depth.value_or(
      squeezes_fines ? 0.25 * 2 * std::numbers::pi * t.radius / t.n_around : 0.0);
}

double corrected_membrane_pressure(double measured, double target, double pressure,
                                   double servo_error) {
  const double error = std::abs(measured / target - 1);
  const bool balanced = std::abs(measured / pressure - 1) < 0.05;
  if (!(measured > 0) || error <= 0.5 * servo_error || (error >= 0.1 && !balanced)) {
    return pressure;
  }
  const double step = std::clamp(0.2 * (measured / target - 1), -0.02, 0.02);
  return std::clamp(pressure * (1 - step), 0.8 * target, 1.25 * target);
}

double crushing_skin(const io::RunConfig& config) {
  // The smallest member diameter over its shape's equivalent diameter (1 for
  // spheres): the length by which a clump's members are spaced.
  double ratio = 1;
  for (const auto& shape : load_templates(config)) {
    for (const auto& sphere : shape.spheres()) {
      ratio = std::min(ratio, 2 * sphere.radius / shape.equivalent_diameter());
    }
  }
  return 0.05 * config.triaxial->d_min * ratio;
}

engine::Simulation restore_triaxial_checkpoint(const io::RunConfig& config,
                                               const fs::path& checkpoint) {
  const Protocol protocol = protocol_of(*config.triaxial, 1.0);
  return restore_run(config, checkpoint, load_templates(config), protocol).sim;
}

TriaxialResult run_triaxial(const RunOptions& options, const io::RunConfig& config) {
  std::ostream* log = options.log;
  const auto& t = *config.triaxial;
  const std::string source = config.source.string();
  const fs::path dir = options.output.empty() ? config.output.directory : options.output;
  Protocol protocol = protocol_of(t, 1.0);  // the shear's steps per leg: once dt is known
  const std::size_t legs = protocol.legs();  // the preparation, then the stages

  // ---- Input, all of it before any file is written.
  fs::path restart = options.restart;
  if (options.resume) {
    if (!restart.empty()) {
      throw InputError("command line", "--resume", "with --restart", "one of the two");
    }
    const auto found = list_checkpoints(dir / "checkpoints");
    if (found.empty()) {
      throw InputError("command line", "--resume", (dir / "checkpoints").string(),
                       "a run directory holding a checkpoint (checkpoints/stage-*.ckpt)");
    }
    restart = found.back().path;
  }
  const auto templates = load_templates(config);
  engine::SimulationSettings settings = cell_simulation(config, t.stresses.front());
  const contact::ContactLawSettings law = settings.contact;  // restored after the preparation
  settings.contact.friction = t.preparation_friction;
  std::optional<engine::Simulation> sim;
  DriverState state;
  std::uint32_t checkpoint_threads = 0;
  double restored_preparation_wall_s = 0;  // [s] a restart within stage 0's
  std::string restored_breaks;  // breaks/stage-NNN.csv's rows before a restart within the stage
  if (restart.empty()) {
    Sample sample = make_sample(config, templates);
    sim.emplace(settings, std::move(sample.particles), std::move(sample.clumps), source);
    state.d_mean = mean_diameter(*sim);
    state.v_solid = solid_volume(*sim);
  } else {
    RestoredRun restored = restore_run(config, restart, templates, protocol);
    sim.emplace(std::move(restored.sim));
    state = std::move(restored.state);
    checkpoint_threads = restored.checkpoint_threads;
    recover_wall_times(state.records,
                       fs::absolute(restart).parent_path().parent_path() / "states.csv");
    if (state.within.steps > 0) {  // within a leg: its wall time so far, from the .wall file
      const WallTimes w = read_wall_file(restart);
      state.within.wall_before = w.leg;
      restored_preparation_wall_s = w.preparation;
      restored_breaks = read_breaks_file(restart, sim->step_count());
    }
  }

  // ---- The run directory.
  const bool previous = fs::exists(dir / "states.csv") || fs::exists(dir / "checkpoints");
  if (restart.empty() && previous && !options.force) {
    throw InputError(
        "command line", "output directory", dir.string(),
        "a directory without a previous run (--force replaces it, --resume continues it)");
  }
  io::ensure_writable_directory(dir, "output.directory");
  if (restart.empty()) {
    for (const char* name : {"states.csv", "summary.json", "snapshots.pvd", "membrane.pvd"}) {
      fs::remove(dir / name);
    }
    fs::remove_all(dir / "snapshots");
    fs::remove_all(dir / "checkpoints");
    fs::remove_all(dir / "psd");
    fs::remove_all(dir / "breaks");
    fs::remove_all(dir / "loads");
  }
  fs::create_directories(dir / "snapshots");
  fs::create_directories(dir / "psd");
  if (config.breakage) {
    fs::create_directories(dir / "breaks");
    fs::create_directories(dir / "loads");
  }
  fs::create_directories(dir / "checkpoints");
  io::write_file_atomically(dir / "config.toml", [&](std::ostream& out) { out << config.text; });

  const auto run_start = Clock::now();
  const std::uint64_t first_step = sim->step_count();
  protocol = protocol_of(t, sim->timestep());
  const std::size_t bodies = body_count(*sim);
  const double v_solid = state.v_solid;
  const double cylinder = std::numbers::pi * t.radius * t.radius * t.height;
  if (log != nullptr) {
    // The sample as the config makes it (a restart of a crushing run holds
    // fragments too: their count follows), the timestep and the skin.
    *log << fmt::format(
        "triaxial cell: {} {} (d_e {:.4g} to {:.4g} mm) in a cylinder R = {:.4g} mm, "
        "H = {:.4g} mm: solid fraction {:.3f} as placed{}; dt = {:.4g} s, skin {:.3g} um; "
        "{} stages {:.4g} to {:.4g} MPa\n",
        t.count, sim->clumps().empty() ? "spheres" : "clumps", t.d_min * 1e3, t.d_max * 1e3,
        t.radius * 1e3, t.height * 1e3, v_solid / cylinder,
        bodies != t.count ? fmt::format(", {} bodies now", bodies) : std::string(),
        sim->timestep(), sim->settings().neighbour_skin * 1e6, t.stresses.size(),
        t.stresses.front() * 1e-6, t.stresses.back() * 1e-6);
    if (!restart.empty()) {
      *log << fmt::format(
          "  restarting from {} at step {}, t = {:.6g} s: {} stage(s) recorded, {}\n",
          restart.string(), sim->step_count(), sim->time(), state.records.size(),
          state.leg == legs ? "the protocol is complete"
          : state.within.steps > 0
              ? fmt::format(
                    "{} steps into {}", state.within.steps,
                    state.leg == 0 ? "the preparation" : fmt::format("stage {}", state.leg - 1))
              : fmt::format("at the start of stage {}", state.leg - 1));
      if (checkpoint_threads != static_cast<std::uint32_t>(config.simulation.threads)) {
        *log << fmt::format(
            "  warning: the checkpoint was written with {} thread(s), this run uses {}: the "
            "continuation is valid but not bit-identical to an uninterrupted run\n",
            checkpoint_threads, config.simulation.threads);
      }
    }
    if (protocol.path > 0) {
      *log << fmt::format("  then a stress path: {} target(s) in {} stage(s)\n", t.path_points.size(),
                          protocol.path);
    }
    if (t.shear) {
      const double p = t.stresses.back();
      const double inertial = t.shear->strain_rate * state.d_mean * std::sqrt(config.particles.density / p);
      *log << fmt::format(
          "  then drained shear at sigma_radial {:.4g} MPa: {:.3g} % axial strain at {:.3g} /s "
          "(inertial number {:.2g}{}), a state every {:.3g} % ({} steps)\n",
          p * 1e-6, 100 * t.shear->axial_strain, t.shear->strain_rate, inertial,
          inertial > 1e-3 ? ": above 1e-3, NOT quasi-static" : "", 100 * t.shear->record_interval,
          protocol.shear_leg_steps);
    }
    log->flush();
  }
  StageRunner runner(*sim, config, log, state.d_mean, state.v_solid);
  {
    EscapeBox box;
    const double margin = 2 * std::max(t.radius, t.height);
    box.lo = {-margin, -margin, -margin};
    box.hi = {margin, margin, margin + t.height};
    runner.box_ = box;
  }

  std::string states = states_header;
  for (const auto& s : state.records) {
    states += states_row(s);
  }
  if (!restart.empty()) {
    // The restored rows and series (forgetting what a previous attempt wrote
    // after the checkpoint).
    io::write_file_atomically(dir / "states.csv", [&](std::ostream& out) { out << states; });
    if (!state.particle_series.empty()) {
      io::write_pvd(dir / "snapshots.pvd", state.particle_series);
      io::write_pvd(dir / "membrane.pvd", state.membrane_series);
    }
  }
  // The rows of breaks/stage-NNN.csv so far in this leg: those a restart within
  // it restored from the checkpoint's .breaks file, then this process's.
  auto break_rows = [&] {
    std::string rows = restored_breaks;
    for (const auto& [step, r] : runner.break_log()) {
      rows += break_row(step, r);
    }
    return rows;
  };
  auto record = [&](const StageState& s) {
    // The bodies' loads as the breakage check sees them, for loads/ and the snapshot.
    const std::vector<BodyLoad> loads =
        config.breakage ? body_loads(*sim, *config.breakage) : std::vector<BodyLoad>{};
    io::write_file_atomically(dir / "psd" / fmt::format("stage-{:03d}.csv", s.stage), [&](std::ostream& out) {
      out << "diameter,count,percent_finer,number_larger\n";
      for (const auto& row : runner.last_psd()) {
        out << fmt::format("{:.9e},{},{:.9e},{}\n", row.diameter, row.count, row.percent_finer,
                           row.number_larger);
      }
    });
    if (config.breakage) {
      // Every break of the stage (docs/breakage.md, "What each break records"); a stage
      // resumed from a checkpoint within it starts with the rows of its .breaks file.
      write_break_rows(dir / "breaks" / fmt::format("stage-{:03d}.csv", s.stage), break_rows());
      runner.clear_break_log();
      restored_breaks.clear();
      // The loads by size class at the recorded state (docs/breakage.md, "Loads by size").
      write_loads_by_size(dir / "loads" / fmt::format("stage-{:03d}.csv", s.stage), *sim, loads);
    }
    states += states_row(s);
    io::write_file_atomically(dir / "states.csv", [&](std::ostream& out) { out << states; });
    const auto& chosen = config.output.snapshot_stages;
    const bool snapshot = chosen.empty() || s.stage == 0 ||
                          s.stage + 1 == static_cast<int>(t.stresses.size()) ||
                          std::find(chosen.begin(), chosen.end(), s.stage) != chosen.end();
    if (!snapshot) {
      return;
    }
    const std::string stem = fmt::format("stage-{:03d}", s.stage);
    write_particle_vtu(dir / "snapshots" / (stem + ".vtu"), *sim, nullptr,
                       config.breakage ? &loads : nullptr);
    write_membrane_vtu(dir / "snapshots" / ("membrane-" + stem + ".vtu"), *sim->membrane());
    state.particle_series.push_back({static_cast<double>(s.stage), "snapshots/" + stem + ".vtu"});
    state.membrane_series.push_back(
        {static_cast<double>(s.stage), "snapshots/membrane-" + stem + ".vtu"});
    io::write_pvd(dir / "snapshots.pvd", state.particle_series);
    io::write_pvd(dir / "membrane.pvd", state.membrane_series);
  };
  // A checkpoint of the current state; the run then continues exactly as one
  // restarted from it will.
  auto write_checkpoint = [&](const fs::path& file) {
    io::Checkpoint c = io::capture_checkpoint(*sim, config.physics_hash);
    c.attachments = driver_attachments(state);
    io::write_checkpoint(file, c);
    io::align_with_restart(*sim);
  };
  const auto& interval = config.output.checkpoint_interval;
  const std::uint64_t checkpoint_every =
      interval && *interval > 0
          ? std::max<std::uint64_t>(
                1, static_cast<std::uint64_t>(std::llround(*interval / sim->timestep())))
          : 0;

  // ---- The legs: the preparation (compaction with low friction, then the
  // friction restored), then the stages; from where a checkpoint left off.
  // SIGINT / SIGTERM: a checkpoint at the next equilibrium check, then a stop.
  const StopHandlers stop_handlers;
  double preparation_wall_s = restored_preparation_wall_s;
  try {
    while (state.leg < legs) {
      const std::size_t leg = state.leg;
      const std::size_t stage = leg == 0 ? 0 : leg - 1;
      if (config.breakage && stage >= 1) {
        runner.enable_crushing(&state.overlap_energy);
      }
      // A checkpoint within the leg, its .wall file, and the older ones beyond
      // the newest keep_checkpoints pruned.
      auto checkpoint_within = [&](const fs::path& file, const StageProgress& progress) {
        write_checkpoint(file);
        write_wall_file(file, progress.wall_s, preparation_wall_s);
        if (config.breakage) {
          write_break_rows(breaks_file(file), break_rows());
        }
        const int keep = config.output.keep_checkpoints;
        std::vector<fs::path> within;
        for (const auto& c : list_checkpoints(dir / "checkpoints")) {
          if (!c.stage_end) {
            within.push_back(c.path);
          }
        }
        for (std::size_t k = 0; keep > 0 && k + static_cast<std::size_t>(keep) < within.size();
             ++k) {
          fs::remove(within[k]);
          fs::remove(wall_file(within[k]));
          fs::remove(breaks_file(within[k]));
        }
      };
      auto at_check = [&](const StageProgress& progress) {
        const std::uint64_t s = sim->step_count();
        // A checkpoint within the leg, at this check (a restart point).
        const fs::path file =
            dir / "checkpoints" / fmt::format("stage-{:03d}-step-{:012d}.ckpt", stage, s);
        if (const int signal = stop_requested(); signal != 0) {
          // A clean stop (SIGINT, SIGTERM).
          checkpoint_within(file, progress);
          clear_stop_request();
          throw StopRequested(signal, fmt::format("stopped by {} at step {} (stage {}); checkpoint "
                                                  "{} (--resume continues from it)",
                                                  signal_name(signal), s, stage, file.string()));
        }
        if (checkpoint_every == 0 ||
            s / checkpoint_every == (s - t.check_interval) / checkpoint_every) {
          return;
        }
        checkpoint_within(file, progress);
      };
      const Phase phase = leg == 0 ? Phase::isotropic : protocol.phase_of(stage);
      // The radial target of leg `l`: the membrane's correction is carried from one to the next.
      auto radial_target = [&](std::size_t l) {
        const std::size_t k = l == 0 ? 0 : l - 1;
        switch (protocol.phase_of(k)) {
          case Phase::isotropic:
            return t.stresses[k];
          case Phase::path: {
            const auto& target = t.path_targets[k - protocol.isotropic];
            return target.p - target.q / 3;
          }
          case Phase::shear:
            break;
        }
        return t.stresses.back();
      };
      const double previous_radial = leg == 0 ? 0.0 : radial_target(leg - 1);
      StageState s;
      if (phase == Phase::isotropic) {
        s = runner.run(static_cast<int>(stage), t.stresses[stage], t.stresses[stage], previous_radial,
                       leg == 0 ? "preparation (low friction)" : fmt::format("stage {}", stage),
                       state.within, at_check);
      } else if (phase == Phase::path) {
        const auto& target = t.path_targets[stage - protocol.isotropic];
        s = runner.run(static_cast<int>(stage), target.p + 2 * target.q / 3, target.p - target.q / 3,
                       previous_radial,
                       fmt::format("stage {} (path: p {:.4g} q {:.4g} MPa)", stage, target.p * 1e-6,
                                   target.q * 1e-6),
                       state.within, at_check);
        s.phase = Phase::path;
      } else {
        // The platens close at a fixed speed: the strain rate of the height the shear began at.
        const double start_height = state.records[protocol.isotropic - 1].height;
        const std::size_t k = stage - protocol.isotropic - protocol.path;  // 0-based increment
        // The speed that applies exactly record_interval in shear_leg_steps steps
        // (the rate within half a step of strain_rate).
        const double speed = 0.5 * t.shear->record_interval * start_height /
                             (static_cast<double>(protocol.shear_leg_steps) * sim->timestep());
        s = runner.shear(static_cast<int>(stage), t.stresses.back(), speed,
                         2 * speed / start_height, protocol.shear_leg_steps,
                         fmt::format("stage {} (shear to {:.3g} % axial strain)", stage,
                                     100.0 * static_cast<double>(k + 1) * t.shear->record_interval),
                         state.within, at_check);
      }
      if (!state.records.empty()) {
        const StageState& first = state.records.front();
        s.axial_strain = 1 - s.height / first.height;
        s.volumetric_strain = 1 - s.v_total / first.v_total;
      }
      if (phase == Phase::shear && log != nullptr) {
        const StageState& before = state.records[protocol.isotropic + protocol.path - 1];
        *log << fmt::format("stage {} shear: axial strain {:.3f} %, volumetric {:.3f} %, q/p {:.4f}, "
                            "e {:.4f}, p {:.4g} MPa, radial {:.4g} MPa (on the facets {:.4g}), I {:.2g}, "
                            "{} particles, {} steps in {:.1f} s\n",
                            stage, 100 * (1 - s.height / before.height),
                            100 * (1 - s.v_total / before.v_total), s.p > 0 ? s.q / s.p : 0.0, s.e,
                            s.p * 1e-6, s.sigma_radial * 1e-6,
                            sim->cell_state().membrane.particle_stress * 1e-6, s.inertial_number,
                            s.particles, s.steps, s.wall_s);
        log->flush();
      }
      // The next leg starts from a fresh progress but for the volume (its
      // reference): no steps, no e before breaks, and its clock at 0, not at the
      // seconds a restart read from this leg's .wall file.
      state.within = StageProgress{.volume = state.within.volume};
      ++state.leg;
      if (leg == 0) {
        state.preparation_steps = s.steps;
        state.preparation_e = s.e;
        preparation_wall_s = s.wall_s;
        sim->set_contact_law(law, source);
        runner.reset_diagnostics();
        continue;
      }
      if (stage == 0) {
        s.steps += state.preparation_steps;
        s.wall_s += preparation_wall_s;
      }
      state.records.push_back(s);
      record(s);
      write_checkpoint(dir / "checkpoints" / fmt::format("stage-{:03d}.ckpt", stage));
    }
  } catch (const RuntimeFault& fault) {
    // The newest checkpoint (each was written after check_state: finite, inside
    // the escape box; the engine's leak check runs every leak_check_interval steps).
    const auto found = list_checkpoints(dir / "checkpoints");
    throw RuntimeFault(fmt::format("{}; last checkpoint: {}{}", fault.what(),
                                   found.empty() ? "none" : found.back().path.string(),
                                   found.empty() ? "" : " (--resume continues from it)"));
  }

  const auto& records = state.records;
  const double wall = seconds_since(run_start);
  nlohmann::json stages = nlohmann::json::array();
  for (const auto& s : records) {
    stages.push_back({{"stage", s.stage},
                      {"phase", phase_name(s.phase)},
                      {"target_stress", s.target},
                      {"target_q", s.target_q},
                      {"e", s.e},
                      {"p", s.p},
                      {"q", s.q},
                      {"steps", s.steps},
                      {"wall_s", s.wall_s},
                      {"converged", s.converged}});
  }
  const std::uint64_t steps = sim->step_count();
  const std::uint64_t steps_this_run = steps - first_step;
  const double particle_steps_per_s = wall > 0 ? static_cast<double>(sim->particles().size()) *
                                                     static_cast<double>(steps_this_run) / wall
                                               : 0.0;
  nlohmann::json summary = {
      {"status", "completed"},
      {"experiment", t.shear ? "isotropic compression, then drained shear, in a triaxial cell"
                     : protocol.path > 0
                         ? "isotropic compression, then a stress path, in a triaxial cell"
                         : "isotropic compression in a triaxial cell"},
      {"config", source},
      {"physics_hash", fmt::format("{:016x}", config.physics_hash)},
      {"seed", config.seed},
      {"threads", config.simulation.threads},
      // Bodies at the end (a crushing run's fragments counted), and at this
      // run's (re)start: a restart's start holds the fragments made before it.
      {"particles", body_count(*sim)},
      {"particles_at_start", bodies},
      {"spheres", sim->particles().size()},
      {"clumps", sim->clumps().size()},
      {"timestep", sim->timestep()},
      {"critical_timestep", sim->critical_timestep()},
      {"neighbour_skin", sim->settings().neighbour_skin},
      {"adaptive_skin", sim->settings().adaptive_skin},
      {"neighbour_rebuilds_this_run", sim->broad_phase().builds()},
      {"steps", steps},
      {"steps_this_run", steps_this_run},
      {"time", sim->time()},
      {"wall_s", wall},
      {"particle_steps_per_s", particle_steps_per_s},
      {"solid_fraction_placed", v_solid / cylinder},
      {"initial_voids_ratio", records.front().e},
      {"final_voids_ratio", records.back().e},
      {"preparation",
       {{"friction", t.preparation_friction},
        {"steps", state.preparation_steps},
        {"voids_ratio", state.preparation_e}}},
      {"stages", stages},
      {"state_hash", fmt::format("{:016x}", state_hash(sim->particles()))},
  };
  if (t.shear && records.size() > protocol.isotropic) {
    const CriticalState cs = critical_state(records, protocol.isotropic, t.shear->critical_window);
    summary["shear"] = {{"strain_rate", t.shear->strain_rate},
                        {"axial_strain", cs.to},
                        {"sigma_radial", t.stresses.back()},
                        {"inertial_number", records.back().inertial_number},
                        {"peak_q_over_p", cs.peak_q_over_p},
                        {"peak_axial_strain", cs.peak_axial_strain}};
    summary["critical_state"] = {{"reached", cs.reached},
                                 {"p", cs.p},
                                 {"q", cs.q},
                                 {"q_over_p", cs.q_over_p},
                                 {"e", cs.e},
                                 {"v_sm_star", cs.v_sm_star},
                                 {"window", {cs.from, cs.to}},
                                 {"states", cs.states},
                                 {"drift_q_over_p", cs.drift_q_over_p},
                                 {"drift_e", cs.drift_e}};
    if (log != nullptr) {
      *log << fmt::format(
          "shear: peak q/p {:.4f} at {:.3g} % axial strain; critical state {} over {:.3g}-{:.3g} %: "
          "q/p {:.4f}, e {:.4f}, p {:.4g} MPa (drift of q/p {:.3g}, of e {:.3g})\n",
          cs.peak_q_over_p, 100 * cs.peak_axial_strain, cs.reached ? "reached" : "NOT reached",
          100 * cs.from, 100 * cs.to, cs.q_over_p, cs.e, cs.p * 1e-6, cs.drift_q_over_p, cs.drift_e);
    }
  }
  summary["restarted_from"] =
      restart.empty() ? nlohmann::json(nullptr) : nlohmann::json(restart.string());
  io::write_file_atomically(dir / "summary.json",
                            [&](std::ostream& out) { out << summary.dump(2) << "\n"; });
  if (log != nullptr) {
    *log << fmt::format(
        "done: {} stages, e {:.4f} -> {:.4f}, {} steps ({} in this run) in {:.1f} s "
        "({:.3g} particle-steps/s); outputs in {}\n",
        records.size(), records.front().e, records.back().e, steps, steps_this_run, wall,
        particle_steps_per_s, dir.string());
    for (int k = 0; k < static_cast<int>(engine::Stage::count); ++k) {
      *log << fmt::format("  {:<24} {:9.3f} s\n", engine::stage_name(static_cast<engine::Stage>(k)),
                          sim->stage_times().seconds[k]);
    }
  }
  return {dir,
          records.size(),
          records.front().e,
          records.back().e,
          steps,
          state_hash(sim->particles())};
}

}  // namespace crushdem::experiment
