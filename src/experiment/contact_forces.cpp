#include "crushdem/experiment/contact_forces.hpp"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <cassert>
#include <cmath>
#include <memory>
#include <numbers>

#include "crushdem/boundary/membrane.hpp"
#include "crushdem/contact/contact_law.hpp"
#include "crushdem/contact/contact_store.hpp"
#include "crushdem/core/error.hpp"
#include "crushdem/engine/simulation.hpp"
#include "crushdem/state/clump_store.hpp"
#include "crushdem/state/particle_store.hpp"

namespace crushdem::experiment {

namespace {

// One velocity component at mid-step, v(n+1/2), from the stored v(n+1) of a
// free sphere. The second half kick was (simulation.cpp, Kick)
//     v(n+1) = v(n+1/2) + a (2 damped(F, v(n+1/2)) - F),  a = (dt/2) / m_inertial,
//            = v(n+1/2) + a (F - 2 alpha |F| s),          s = sign v(n+1/2),
// F the step's total force (gravity included). Without damping the inverse is
// exact; with it, each sign gives a candidate, kept if it has that sign. Where
// both fit (|v(n+1/2)| below 2 a alpha |F|) the undamped inverse, their mean,
// is off by at most 2 a alpha |F| = dt alpha |F| / m_inertial.
double mid_step_velocity(double v_end, double force, double a, double alpha) {
  const double undamped = v_end - a * force;
  if (alpha <= 0) {
    return undamped;
  }
  const double shift = 2 * a * alpha * std::abs(force);
  const double if_positive = undamped + shift;
  const double if_negative = undamped - shift;
  const bool positive_fits = if_positive > 0;
  const bool negative_fits = if_negative < 0;
  if (positive_fits != negative_fits) {
    return positive_fits ? if_positive : if_negative;
  }
  return undamped;
}

void append_pair_forces(const engine::Simulation& sim, std::vector<ContactForce>& out) {
  const auto& p = sim.particles();
  const auto& pairs = sim.pair_contacts();
  const auto kernel = contact::make_contact_kernel(sim.settings().contact);
  const TouchingPairForces evaluated = touching_pair_forces(sim, *kernel, /*mid_step_velocities=*/true);
  for (std::size_t q = 0; q < evaluated.pair.size(); ++q) {
    const std::size_t k = evaluated.pair[q];
    const std::uint32_t a = pairs.i[k];
    const std::uint32_t b = pairs.j[k];
    const Vec3 xa{p.x[a], p.y[a], p.z[a]};
    const Vec3 d = Vec3{p.x[b], p.y[b], p.z[b]} - xa;
    const double dist = norm(d);
    const double overlap = p.radius[a] + p.radius[b] - dist;
    const Vec3 point = xa + ((p.radius[a] - 0.5 * overlap) / dist) * d;
    out.push_back({ContactKind::pair, a, b, point, evaluated.force[q]});
  }
}

void append_wall_forces(const engine::Simulation& sim, std::vector<ContactForce>& out) {
  const auto& p = sim.particles();
  const auto& w = sim.wall_contacts();
  for (std::size_t e = 0; e < w.size(); ++e) {
    if (w.touching[e] == 0) {
      continue;
    }
    const std::uint32_t s = w.slot[e];
    const Vec3 centre{p.x[s], p.y[s], p.z[s]};
    const Vec3 point = centre - p.radius[s] * w.walls[w.wall[e]].normal;
    out.push_back({ContactKind::wall, s, w.wall[e], point, {-w.fx[e], -w.fy[e], -w.fz[e]}});
  }
}

// The loads name their facet, not their sphere; they come in slot order (the
// engine joins its threads' static slot blocks in order), so a cursor over the
// slots finds each load's sphere: the first slot from the cursor on whose
// centre lies within its radius of the contact point, on the load's line of
// action (the contact normal joins the facet point to the centre). The
// tolerance covers the servo's node move since the forces were computed.
void append_membrane_forces(const engine::Simulation& sim, std::vector<ContactForce>& out) {
  const auto* membrane = sim.membrane();
  if (membrane == nullptr || sim.membrane_loads().empty()) {
    return;
  }
  const auto& p = sim.particles();
  const auto nodes = membrane->nodes();
  const auto triangles = membrane->triangles();
  const auto& cell = *sim.settings().cell;
  const double moved = 2 * sim.timestep() * (cell.membrane.max_speed + cell.platen_max_speed);
  std::size_t s = 0;
  std::size_t index = 0;
  for (const auto& load : sim.membrane_loads()) {
    const auto& tri = triangles[load.triangle];
    const Vec3 point = load.weights[0] * nodes[tri[0]] + load.weights[1] * nodes[tri[1]] +
                       load.weights[2] * nodes[tri[2]];
    const double f = norm(load.force);
    auto on_line = [&](std::size_t slot) {
      const Vec3 arm = Vec3{p.x[slot], p.y[slot], p.z[slot]} - point;
      const double tol = moved + 1e-9 * p.radius[slot];
      if (norm(arm) > p.radius[slot] + tol) {
        return false;
      }
      return f == 0 || norm(cross(arm, load.force)) <= tol * f;
    };
    while (s < p.size() && !on_line(s)) {
      ++s;
    }
    if (s == p.size()) {
      throw RuntimeFault(fmt::format(
          "contact_forces: membrane load {} (facet {}, point ({:.6g}, {:.6g}, {:.6g}) m) matches "
          "no sphere at or after the previous load's; the loads are not those of the current "
          "state",
          index, load.triangle, point.x, point.y, point.z));
    }
    out.push_back(
        {ContactKind::membrane, static_cast<std::uint32_t>(s), load.triangle, point, -load.force});
    ++index;
  }
}

// Per body: centre, solid volume, and the moment sum_c (x^c - x_b) (x) f^c.
struct BodyMoments {
  std::vector<Vec3> centre;
  std::vector<double> volume;
  std::vector<Matrix3> moment;
  std::vector<std::uint32_t> contacts;
};

BodyMoments body_moments(const std::vector<ContactForce>& contacts, const engine::Simulation& sim) {
  const auto& p = sim.particles();
  const auto& clumps = sim.clumps();
  const auto index = state::body_index(p, clumps);
  BodyMoments b;
  b.centre.assign(index.bodies, Vec3{});
  b.volume.assign(index.bodies, 0.0);
  b.moment.assign(index.bodies, Matrix3{});
  b.contacts.assign(index.bodies, 0);
  for (std::size_t e = 0; e < p.size(); ++e) {
    if (p.clump[e] == state::ParticleStore::no_clump) {
      const std::uint32_t body = index.body_of_element[e];
      const double r = p.radius[e];
      b.centre[body] = {p.x[e], p.y[e], p.z[e]};
      b.volume[body] = 4.0 / 3.0 * std::numbers::pi * r * r * r;
    }
  }
  const std::size_t free_spheres = index.bodies - clumps.size();
  for (std::size_t c = 0; c < clumps.size(); ++c) {
    b.centre[free_spheres + c] = {clumps.x[c], clumps.y[c], clumps.z[c]};
    b.volume[free_spheres + c] = clumps.volume[c];
  }
  auto add = [&b](std::uint32_t body, const Vec3& point, const Vec3& force) {
    const Vec3 arm = point - b.centre[body];
    const double a[3] = {arm.x, arm.y, arm.z};
    const double f[3] = {force.x, force.y, force.z};
    auto& m = b.moment[body];
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        m[i][j] += a[i] * f[j];
      }
    }
    ++b.contacts[body];
  };
  for (const auto& c : contacts) {
    add(index.body_of_element[c.i], c.point, c.force);
    if (c.kind == ContactKind::pair) {
      add(index.body_of_element[c.j], c.point, -c.force);
    }
  }
  return b;
}

// -(1/V) (M + M^T) / 2: compression positive.
Matrix3 stress_from_moment(const Matrix3& m, double volume) {
  Matrix3 s{};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      s[i][j] = -0.5 * (m[i][j] + m[j][i]) / volume;
    }
  }
  return s;
}

}  // namespace

TouchingPairForces touching_pair_forces(const engine::Simulation& sim,
                                        const contact::ContactKernel& kernel,
                                        bool mid_step_velocities) {
  const auto& p = sim.particles();
  const auto& pairs = sim.pair_contacts();
  TouchingPairForces out;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (pairs.touching(k)) {
      out.pair.push_back(k);
    }
  }
  const std::size_t m = out.pair.size();
  if (m == 0) {
    return out;
  }
  // Each touching pair gets its own two scratch spheres, so that the force on
  // scratch sphere 2q is that one contact's force on i.
  state::ParticleStore scratch;
  for (auto* a : {&scratch.x, &scratch.y, &scratch.z, &scratch.vx, &scratch.vy, &scratch.vz,
                  &scratch.wx, &scratch.wy, &scratch.wz, &scratch.fx, &scratch.fy, &scratch.fz,
                  &scratch.tx, &scratch.ty, &scratch.tz, &scratch.radius, &scratch.mass}) {
    a->assign(2 * m, 0.0);
  }
  contact::PairContacts scratch_pairs;
  scratch_pairs.stamp = 1;
  const double half_dt = 0.5 * sim.timestep();
  const double alpha = sim.settings().local_damping;
  for (std::size_t q = 0; q < m; ++q) {
    const std::size_t k = out.pair[q];
    const std::uint32_t ends[2] = {pairs.i[k], pairs.j[k]};
    for (std::size_t e = 0; e < 2; ++e) {
      const std::uint32_t s = ends[e];
      const std::size_t t = 2 * q + e;
      scratch.x[t] = p.x[s];
      scratch.y[t] = p.y[s];
      scratch.z[t] = p.z[s];
      if (mid_step_velocities && p.clump[s] == state::ParticleStore::no_clump) {
        const double a = half_dt * p.inv_inertial_mass[s];
        scratch.vx[t] = mid_step_velocity(p.vx[s], p.fx[s], a, alpha);
        scratch.vy[t] = mid_step_velocity(p.vy[s], p.fy[s], a, alpha);
        scratch.vz[t] = mid_step_velocity(p.vz[s], p.fz[s], a, alpha);
      } else {  // as stored (a sub-sphere keeps the rigid-body velocity move_clumps gave it)
        scratch.vx[t] = p.vx[s];
        scratch.vy[t] = p.vy[s];
        scratch.vz[t] = p.vz[s];
      }
      // The angular velocity enters only v_t, which dt = 0 multiplies away.
      scratch.wx[t] = p.wx[s];
      scratch.wy[t] = p.wy[s];
      scratch.wz[t] = p.wz[s];
      scratch.radius[t] = p.radius[s];
      scratch.mass[t] = p.mass[s];
    }
    scratch_pairs.i.push_back(static_cast<std::uint32_t>(2 * q));
    scratch_pairs.j.push_back(static_cast<std::uint32_t>(2 * q + 1));
    scratch_pairs.key_i.push_back(pairs.key_i[k]);
    scratch_pairs.key_j.push_back(pairs.key_j[k]);
    scratch_pairs.sx.push_back(pairs.sx[k]);
    scratch_pairs.sy.push_back(pairs.sy[k]);
    scratch_pairs.sz.push_back(pairs.sz[k]);
    scratch_pairs.contact_stamp.push_back(scratch_pairs.stamp);  // "touched before": spring kept
    if (!pairs.rest_overlap.empty()) {  // a fragment pair being released: its offset
      scratch_pairs.rest_overlap.push_back(pairs.rest_overlap[k]);
    }
  }
  kernel.pair_forces(scratch, scratch_pairs, 0.0, 1);
  out.force.resize(m);
  for (std::size_t q = 0; q < m; ++q) {
    out.force[q] = {scratch.fx[2 * q], scratch.fy[2 * q], scratch.fz[2 * q]};
  }
  return out;
}

std::vector<ContactForce> contact_forces(const engine::Simulation& sim) {
  std::vector<ContactForce> out;
  append_pair_forces(sim, out);
  append_wall_forces(sim, out);
  append_membrane_forces(sim, out);
  return out;
}

Matrix3 sample_stress(const std::vector<ContactForce>& contacts, const engine::Simulation& sim,
                      double volume) {
  assert(volume > 0);
  const BodyMoments b = body_moments(contacts, sim);
  Matrix3 total{};
  for (const auto& m : b.moment) {  // bodies in index order: a fixed summation order
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        total[i][j] += m[i][j];
      }
    }
  }
  return stress_from_moment(total, volume);
}

PrincipalStresses principal_stresses(const Matrix3& stress) {
  Eigen::Matrix3d s;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      s(i, j) = stress[static_cast<std::size_t>(i)][static_cast<std::size_t>(j)];
    }
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(s);  // eigenvalues ascending
  PrincipalStresses out;
  for (int k = 0; k < 3; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    out.values[ku] = solver.eigenvalues()(2 - k);
    const auto v = solver.eigenvectors().col(2 - k);
    out.directions[ku] = {v(0), v(1), v(2)};
  }
  if (dot(cross(out.directions[0], out.directions[1]), out.directions[2]) < 0) {
    out.directions[2] = -out.directions[2];
  }
  const double d12 = out.values[0] - out.values[1];
  const double d23 = out.values[1] - out.values[2];
  const double d13 = out.values[0] - out.values[2];
  out.octahedral_shear_stress = std::sqrt(d12 * d12 + d23 * d23 + d13 * d13) / 3.0;
  return out;
}

std::vector<BodyStress> particle_stress(const std::vector<ContactForce>& contacts,
                                        const engine::Simulation& sim) {
  const BodyMoments b = body_moments(contacts, sim);
  std::vector<BodyStress> out(b.moment.size());
  for (std::size_t k = 0; k < out.size(); ++k) {
    auto& body = out[k];
    body.stress = stress_from_moment(b.moment[k], b.volume[k]);
    body.principal = principal_stresses(body.stress);
    body.centre = b.centre[k];
    body.volume = b.volume[k];
    body.contacts = b.contacts[k];
  }
  return out;
}

}  // namespace crushdem::experiment
