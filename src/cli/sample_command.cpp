// `crushdem sample`: a random sample of spheres or clumps without overlap in a
// box or a vertical cylinder (crushdem::packing::random_sample, docs/samples.md),
// written as the particle CSV that `crushdem run` reads: x,y,z,r for spheres
// (every shape a single sphere), shape,x,y,z,d,qw,qx,qy,qz for clumps.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "crushdem/core/error.hpp"
#include "crushdem/core/quaternion.hpp"
#include "crushdem/geometry/shape_template.hpp"
#include "crushdem/io/atomic_file.hpp"
#include "crushdem/packing/random_sample.hpp"

namespace crushdem::cli {

namespace {

struct SampleOptions {
  std::vector<std::string> shapes;
  std::vector<double> fractions;
  std::size_t count = 0;
  double d = 0;
  double d_min = 0;
  double d_max = 0;
  std::vector<double> box;       // lo.x lo.y lo.z hi.x hi.y hi.z
  std::vector<double> cylinder;  // radius height [z_lo]
  double min_gap = 0;
  std::uint64_t seed = 1;
  std::size_t max_attempts = 100000;
  std::string wall_fit = "sub_spheres";
  std::string out;
};

void run(const SampleOptions& o) {
  if (o.shapes.empty()) {
    throw InputError("command line", "--shape", "(none)", "at least one shape file (examples/shapes/*.toml)");
  }
  std::vector<geometry::ShapeTemplate> templates;
  for (const auto& file : o.shapes) {
    if (!std::filesystem::is_regular_file(file)) {
      throw InputError("command line", "--shape", file, "an existing shape file (docs/shapes.md)");
    }
    templates.push_back(geometry::load_shape_template(file));
  }
  packing::RandomSampleSettings s;
  s.count = o.count;
  if (o.d > 0 && (o.d_min > 0 || o.d_max > 0)) {
    throw InputError("command line", "--d", fmt::format("{}", o.d), "either --d or --d-min/--d-max");
  }
  s.d_min = o.d > 0 ? o.d : o.d_min;
  s.d_max = o.d > 0 ? o.d : o.d_max;
  s.shape_fractions = o.fractions;
  s.min_gap_fraction = o.min_gap;
  s.seed = o.seed;
  s.max_attempts_per_body = o.max_attempts;
  if (o.wall_fit == "sub_spheres") {
    s.wall_fit = packing::WallFit::sub_spheres;
  } else if (o.wall_fit == "any_orientation") {
    s.wall_fit = packing::WallFit::any_orientation;
  } else {
    throw InputError("command line", "--wall-fit", o.wall_fit, "sub_spheres or any_orientation");
  }
  if (!o.box.empty() == !o.cylinder.empty()) {
    throw InputError("command line", "--box/--cylinder", "", "exactly one of the two regions");
  }
  if (!o.box.empty()) {
    if (o.box.size() != 6) {
      throw InputError("command line", "--box", fmt::format("{} numbers", o.box.size()),
                       "6 numbers lo.x lo.y lo.z hi.x hi.y hi.z [m]");
    }
    s.region = packing::BoxRegion{{o.box[0], o.box[1], o.box[2]}, {o.box[3], o.box[4], o.box[5]}};
  } else {
    if (o.cylinder.size() != 2 && o.cylinder.size() != 3) {
      throw InputError("command line", "--cylinder", fmt::format("{} numbers", o.cylinder.size()),
                       "RADIUS HEIGHT [Z_LO] [m] (axis along z through x = y = 0)");
    }
    const double z_lo = o.cylinder.size() == 3 ? o.cylinder[2] : 0.0;
    s.region = packing::CylinderRegion{0, 0, o.cylinder[0], z_lo, z_lo + o.cylinder[1]};
  }
  const auto bodies = packing::random_sample(templates, s, "command line");
  bool spheres = true;
  for (const auto& t : templates) {
    spheres = spheres && t.spheres().size() == 1;
  }
  io::write_file_atomically(o.out, [&](std::ostream& out) {
    out << (spheres ? "x,y,z,r\n" : "shape,x,y,z,d,qw,qx,qy,qz\n");
    for (const auto& b : bodies) {
      const auto& t = templates[b.shape];
      if (spheres) {
        const auto world = packing::world_spheres(t, b);
        out << fmt::format("{:.15e},{:.15e},{:.15e},{:.15e}\n", world[0].centre.x, world[0].centre.y,
                           world[0].centre.z, world[0].radius);
        continue;
      }
      // The CSV's quaternion rotates the shape file's frame into the world:
      // q_file = q_body * (body -> template)^-1.
      const auto& axes = t.principal_axes();
      const geometry::Matrix3 body_to_template = {{{axes[0].x, axes[1].x, axes[2].x},
                                                   {axes[0].y, axes[1].y, axes[2].y},
                                                   {axes[0].z, axes[1].z, axes[2].z}}};
      const Quaternion q = (b.orientation * quaternion_from_matrix(body_to_template).conjugate()).normalized();
      out << fmt::format("{},{:.15e},{:.15e},{:.15e},{:.15e},{:.17g},{:.17g},{:.17g},{:.17g}\n", b.shape,
                         b.position.x, b.position.y, b.position.z, b.diameter, q.w, q.x, q.y, q.z);
    }
  });
  std::cout << fmt::format("{} {} in {}: solid fraction {:.4f} -> {}\n", bodies.size(),
                           spheres ? "spheres" : "clumps", o.box.empty() ? "a cylinder" : "a box",
                           packing::solid_fraction(templates, bodies, s.region), o.out);
}

}  // namespace

void register_sample(CLI::App& app) {
  auto o = std::make_shared<SampleOptions>();
  CLI::App* cmd = app.add_subcommand(
      "sample",
      "Place spheres or clumps at random positions and orientations without overlap in a box\n"
      "or a vertical cylinder (random sequential addition, largest first; docs/samples.md) and\n"
      "write the particle CSV of `crushdem run`: x,y,z,r when every shape is one sphere\n"
      "(particles.file), else shape,x,y,z,d,qw,qx,qy,qz (particles.clump_file; shape = index\n"
      "of --shape in order). Example: crushdem sample --shape examples/shapes/C.toml\n"
      "--count 800 --d 2e-3 --cylinder 0.0075 0.03 --out clumps.csv");
  cmd->add_option("--shape", o->shapes, "Shape file(s), repeatable (examples/shapes/*.toml)")->required();
  cmd->add_option("--fractions", o->fractions, "Number fraction of each shape (default: all the first)");
  cmd->add_option("--count", o->count, "Number of bodies")->required();
  cmd->add_option("--d", o->d, "Equivalent diameter d_e [m] (uniform size)");
  cmd->add_option("--d-min", o->d_min, "Smallest d_e [m] (uniform in [d-min, d-max])");
  cmd->add_option("--d-max", o->d_max, "Largest d_e [m]");
  cmd->add_option("--box", o->box, "Box lo.x lo.y lo.z hi.x hi.y hi.z [m]")->expected(6);
  cmd->add_option("--cylinder", o->cylinder, "Cylinder RADIUS HEIGHT [Z_LO] [m], axis z")->expected(2, 3);
  cmd->add_option("--min-gap", o->min_gap, "Minimum gap between sub-spheres, fraction of the smaller radius");
  cmd->add_option("--seed", o->seed, "Random seed (default 1)");
  cmd->add_option("--max-attempts", o->max_attempts, "Tries per body before giving up (default 100000)");
  cmd->add_option("--wall-fit", o->wall_fit, "sub_spheres (default) or any_orientation");
  cmd->add_option("--out", o->out, "Output CSV")->required();
  cmd->callback([o] { run(*o); });
}

}  // namespace crushdem::cli
