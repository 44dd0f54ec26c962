// `crushdem apollonian`: generate a 3D Apollonian packing with its contact graph,
// analyse every generation as the paper's Section 4.3 does, and write the run
// directory (a stable interface, see docs/apollonian.md):
//   spheres.csv, contacts.csv, packing.vtp, iterations.csv, psd.csv, summary.json
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "commands.hpp"
#include "crushdem/analysis/packing_analysis.hpp"
#include "crushdem/core/error.hpp"
#include "crushdem/io/atomic_file.hpp"
#include "crushdem/io/vtu.hpp"
#include "crushdem/packing/apollonian.hpp"

namespace crushdem::cli {

namespace {

namespace an = crushdem::analysis;
namespace pk = crushdem::packing;

struct ApollonianOptions {
  std::optional<int> iterations;
  std::optional<int> word_length;
  std::optional<double> min_radius;
  std::size_t max_spheres = 0;
  std::string out;
  int threads = 0;
  double tangency_tolerance = 1e-9;
  double size_tolerance = 1e-9;
  int fit_from_iteration = 3;
  bool write_vtk = true;
};

// One row of iterations.csv.
struct GenerationRow {
  int iteration = 0;
  std::size_t spheres = 0;
  std::size_t new_spheres = 0;
  double d_min = 0;
  std::size_t n_d_min = 0;
  double d_max = 0;
  std::size_t n_d_max = 0;
  std::size_t distinct_sizes = 0;
  double porosity = 0;
  double v_solid = 0;
  double v_sm = 0;
  double v_sm_star = 0;
  std::size_t n_smallest = 0;
  std::size_t contacts = 0;
  std::size_t n_z_le_5 = 0;
  double v_z_le_5_star = 0;
  double v_phys_smallest_star = 0;
  double wall_s = 0;
  std::size_t voids = 0;
  std::size_t duplicates = 0;
  std::size_t cross_branch_contacts = 0;
};

an::ParticleSet particle_set(const pk::ApollonianPacking& p) {
  an::ParticleSet set;
  const std::size_t n = p.particle_count();
  set.diameter.resize(n);
  set.volume.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double r = p.radius[i + 1];
    set.diameter[i] = 2 * r;
    set.volume[i] = 4.0 / 3.0 * std::numbers::pi * r * r * r;
  }
  return set;
}

double enclosing_volume(const pk::ApollonianPacking& p) {
  const double r = p.enclosing_radius();
  return 4.0 / 3.0 * std::numbers::pi * r * r * r;
}

GenerationRow analyse_generation(const pk::ApollonianPacking& p, const pk::GenerationReport& report,
                                 double size_tolerance) {
  GenerationRow row;
  row.iteration = report.generation;
  row.spheres = p.particle_count();
  row.new_spheres = report.generation == 0 ? p.particle_count() : report.new_spheres;
  row.wall_s = report.wall_s;
  row.voids = report.voids;
  row.duplicates = report.duplicate_candidates;
  row.cross_branch_contacts = report.cross_branch_contacts;
  const an::ParticleSet set = particle_set(p);
  const auto contacts = p.particle_contacts();
  row.contacts = contacts.size();
  const auto [lo, hi] = std::minmax_element(set.diameter.begin(), set.diameter.end());
  row.d_min = *lo;
  row.d_max = *hi;
  for (double d : set.diameter) {
    row.n_d_min += d <= row.d_min * (1 + size_tolerance) ? 1 : 0;
    row.n_d_max += d >= row.d_max * (1 - size_tolerance) ? 1 : 0;
  }
  row.distinct_sizes = an::distinct_sizes(set, size_tolerance);
  const an::Volumetrics vol = an::volumetrics(set, enclosing_volume(p));
  row.porosity = vol.porosity;
  row.v_solid = vol.v_solid;
  const an::SmallestParticles smallest = an::smallest_particles(set, contacts, size_tolerance);
  row.v_sm = smallest.v_sm;
  row.v_sm_star = smallest.v_sm_star;
  row.n_smallest = smallest.count;
  const an::CriterionVolume z5 = an::low_coordination_particles(set, contacts, 5);
  row.n_z_le_5 = z5.count;
  row.v_z_le_5_star = z5.volume_star;
  row.v_phys_smallest_star = an::physically_smallest_class(set, size_tolerance).volume_star;
  return row;
}

void print_row(const GenerationRow& r) {
  fmt::print("  iteration {:2d}: {:>9} spheres (+{:>8}), d_min {:.6g} x{}, n = {:.5f}, "
             "V_sm* = {:.4g}, {} contacts  [{:.2f} s]\n",
             r.iteration, r.spheres, r.new_spheres, r.d_min, r.n_d_min, r.porosity, r.v_sm_star,
             r.contacts, r.wall_s);
  std::fflush(stdout);
}

double peak_memory_mib() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) == 0) {
      return std::stod(line.substr(6)) / 1024.0;  // kB
    }
  }
  return 0;
}

double available_memory_bytes() {
  std::ifstream meminfo("/proc/meminfo");
  std::string key;
  double kb = 0;
  std::string unit;
  while (meminfo >> key >> kb >> unit) {
    if (key == "MemAvailable:") {
      return kb * 1024.0;
    }
  }
  return 0;
}

template <class Fn>
void write_buffered(const std::filesystem::path& path, Fn&& fill) {
  io::write_file_atomically(path, [&](std::ostream& out) {
    fmt::memory_buffer buffer;
    fill(buffer, [&] {
      out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
      buffer.clear();
    });
    out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
  });
}

void write_spheres_csv(const std::filesystem::path& path, const pk::ApollonianPacking& p) {
  write_buffered(path, [&](fmt::memory_buffer& b, auto&& flush) {
    fmt::format_to(std::back_inserter(b), "id,x,y,z,r,iteration\n");
    for (std::size_t i = 1; i < p.radius.size(); ++i) {
      fmt::format_to(std::back_inserter(b), "{},{},{},{},{},{}\n", i - 1, p.x[i], p.y[i], p.z[i],
                     p.radius[i], p.generation[i]);
      if (b.size() > (1 << 20)) {
        flush();
      }
    }
  });
}

void write_contacts_csv(const std::filesystem::path& path,
                        const std::vector<an::ContactPair>& contacts) {
  write_buffered(path, [&](fmt::memory_buffer& b, auto&& flush) {
    fmt::format_to(std::back_inserter(b), "i,j\n");
    for (const auto& [i, j] : contacts) {
      fmt::format_to(std::back_inserter(b), "{},{}\n", i, j);
      if (b.size() > (1 << 20)) {
        flush();
      }
    }
  });
}

void write_iterations_csv(const std::filesystem::path& path, const std::vector<GenerationRow>& rows) {
  write_buffered(path, [&](fmt::memory_buffer& b, auto&&) {
    fmt::format_to(std::back_inserter(b),
                   "iteration,spheres,new_spheres,d_min,n_d_min,d_max,n_d_max,distinct_sizes,"
                   "porosity,v_solid,v_sm,v_sm_star,n_smallest,contacts,n_z_le_5,v_z_le_5_star,"
                   "v_phys_smallest_star,wall_s,voids,duplicates,cross_branch_contacts\n");
    for (const auto& r : rows) {
      fmt::format_to(std::back_inserter(b), "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.4f},{},{},{}\n",
                     r.iteration, r.spheres, r.new_spheres, r.d_min, r.n_d_min, r.d_max, r.n_d_max,
                     r.distinct_sizes, r.porosity, r.v_solid, r.v_sm, r.v_sm_star, r.n_smallest,
                     r.contacts, r.n_z_le_5, r.v_z_le_5_star, r.v_phys_smallest_star, r.wall_s,
                     r.voids, r.duplicates, r.cross_branch_contacts);
    }
  });
}

void write_psd_csv(const std::filesystem::path& path, const std::vector<an::PsdRow>& psd) {
  write_buffered(path, [&](fmt::memory_buffer& b, auto&&) {
    fmt::format_to(std::back_inserter(b), "diameter,count,percent_finer,number_larger\n");
    for (const auto& r : psd) {
      fmt::format_to(std::back_inserter(b), "{},{},{},{}\n", r.diameter, r.count, r.percent_finer,
                     r.number_larger);
    }
  });
}

void validate(const ApollonianOptions& o) {
  const int schedules = (o.iterations ? 1 : 0) + (o.word_length ? 1 : 0) + (o.min_radius ? 1 : 0);
  if (schedules > 1) {
    throw InputError("command line", "--iterations/--word-length/--min-radius", "several given",
                     "exactly one stopping rule");
  }
  if (o.iterations && (*o.iterations < 0 || *o.iterations > 14)) {
    throw InputError("command line", "--iterations", std::to_string(*o.iterations),
                     "an integer from 0 to 14");
  }
  if (o.word_length && (*o.word_length < 0 || *o.word_length > 16)) {
    throw InputError("command line", "--word-length", std::to_string(*o.word_length),
                     "an integer from 0 to 16");
  }
  if (o.min_radius && !(*o.min_radius > 0 && *o.min_radius < 1)) {
    throw InputError("command line", "--min-radius", fmt::format("{}", *o.min_radius),
                     "a radius in (0, 1) in units of the initial spheres' radius");
  }
  if (!(o.tangency_tolerance > 0 && o.tangency_tolerance <= 1e-3)) {
    throw InputError("command line", "--tangency-tolerance", fmt::format("{}", o.tangency_tolerance),
                     "a relative tolerance in (0, 1e-3]");
  }
  if (!(o.size_tolerance >= 0 && o.size_tolerance <= 1e-2)) {
    throw InputError("command line", "--size-tolerance", fmt::format("{}", o.size_tolerance),
                     "a relative tolerance in [0, 1e-2]");
  }
  if (o.threads < 0 || o.threads > 256) {
    throw InputError("command line", "--threads", std::to_string(o.threads),
                     "0 (all cores) to 256");
  }
}

pk::ApollonianSettings settings_from(const ApollonianOptions& o) {
  pk::ApollonianSettings s;
  if (o.word_length) {
    s.schedule = pk::ApollonianSchedule::word_length;
    s.generations = *o.word_length;
  } else if (o.min_radius) {
    s.schedule = pk::ApollonianSchedule::min_radius;
    s.min_radius = *o.min_radius;
  } else {
    s.schedule = pk::ApollonianSchedule::iterations;
    s.generations = o.iterations.value_or(9);
  }
  s.max_spheres = o.max_spheres;
  s.tangency_tolerance = o.tangency_tolerance;
  s.threads = o.threads;
  return s;
}

// Refuse before any work a run that would not fit in memory.
void check_memory(const pk::ApollonianSettings& s, const ApollonianOptions& o) {
  double particles = pk::estimated_particle_count(s);
  if (s.max_spheres > 0) {
    particles = std::min(particles, static_cast<double>(s.max_spheres));
  }
  const double need = particles * pk::estimated_bytes_per_particle();
  const double have = available_memory_bytes();
  if (have > 0 && need > 0.8 * have) {
    const std::string option = o.min_radius ? "--min-radius" : o.word_length ? "--word-length" : "--iterations";
    const std::string value = o.min_radius ? fmt::format("{}", *o.min_radius)
                              : o.word_length ? std::to_string(*o.word_length)
                                              : std::to_string(s.generations);
    throw InputError("command line", option, value,
                     fmt::format("a packing that fits in memory: this one needs an estimated "
                                 "{:.3g} spheres x {:.0f} B = {:.1f} GiB, but {:.1f} GiB are "
                                 "available (use --max-spheres to cap it)",
                                 particles, pk::estimated_bytes_per_particle(),
                                 need / (1024.0 * 1024 * 1024), have / (1024.0 * 1024 * 1024)));
  }
}

void run(const ApollonianOptions& o) {
  validate(o);
  const pk::ApollonianSettings settings = settings_from(o);
  check_memory(settings, o);
  const std::filesystem::path out = o.out;
  io::ensure_writable_directory(out, "--out");
  const auto started = std::chrono::steady_clock::now();
  auto seconds_since = [](auto t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };

  const char* schedule_name = o.word_length ? "word_length" : o.min_radius ? "min_radius" : "iterations";
  fmt::print("crushdem apollonian: schedule {}, output {}\n", schedule_name, out.string());
  std::vector<GenerationRow> rows;
  double generation_s = 0;
  double analysis_s = 0;
  const pk::ApollonianPacking packing = pk::generate_apollonian(
      settings, [&](const pk::ApollonianPacking& p, const pk::GenerationReport& report) {
        generation_s += report.wall_s;
        const auto t0 = std::chrono::steady_clock::now();
        rows.push_back(analyse_generation(p, report, o.size_tolerance));
        analysis_s += seconds_since(t0);
        print_row(rows.back());
      });
  if (packing.stopped_by == "max_spheres") {
    fmt::print("  stopped: the next generation would pass --max-spheres {}\n", o.max_spheres);
  }

  // Final-state analysis.
  const auto t_analysis = std::chrono::steady_clock::now();
  const an::ParticleSet set = particle_set(packing);
  const auto contacts = packing.particle_contacts();
  const auto psd = an::particle_size_distribution(set, o.size_tolerance);
  // Fit only where the packing is complete: below 2 * complete_above_radius
  // spheres are still missing from open voids and N(L > d) bends down.
  const double complete_above_d = 2 * packing.complete_above_radius;
  const an::FractalFit fractal = an::fit_fractal_dimension(psd, complete_above_d, 0, {});
  std::vector<double> v_sm;
  std::vector<double> porosity;
  for (const auto& r : rows) {
    if (r.iteration >= o.fit_from_iteration) {
      v_sm.push_back(r.v_sm);
      porosity.push_back(r.porosity);
    }
  }
  const an::OriginFit n_vs_vsm = an::fit_through_origin(v_sm, porosity);
  std::size_t bitwise_sizes = 0;
  {
    std::vector<double> d = set.diameter;
    std::sort(d.begin(), d.end());
    bitwise_sizes = static_cast<std::size_t>(std::unique(d.begin(), d.end()) - d.begin());
  }
  analysis_s += seconds_since(t_analysis);

  const auto t_output = std::chrono::steady_clock::now();
  write_spheres_csv(out / "spheres.csv", packing);
  write_contacts_csv(out / "contacts.csv", contacts);
  write_iterations_csv(out / "iterations.csv", rows);
  write_psd_csv(out / "psd.csv", psd);
  if (o.write_vtk) {
    const std::size_t n = packing.particle_count();
    std::vector<double> x(packing.x.begin() + 1, packing.x.end());
    std::vector<double> y(packing.y.begin() + 1, packing.y.end());
    std::vector<double> z(packing.z.begin() + 1, packing.z.end());
    io::VtuArray radius{"radius", 1, {packing.radius.begin() + 1, packing.radius.end()}, {}};
    io::VtuArray diameter{"diameter", 1, set.diameter, {}};
    io::VtuArray id{"id", 1, {}, std::vector<std::int64_t>(n)};
    io::VtuArray iteration{"iteration", 1, {}, std::vector<std::int64_t>(n)};
    io::VtuArray coordination{"coordination", 1, {}, std::vector<std::int64_t>(n)};
    const an::Coordination z_per = an::coordination(n, contacts);
    for (std::size_t i = 0; i < n; ++i) {
      id.int64[i] = static_cast<std::int64_t>(i);
      iteration.int64[i] = packing.generation[i + 1];
      coordination.int64[i] = z_per.contact_points[i];
    }
    io::write_point_cloud_vtp(out / "packing.vtp", x, y, z,
                              {radius, diameter, id, iteration, coordination});
  }
  const double output_s = seconds_since(t_output);
  const double wall_s = seconds_since(started);

  const GenerationRow& last = rows.back();
  nlohmann::json summary = {
      {"command", "apollonian"},
      {"mode", schedule_name},
      {"stopped_by", packing.stopped_by},
      {"iterations", last.iteration},
      {"spheres", packing.particle_count()},
      {"contacts", contacts.size()},
      {"enclosing_radius", packing.enclosing_radius()},
      {"v_total", enclosing_volume(packing)},
      {"v_solid", last.v_solid},
      {"porosity", last.porosity},
      {"d_min", last.d_min},
      {"n_d_min", last.n_d_min},
      {"d_max", last.d_max},
      {"n_d_max", last.n_d_max},
      {"distinct_sizes", last.distinct_sizes},
      {"complete_above_d", complete_above_d},
      {"distinct_sizes_bitwise", bitwise_sizes},
      {"size_tolerance", o.size_tolerance},
      {"tangency_tolerance", o.tangency_tolerance},
      {"smallest", {{"count", last.n_smallest}, {"v_sm", last.v_sm}, {"v_sm_star", last.v_sm_star}}},
      {"fractal_fit",
       {{"dimension", fractal.dimension},
        {"dimension_stderr", fractal.dimension_stderr},
        {"r2", fractal.r2},
        {"d_lo", fractal.d_lo},
        {"d_hi", fractal.d_hi},
        {"decades", fractal.decades},
        {"points", fractal.points}}},
      {"porosity_vs_v_sm_fit",
       {{"slope", n_vs_vsm.slope},
        {"r2", n_vs_vsm.r2},
        {"points", n_vs_vsm.points},
        {"from_iteration", o.fit_from_iteration}}},
      {"generation_s", generation_s},
      {"analysis_s", analysis_s},
      {"output_s", output_s},
      {"wall_s", wall_s},
      {"spheres_per_s", generation_s > 0 ? static_cast<double>(packing.particle_count()) / generation_s : 0.0},
      {"peak_memory_mib", peak_memory_mib()},
      {"threads", o.threads},
  };
  // NaN is not JSON: an undefined fit (too few points) is written as null.
  for (auto* fit : {&summary["fractal_fit"], &summary["porosity_vs_v_sm_fit"]}) {
    for (auto& [key, value] : fit->items()) {
      if (value.is_number_float() && !std::isfinite(value.get<double>())) {
        value = nullptr;
      }
    }
  }
  io::write_file_atomically(out / "summary.json",
                            [&](std::ostream& s) { s << summary.dump(2) << '\n'; });
  fmt::print("  {} spheres, {} contacts; D = {:.4f} over {:.2f} decades (R^2 {:.4f}); "
             "n = {:.4g} V_sm (R^2 {:.4f})\n",
             packing.particle_count(), contacts.size(), fractal.dimension, fractal.decades,
             fractal.r2, n_vs_vsm.slope, n_vs_vsm.r2);
  fmt::print("  generation {:.2f} s ({:.3g} spheres/s), analysis {:.2f} s, output {:.2f} s, "
             "peak memory {:.0f} MiB\n",
             generation_s, summary["spheres_per_s"].get<double>(), analysis_s, output_s,
             peak_memory_mib());
}

}  // namespace

void register_apollonian(CLI::App& app) {
  auto options = std::make_shared<ApollonianOptions>();
  CLI::App* cmd = app.add_subcommand(
      "apollonian",
      "Generate a 3D Apollonian sphere packing inside the enclosing sphere of four unit\n"
      "spheres (the paper's Section 4.3), with its exact contact graph, and analyse it.\n"
      "Stopping rule (one of; default --iterations 9, the paper's packing of 473,039 spheres):\n"
      "  --iterations N   each iteration fills every void present at its start\n"
      "  --word-length L  each Descartes configuration reflected once, words up to length L\n"
      "  --min-radius r   every sphere with radius >= r (unit spheres have r = 1)\n"
      "Writes to --out DIR: spheres.csv (id,x,y,z,r,iteration), contacts.csv (i,j),\n"
      "packing.vtp (ParaView: Glyph filter, Sphere, scale by 'diameter'), iterations.csv,\n"
      "psd.csv and summary.json. Then `crushdem report DIR` writes the report.");
  cmd->add_option("--iterations", options->iterations, "Number of iterations (0-14)");
  cmd->add_option("--word-length", options->word_length, "Maximum reflection word length (0-16)");
  cmd->add_option("--min-radius", options->min_radius,
                  "Keep every sphere with radius >= r, in unit-sphere radii, 0 < r < 1");
  cmd->add_option("--max-spheres", options->max_spheres,
                  "Cap on spheres: a generation that would pass it is not started (0 = none)");
  cmd->add_option("--out", options->out, "Output directory (created if missing)")->required();
  cmd->add_option("--threads", options->threads, "OpenMP threads (0 = all cores)");
  cmd->add_option("--tangency-tolerance", options->tangency_tolerance,
                  "Relative gap (to the smaller radius) below which two spheres touch")
      ->capture_default_str();
  cmd->add_option("--size-tolerance", options->size_tolerance,
                  "Relative difference below which two diameters are the same size")
      ->capture_default_str();
  cmd->add_option("--fit-from-iteration", options->fit_from_iteration,
                  "First iteration used in the n = c V_sm fit (the paper: the first 2 have too few spheres)")
      ->capture_default_str();
  cmd->add_flag("!--no-vtk", options->write_vtk, "Do not write packing.vtp");
  cmd->callback([options] { run(*options); });
}

}  // namespace crushdem::cli
