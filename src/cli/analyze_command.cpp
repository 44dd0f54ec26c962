// `crushdem analyze`: the paper's packing analysis (DESIGN.md section 4) of a
// sphere set and its contact list — volumetrics, coordination, the smallest
// particles (Z_sm <= Z_bg) and the older criteria, the PSD and the fractal
// dimension — written as summary.json, psd.csv and particles.csv.
//
// Order of work (STYLE.md point 11): options are checked, both files are read
// and validated whole (every id resolved), and only then is the output
// directory created and anything computed or written. A bad input therefore
// leaves no output files behind.
#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <ostream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "commands.hpp"
#include "crushdem/analysis/packing_analysis.hpp"
#include "crushdem/core/error.hpp"
#include "crushdem/io/atomic_file.hpp"
#include "crushdem/io/csv.hpp"

namespace crushdem::cli {

namespace {

struct AnalyzeOptions {
  std::filesystem::path spheres;
  std::filesystem::path contacts;
  std::filesystem::path out;
  std::string container;         // "sphere:R", "cylinder:R,H" or "box:LX,LY,LZ"
  double container_volume = 0;   // V_T [length^3], instead of --container
  double size_tolerance = 1e-9;  // relative tolerance for "equal diameters" [-]
  double fractal_d_lo = 0;       // fractal range [length], when given
  double fractal_d_hi = 0;
  // Which of the optional numbers were given (a sentinel value could be typed).
  bool container_volume_given = false;
  bool fractal_d_lo_given = false;
  bool fractal_d_hi_given = false;
};

struct Container {
  std::string description;  // as given, for the summary
  double volume = 0;        // V_T [length^3]
};

constexpr const char* container_allowed =
    "sphere:R, cylinder:R,H or box:LX,LY,LZ with finite lengths > 0 (e.g. sphere:2.2247)";

Container parse_container(const std::string& text) {
  const std::size_t colon = text.find(':');
  const std::string kind = text.substr(0, colon);
  std::vector<double> sizes;
  if (colon != std::string::npos) {
    std::size_t start = colon + 1;
    for (;;) {
      const std::size_t comma = text.find(',', start);
      const std::string field =
          text.substr(start, comma == std::string::npos ? comma : comma - start);
      std::size_t used = 0;
      double value = 0;
      try {
        value = std::stod(field, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || used != field.size() || !std::isfinite(value) || !(value > 0)) {
        throw InputError("command line", "--container", text, container_allowed);
      }
      sizes.push_back(value);
      if (comma == std::string::npos) {
        break;
      }
      start = comma + 1;
    }
  }
  const std::size_t wanted = kind == "sphere" ? 1 : kind == "cylinder" ? 2 : kind == "box" ? 3 : 0;
  if (wanted == 0 || sizes.size() != wanted) {
    throw InputError("command line", "--container", text, container_allowed);
  }
  Container container;
  container.description = text;
  if (kind == "sphere") {
    container.volume = 4.0 / 3.0 * std::numbers::pi * std::pow(sizes[0], 3);
  } else if (kind == "cylinder") {
    container.volume = std::numbers::pi * sizes[0] * sizes[0] * sizes[1];
  } else {
    container.volume = sizes[0] * sizes[1] * sizes[2];
  }
  return container;
}

Container container_from(const AnalyzeOptions& options) {
  const bool has_kind = !options.container.empty();
  const bool has_volume = options.container_volume_given;
  if (has_kind == has_volume) {
    throw InputError("command line", "--container / --container-volume",
                     has_kind ? "both given" : "neither given",
                     "exactly one of --container KIND:DIMS or --container-volume V");
  }
  if (has_kind) {
    return parse_container(options.container);
  }
  if (!std::isfinite(options.container_volume) || !(options.container_volume > 0)) {
    throw InputError("command line", "--container-volume",
                     fmt::format("{}", options.container_volume), "a finite volume > 0");
  }
  return {fmt::format("volume:{}", options.container_volume), options.container_volume};
}

void check_numeric_options(const AnalyzeOptions& options) {
  if (!(options.size_tolerance >= 0 && options.size_tolerance <= 0.1)) {
    throw InputError("command line", "--size-tolerance", fmt::format("{}", options.size_tolerance),
                     "a relative tolerance in [0, 0.1]");
  }
  for (const auto& [name, given, value] :
       {std::tuple{"--fractal-d-lo", options.fractal_d_lo_given, options.fractal_d_lo},
        std::tuple{"--fractal-d-hi", options.fractal_d_hi_given, options.fractal_d_hi}}) {
    if (given && !(std::isfinite(value) && value > 0)) {
      throw InputError("command line", name, fmt::format("{}", value), "a finite diameter > 0");
    }
  }
  if (options.fractal_d_lo_given && options.fractal_d_hi_given &&
      !(options.fractal_d_lo < options.fractal_d_hi)) {
    throw InputError("command line", "--fractal-d-lo", fmt::format("{}", options.fractal_d_lo),
                     fmt::format("a diameter below --fractal-d-hi = {}", options.fractal_d_hi));
  }
}

// The sphere set as read: ids (given or row numbers) and the particle set.
struct SphereInput {
  std::vector<std::uint64_t> id;
  analysis::ParticleSet particles;
};

SphereInput read_spheres(const std::filesystem::path& path) {
  using io::CsvValue;
  const io::CsvTable table = io::read_csv(path, {{"id", CsvValue::non_negative_integer, false},
                                                 {"x", CsvValue::finite, true},
                                                 {"y", CsvValue::finite, true},
                                                 {"z", CsvValue::finite, true},
                                                 {"r", CsvValue::positive, true}});
  if (table.rows() >= std::numeric_limits<std::uint32_t>::max()) {
    throw InputError(path.string(), "rows", std::to_string(table.rows()),
                     "fewer than 2^32 spheres");
  }
  SphereInput input;
  const auto& radius = table.column("r");
  input.id.resize(table.rows());
  for (std::size_t row = 0; row < table.rows(); ++row) {
    input.id[row] = table.has("id") ? static_cast<std::uint64_t>(table.column("id")[row]) : row;
    const double r = radius[row];
    input.particles.diameter.push_back(2.0 * r);
    input.particles.volume.push_back(4.0 / 3.0 * std::numbers::pi * r * r * r);
  }
  if (table.has("id")) {
    // Ids must be unique to map contacts; report the later of two equal ids.
    std::vector<std::pair<std::uint64_t, std::uint32_t>> sorted(table.rows());
    for (std::size_t row = 0; row < table.rows(); ++row) {
      sorted[row] = {input.id[row], static_cast<std::uint32_t>(row)};
    }
    std::sort(sorted.begin(), sorted.end());
    for (std::size_t k = 1; k < sorted.size(); ++k) {
      if (sorted[k].first == sorted[k - 1].first) {
        throw InputError(
            table.where(sorted[k].second), "column id", std::to_string(sorted[k].first),
            "each id once (also on line " + std::to_string(table.line[sorted[k - 1].second]) + ")");
      }
    }
  }
  return input;
}

// Contacts as index pairs into the sphere set. With an id column in the sphere
// file, i and j are ids; without one, they are 0-based row numbers.
std::vector<analysis::ContactPair> read_contacts(const std::filesystem::path& path,
                                                 const std::filesystem::path& spheres_path,
                                                 const SphereInput& spheres) {
  using io::CsvValue;
  const io::CsvTable table = io::read_csv(path, {{"i", CsvValue::non_negative_integer, true},
                                                 {"j", CsvValue::non_negative_integer, true}});
  std::vector<std::pair<std::uint64_t, std::uint32_t>> index_of_id(spheres.id.size());
  for (std::size_t row = 0; row < spheres.id.size(); ++row) {
    index_of_id[row] = {spheres.id[row], static_cast<std::uint32_t>(row)};
  }
  std::sort(index_of_id.begin(), index_of_id.end());
  auto resolve = [&](double value, std::size_t row, const char* column) {
    const auto id = static_cast<std::uint64_t>(value);
    const auto it =
        std::lower_bound(index_of_id.begin(), index_of_id.end(), std::pair{id, std::uint32_t{0}});
    if (it == index_of_id.end() || it->first != id) {
      throw InputError(table.where(row), std::string("column ") + column, std::to_string(id),
                       "an id of a sphere in " + spheres_path.string());
    }
    return it->second;
  };
  const auto& i = table.column("i");
  const auto& j = table.column("j");
  std::vector<analysis::ContactPair> contacts(table.rows());
  for (std::size_t row = 0; row < table.rows(); ++row) {
    contacts[row] = {resolve(i[row], row, "i"), resolve(j[row], row, "j")};
    if (contacts[row].first == contacts[row].second) {
      throw InputError(table.where(row), "column j", fmt::format("{}", j[row]),
                       "a sphere other than i (no self-contacts)");
    }
  }
  return contacts;
}

nlohmann::json criterion_json(std::size_t count, double volume, double volume_star) {
  return {{"count", count}, {"v_sm", volume}, {"v_sm_star", volume_star}};
}

void run_analyze(const AnalyzeOptions& options) {
  // 1. Validate everything before any work.
  check_numeric_options(options);
  const Container container = container_from(options);
  const SphereInput spheres = read_spheres(options.spheres);
  const auto contacts = read_contacts(options.contacts, options.spheres, spheres);
  io::ensure_writable_directory(options.out, "--out");

  // 2. Analyse.
  const auto& particles = spheres.particles;
  const double tol = options.size_tolerance;
  const analysis::Volumetrics volume = analysis::volumetrics(particles, container.volume);
  const analysis::Coordination z = analysis::coordination(particles.size(), contacts);
  const analysis::SmallestParticles smallest =
      analysis::smallest_particles(particles, contacts, tol);
  const analysis::CriterionVolume z_le_5 =
      analysis::low_coordination_particles(particles, contacts, 5);
  const analysis::CriterionVolume finest = analysis::physically_smallest_class(particles, tol);
  const auto psd = analysis::particle_size_distribution(particles, tol);
  const analysis::FractalFit fractal = analysis::fit_fractal_dimension(
      psd, options.fractal_d_lo_given ? options.fractal_d_lo : 0.0,
      options.fractal_d_hi_given ? options.fractal_d_hi : 0.0, analysis::FractalRangeRule{});

  // 3. Write: the tables first and summary.json last, so a summary on disk
  // means the whole analysis is there.
  io::write_file_atomically(options.out / "particles.csv", [&](std::ostream& out) {
    fmt::memory_buffer buffer;
    fmt::format_to(std::back_inserter(buffer),
                   "id,d,contact_points,distinct_neighbours,z_smaller,z_bigger,is_smallest\n");
    for (std::size_t p = 0; p < particles.size(); ++p) {
      fmt::format_to(std::back_inserter(buffer), "{},{},{},{},{},{},{}\n", spheres.id[p],
                     particles.diameter[p], z.contact_points[p], z.distinct_neighbours[p],
                     smallest.z_smaller[p], smallest.z_bigger[p], smallest.is_smallest[p] ? 1 : 0);
    }
    out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
  });
  io::write_file_atomically(options.out / "psd.csv", [&](std::ostream& out) {
    fmt::memory_buffer buffer;
    fmt::format_to(std::back_inserter(buffer), "diameter,count,percent_finer,number_larger\n");
    for (const auto& row : psd) {
      fmt::format_to(std::back_inserter(buffer), "{},{},{},{}\n", row.diameter, row.count,
                     row.percent_finer, row.number_larger);
    }
    out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
  });
  const nlohmann::json summary = {
      {"inputs",
       {{"spheres", options.spheres.string()},
        {"contacts", options.contacts.string()},
        {"container", container.description},
        {"size_tolerance", tol}}},
      {"particles", particles.size()},
      {"contacts", contacts.size()},
      {"v_solid", volume.v_solid},
      {"v_total", volume.v_total},
      {"v_voids", volume.v_voids},
      {"voids_ratio", volume.voids_ratio},
      {"porosity", volume.porosity},
      {"mean_coordination", z.mean_contact_points},
      {"mean_distinct_neighbours", z.mean_distinct_neighbours},
      {"distinct_sizes", psd.size()},
      {"smallest", criterion_json(smallest.count, smallest.v_sm, smallest.v_sm_star)},
      {"z_le_5", criterion_json(z_le_5.count, z_le_5.volume, z_le_5.volume_star)},
      {"physically_smallest", criterion_json(finest.count, finest.volume, finest.volume_star)},
      {"fractal_fit",
       {{"dimension", fractal.dimension},
        {"dimension_stderr", fractal.dimension_stderr},
        {"r2", fractal.r2},
        {"d_lo", fractal.d_lo},
        {"d_hi", fractal.d_hi},
        {"decades", fractal.decades},
        {"bend_decades", fractal.bend_decades},
        {"points", fractal.points},
        {"d_lo_automatic", fractal.d_lo_automatic},
        {"d_hi_automatic", fractal.d_hi_automatic}}},
  };
  io::write_file_atomically(options.out / "summary.json",
                            [&](std::ostream& out) { out << summary.dump(2) << '\n'; });

  // 4. A short human summary.
  fmt::print("particles {}  contacts {}  distinct sizes {}\n", particles.size(), contacts.size(),
             psd.size());
  fmt::print("V_S {:.6g}  V_T {:.6g}  V_V {:.6g}  e {:.6g}  n {:.6g}\n", volume.v_solid,
             volume.v_total, volume.v_voids, volume.voids_ratio, volume.porosity);
  fmt::print("mean coordination {:.4f} contact points, {:.4f} distinct neighbours\n",
             z.mean_contact_points, z.mean_distinct_neighbours);
  fmt::print("smallest particles (Z_sm <= Z_bg): {}  V_sm {:.6g}  V_sm* {:.6g}\n", smallest.count,
             smallest.v_sm, smallest.v_sm_star);
  fmt::print("Z <= 5: {}  V* {:.6g};  physically smallest class: {}  V* {:.6g}\n", z_le_5.count,
             z_le_5.volume_star, finest.count, finest.volume_star);
  const char* range = fractal.d_lo_automatic || fractal.d_hi_automatic ? "automatic" : "given";
  if (fractal.points >= 2) {
    fmt::print(
        "fractal dimension D {:.4f} +- {:.4f}  R^2 {:.5f}  over d {:.4g} .. {:.4g} "
        "({:.2f} decades, {} sizes, bend {:.3f}, range {})\n",
        fractal.dimension, fractal.dimension_stderr, fractal.r2, fractal.d_lo, fractal.d_hi,
        fractal.decades, fractal.points, fractal.bend_decades, range);
  } else {
    fmt::print("fractal dimension: not fitted ({} size(s) in the {} range; at least 2 needed)\n",
               fractal.points, range);
  }
  if (volume.v_voids < 0) {
    fmt::print(stderr,
               "crushdem: warning: the container ({}) is smaller than the solids (V_S = {:.6g}); "
               "check --container\n",
               container.description, volume.v_solid);
  }
  fmt::print("wrote {}/{{summary.json, psd.csv, particles.csv}}\n", options.out.string());
}

constexpr const char* help_footer = R"(FILES
  --spheres: CSV with a header line; columns x,y,z,r (required; r > 0) and
    id (optional, a unique non-negative integer). Other columns (e.g. the
    Apollonian generator's `iteration`) are ignored. Lengths in any one unit;
    every output length and volume is in that unit.
  --contacts: CSV with columns i,j. With an id column in the sphere file, i and
    j are ids; without one, 0-based row numbers of the sphere file. Each row is
    one contact point between two particles (list a pair several times for
    several points). Wall / enclosing-sphere contacts must not be listed.
  Blank lines and lines starting with '#' are skipped. Any malformed field
  stops the command before any output, naming the file, line and column.

CONTAINER (V_T)
  --container sphere:R        enclosing sphere of radius R (Apollonian packings)
  --container cylinder:R,H    cylinder of radius R and height H
  --container box:LX,LY,LZ    rectangular box
  --container-volume V        any other container, by its volume

OUTPUT (in --out DIR)
  summary.json   V_S, V_T, V_V, e, n, mean coordination, smallest particles
                 (Z_sm <= Z_bg), Z <= 5 and physically smallest class (count,
                 v_sm, v_sm_star), fractal_fit (dimension, r2, range, decades)
  psd.csv        diameter,count,percent_finer,number_larger per distinct size
  particles.csv  id,d,contact_points,distinct_neighbours,z_smaller,z_bigger,is_smallest

EXAMPLE
  crushdem analyze --spheres packing/spheres.csv --contacts packing/contacts.csv \
      --container sphere:2.224744871391589 --out analysis

Definitions and the automatic fractal range rule: docs/analysis.md.)";

}  // namespace

void register_analyze(CLI::App& app) {
  auto options = std::make_shared<AnalyzeOptions>();
  CLI::App* sub = app.add_subcommand(
      "analyze",
      "Packing analysis of a sphere set and its contacts: voids ratio and porosity, coordination, "
      "the smallest particles (Z_sm <= Z_bg, de Bono & McDowell) and V_sm*, PSD and fractal "
      "dimension.");
  sub->add_option("--spheres", options->spheres, "sphere table (CSV: [id,]x,y,z,r)")->required();
  sub->add_option("--contacts", options->contacts, "contact table (CSV: i,j)")->required();
  sub->add_option("--out", options->out, "output directory (created if needed)")->required();
  sub->add_option("--container", options->container,
                  "container giving V_T: sphere:R | cylinder:R,H | box:LX,LY,LZ");
  CLI::Option* volume = sub->add_option("--container-volume", options->container_volume,
                                        "container volume V_T [length^3], instead of --container");
  sub->add_option("--size-tolerance", options->size_tolerance,
                  "relative tolerance below which two diameters are the same size")
      ->capture_default_str();
  CLI::Option* d_lo =
      sub->add_option("--fractal-d-lo", options->fractal_d_lo,
                      "smallest diameter of the fractal fit (default: automatic rule)");
  CLI::Option* d_hi =
      sub->add_option("--fractal-d-hi", options->fractal_d_hi,
                      "largest diameter of the fractal fit (default: automatic rule)");
  sub->footer(help_footer);
  sub->callback([options, volume, d_lo, d_hi]() {
    options->container_volume_given = volume->count() > 0;
    options->fractal_d_lo_given = d_lo->count() > 0;
    options->fractal_d_hi_given = d_hi->count() > 0;
    run_analyze(*options);
  });
}

}  // namespace crushdem::cli
