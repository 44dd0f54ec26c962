#include "crushdem/experiment/diagnostics.hpp"

#include "crushdem/experiment/contact_forces.hpp"
#include "crushdem/experiment/crushing.hpp"

#include "crushdem/io/vtu.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "crushdem/contact/contact_law.hpp"
#include "crushdem/contact/contact_store.hpp"
#include "crushdem/core/error.hpp"
#include "crushdem/engine/simulation.hpp"
#include "crushdem/state/particle_store.hpp"

namespace crushdem::experiment {

EscapeBox make_escape_box(const state::ParticleStore& p, double factor) {
  Vec3 lo{HUGE_VAL, HUGE_VAL, HUGE_VAL};
  Vec3 hi{-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
  double r_max = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    lo = {std::min(lo.x, p.x[i]), std::min(lo.y, p.y[i]), std::min(lo.z, p.z[i])};
    hi = {std::max(hi.x, p.x[i]), std::max(hi.y, p.y[i]), std::max(hi.z, p.z[i])};
    r_max = std::max(r_max, p.radius[i]);
  }
  if (p.empty()) {
    return {{-HUGE_VAL, -HUGE_VAL, -HUGE_VAL}, {HUGE_VAL, HUGE_VAL, HUGE_VAL}};
  }
  const double half =
      std::max({0.5 * (hi.x - lo.x), 0.5 * (hi.y - lo.y), 0.5 * (hi.z - lo.z), 2 * r_max});
  const Vec3 centre = 0.5 * (lo + hi);
  const Vec3 reach{factor * half, factor * half, factor * half};
  return {centre - reach, centre + reach};
}

Diagnostics::Diagnostics(const engine::Simulation& sim)
    : kernel_(contact::make_contact_kernel(sim.settings().contact)) {}

Diagnostics::~Diagnostics() = default;

StateDiagnostics Diagnostics::measure(const engine::Simulation& sim) const {
  StateDiagnostics d;
  const auto& p = sim.particles();
  const auto& pairs = sim.pair_contacts();
  const auto& walls = sim.wall_contacts();
  d.kinetic_energy = sim.kinetic_energy();
  d.contacts = sim.contact_count();
  d.wall_contacts = sim.wall_contact_count();

  // The touching pairs' forces, re-evaluated on scratch copies (contact_forces.hpp).
  const TouchingPairForces evaluated = touching_pair_forces(sim, *kernel_, /*mid_step_velocities=*/false);
  double contact_force_sum = 0;
  std::size_t contact_forces = 0;
  for (std::size_t q = 0; q < evaluated.pair.size(); ++q) {
    contact_force_sum += norm(evaluated.force[q]);
    ++contact_forces;
    const std::size_t k = evaluated.pair[q];
    const std::uint32_t a = pairs.i[k];
    const std::uint32_t b = pairs.j[k];
    const double dist =
        std::sqrt((p.x[b] - p.x[a]) * (p.x[b] - p.x[a]) + (p.y[b] - p.y[a]) * (p.y[b] - p.y[a]) +
                  (p.z[b] - p.z[a]) * (p.z[b] - p.z[a]));
    const double overlap = p.radius[a] + p.radius[b] - dist;
    d.max_overlap_rel = std::max(d.max_overlap_rel, overlap / std::min(p.radius[a], p.radius[b]));
  }
  d.wall_forces.assign(walls.walls.size(), Vec3{});
  for (std::size_t e = 0; e < walls.size(); ++e) {
    if (walls.touching[e] == 0) {
      continue;
    }
    const Vec3 f{walls.fx[e], walls.fy[e], walls.fz[e]};
    d.wall_forces[walls.wall[e]] += f;
    contact_force_sum += norm(f);
    ++contact_forces;
    const std::uint32_t s = walls.slot[e];
    const auto& wall = walls.walls[walls.wall[e]];
    const double dist = dot(Vec3{p.x[s], p.y[s], p.z[s]} - wall.point, wall.normal);
    d.max_overlap_rel = std::max(d.max_overlap_rel, (p.radius[s] - dist) / p.radius[s]);
  }

  // Net force per body: a free sphere's, or a clump's (its members' forces
  // summed, gravity included).
  double net_sum = 0;
  std::size_t bodies = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.clump[i] == state::ParticleStore::no_clump) {
      net_sum += std::sqrt(p.fx[i] * p.fx[i] + p.fy[i] * p.fy[i] + p.fz[i] * p.fz[i]);
      ++bodies;
    }
  }
  const auto& c = sim.clumps();
  for (std::size_t b = 0; b < c.size(); ++b) {
    net_sum += std::sqrt(c.fx[b] * c.fx[b] + c.fy[b] * c.fy[b] + c.fz[b] * c.fz[b]);
    ++bodies;
  }
  d.mean_unbalanced_force = bodies == 0 ? 0.0 : net_sum / static_cast<double>(bodies);
  d.mean_contact_force =
      contact_forces == 0 ? 0.0 : contact_force_sum / static_cast<double>(contact_forces);
  d.unbalanced_force_ratio = d.mean_contact_force > 0
                                 ? d.mean_unbalanced_force / d.mean_contact_force
                                 : std::numeric_limits<double>::quiet_NaN();
  return d;
}

std::vector<std::int64_t> coordination(const engine::Simulation& sim) {
  // Contact points per body (a clump's sub-spheres share their body's count).
  const auto& pairs = sim.pair_contacts();
  const auto index = state::body_index(sim.particles(), sim.clumps());
  std::vector<std::int64_t> per_body(index.bodies, 0);
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (pairs.touching(k)) {
      ++per_body[index.body_of_element[pairs.i[k]]];
      ++per_body[index.body_of_element[pairs.j[k]]];
    }
  }
  std::vector<std::int64_t> z(sim.particles().size(), 0);
  for (std::size_t e = 0; e < z.size(); ++e) {
    z[e] = per_body[index.body_of_element[e]];
  }
  return z;
}

double rattler_kinetic_energy(const engine::Simulation& sim) {
  const auto& p = sim.particles();
  std::vector<char> touched(p.size(), 0);
  const auto& pairs = sim.pair_contacts();
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (pairs.touching(k)) {
      touched[pairs.i[k]] = touched[pairs.j[k]] = 1;
    }
  }
  const auto& walls = sim.wall_contacts();
  for (std::size_t e = 0; e < walls.size(); ++e) {
    if (walls.touching[e] != 0) {
      touched[walls.slot[e]] = 1;
    }
  }
  double energy = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (touched[i] == 0 && p.clump[i] == state::ParticleStore::no_clump) {
      energy += 0.5 * p.mass[i] * (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i] + p.vz[i] * p.vz[i]) +
                0.5 * p.moment[i] * (p.wx[i] * p.wx[i] + p.wy[i] * p.wy[i] + p.wz[i] * p.wz[i]);
    }
  }
  return energy;
}

std::uint64_t state_hash(const state::ParticleStore& p) {
  std::uint64_t h = 14695981039346656037ull;
  auto mix = [&h](std::uint64_t v) {
    for (int b = 0; b < 8; ++b) {
      h ^= (v >> (8 * b)) & 0xffu;
      h *= 1099511628211ull;
    }
  };
  for (std::size_t i = 0; i < p.size(); ++i) {
    mix(p.handle[i].key());
    for (const auto* a : {&p.x, &p.y, &p.z, &p.vx, &p.vy, &p.vz, &p.wx, &p.wy, &p.wz}) {
      mix(std::bit_cast<std::uint64_t>((*a)[i]));
    }
  }
  return h;
}

void check_state(const engine::Simulation& sim, const EscapeBox& box) {
  const auto& p = sim.particles();
  for (std::size_t i = 0; i < p.size(); ++i) {
    const bool finite =
        std::isfinite(p.x[i]) && std::isfinite(p.y[i]) && std::isfinite(p.z[i]) &&
        std::isfinite(p.vx[i]) && std::isfinite(p.vy[i]) && std::isfinite(p.vz[i]) &&
        std::isfinite(p.wx[i]) && std::isfinite(p.wy[i]) && std::isfinite(p.wz[i]) &&
        std::isfinite(p.fx[i]) && std::isfinite(p.fy[i]) && std::isfinite(p.fz[i]) &&
        std::isfinite(p.tx[i]) && std::isfinite(p.ty[i]) && std::isfinite(p.tz[i]);
    if (!finite) {
      throw RuntimeFault(fmt::format(
          "step {}, t = {:.6g} s: particle id {} (slot {}) has a non-finite position, velocity "
          "or force (x = ({:.6g}, {:.6g}, {:.6g}) m, F = ({:.6g}, {:.6g}, {:.6g}) N); the "
          "timestep may be too large or the contact law unstable",
          sim.step_count(), sim.time(), p.handle[i].key(), i, p.x[i], p.y[i], p.z[i], p.fx[i],
          p.fy[i], p.fz[i]));
    }
    if (p.x[i] < box.lo.x || p.x[i] > box.hi.x || p.y[i] < box.lo.y || p.y[i] > box.hi.y ||
        p.z[i] < box.lo.z || p.z[i] > box.hi.z) {
      throw RuntimeFault(fmt::format(
          "step {}, t = {:.6g} s: particle id {} (slot {}) at ({:.6g}, {:.6g}, {:.6g}) m with "
          "velocity ({:.6g}, {:.6g}, {:.6g}) m/s left the bounding box [{:.6g}, {:.6g}] x "
          "[{:.6g}, {:.6g}] x [{:.6g}, {:.6g}] m (simulation.escape_factor times the initial "
          "extent): the assembly is not contained (missing wall?)",
          sim.step_count(), sim.time(), p.handle[i].key(), i, p.x[i], p.y[i], p.z[i], p.vx[i],
          p.vy[i], p.vz[i], box.lo.x, box.hi.x, box.lo.y, box.hi.y, box.lo.z, box.hi.z));
    }
  }
}

void write_particle_vtu(const std::filesystem::path& path, const engine::Simulation& sim,
                        const std::vector<std::int64_t>* coordination_override,
                        const std::vector<BodyLoad>* loads) {
  const std::vector<std::int64_t> coordination_of_slot =
      coordination_override != nullptr ? *coordination_override : coordination(sim);
  const auto& p = sim.particles();
  const std::size_t n = p.size();
  io::VtuArray radius{"radius", 1, p.radius, {}};
  io::VtuArray velocity{"velocity", 3, std::vector<double>(3 * n), {}};
  io::VtuArray angular{"angular_velocity", 3, std::vector<double>(3 * n), {}};
  io::VtuArray id{"id", 1, {}, std::vector<std::int64_t>(n)};
  io::VtuArray coord{"coordination", 1, {}, coordination_of_slot};
  // Clumps: each sub-sphere carries its body's id (-1: a free sphere), equivalent
  // diameter and orientation (quaternion w, x, y, z of the body frame).
  const auto& clumps = sim.clumps();
  io::VtuArray body{"body", 1, {}, std::vector<std::int64_t>(n, -1)};
  io::VtuArray diameter{"d_e", 1, std::vector<double>(n), {}};
  io::VtuArray orientation{"orientation", 4, std::vector<double>(4 * n), {}};
  // Lineage (breakage): splits since the original particle (the body's for a sub-sphere).
  io::VtuArray splits{"splits", 1, {}, std::vector<std::int64_t>(n, 0)};
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = p.clump[i];
    if (c == state::ParticleStore::no_clump) {
      splits.int64[i] = p.splits[i];
      diameter.float64[i] = 2 * p.radius[i];
      orientation.float64[4 * i] = 1;
      continue;
    }
    body.int64[i] = static_cast<std::int64_t>(clumps.id[c]);
    splits.int64[i] = clumps.splits[c];
    diameter.float64[i] = clumps.diameter[c];
    orientation.float64[4 * i] = clumps.qw[c];
    orientation.float64[4 * i + 1] = clumps.qx[c];
    orientation.float64[4 * i + 2] = clumps.qy[c];
    orientation.float64[4 * i + 3] = clumps.qz[c];
  }
  for (std::size_t i = 0; i < n; ++i) {
    velocity.float64[3 * i] = p.vx[i];
    velocity.float64[3 * i + 1] = p.vy[i];
    velocity.float64[3 * i + 2] = p.vz[i];
    angular.float64[3 * i] = p.wx[i];
    angular.float64[3 * i + 1] = p.wy[i];
    angular.float64[3 * i + 2] = p.wz[i];
    id.int64[i] = static_cast<std::int64_t>(p.handle[i].key());
  }
  // The paper's smallest particles (Z_sm <= Z_bg, docs/analysis.md) of the
  // bodies, on each of their spheres: colour by `smallest` to see where they sit.
  const BodyContacts bodies = body_contacts(sim);
  const analysis::SmallestParticles smallest =
      analysis::smallest_particles(bodies.set, bodies.contacts);
  io::VtuArray z_smaller{"z_smaller", 1, {}, std::vector<std::int64_t>(n)};
  io::VtuArray z_bigger{"z_bigger", 1, {}, std::vector<std::int64_t>(n)};
  io::VtuArray is_smallest{"smallest", 1, {}, std::vector<std::int64_t>(n)};
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t b = bodies.index.body_of_element[i];
    z_smaller.int64[i] = smallest.z_smaller[b];
    z_bigger.int64[i] = smallest.z_bigger[b];
    is_smallest.int64[i] = smallest.is_smallest[b] ? 1 : 0;
  }
  std::vector<io::VtuArray> arrays =
      clumps.empty() ? std::vector<io::VtuArray>{radius, velocity,  angular,  id,         coord,
                                                 splits, z_smaller, z_bigger, is_smallest}
                     : std::vector<io::VtuArray>{radius, velocity,  angular,  id,
                                                 coord,  body,      diameter, orientation,
                                                 splits, z_smaller, z_bigger, is_smallest};
  if (loads != nullptr) {
    // Colour by q_over_strength to see which bodies the next check breaks (>= 1).
    if (loads->size() != bodies.index.bodies) {
      throw std::invalid_argument("write_particle_vtu: loads are not of this state's bodies");
    }
    io::VtuArray mean_stress{"mean_stress", 1, std::vector<double>(n), {}};
    io::VtuArray q{"q", 1, std::vector<double>(n), {}};
    io::VtuArray strength{"strength", 1, std::vector<double>(n), {}};
    io::VtuArray ratio{"q_over_strength", 1, std::vector<double>(n), {}};
    for (std::size_t i = 0; i < n; ++i) {
      const BodyLoad& l = (*loads)[bodies.index.body_of_element[i]];
      mean_stress.float64[i] = l.mean_stress;
      q.float64[i] = l.q;
      strength.float64[i] = l.strength;
      ratio.float64[i] = l.q / l.strength;
    }
    for (auto* a : {&mean_stress, &q, &strength, &ratio}) {
      arrays.push_back(std::move(*a));
    }
  }
  io::write_vertex_vtu(path, p.x, p.y, p.z, arrays);
}

}  // namespace crushdem::experiment
