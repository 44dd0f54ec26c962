// The triaxial cell's membrane: mesh, enclosed volume (closed form and an
// independent tetrahedral decomposition), pressure forces, the servo (free
// shrinking at the capped speed, equilibrium against a rigid cylinder of
// particles), platen motion, contacts, leak detection and input errors.
#include "crushdem/boundary/membrane.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "crushdem/core/error.hpp"

namespace crushdem::boundary {
namespace {

constexpr double pi = std::numbers::pi;

MembraneSettings cell(int n_around = 16, int n_rings = 9) {
  MembraneSettings s;
  s.radius = 0.025;
  s.z_lo = -0.01;
  s.z_hi = 0.09;
  s.n_around = n_around;
  s.n_rings = n_rings;
  s.confining_pressure = 1e5;
  s.max_speed = 0.01;
  s.source = "test.toml [membrane]";
  return s;
}

// n/2 R^2 sin(2 pi/n) H: the prism on the regular n-gon inscribed in radius R.
double prism_volume(int n, double radius, double height) {
  return 0.5 * n * radius * radius * std::sin(2 * pi / n) * height;
}

double axis_distance(const Vec3& x) { return std::hypot(x.x, x.y); }

// Imposes node positions, keeping the platens and the pressure.
void set_nodes(Membrane& m, const std::vector<Vec3>& nodes) {
  m.set_state(MembraneState{nodes, {}, {}, m.z_lo(), m.z_hi(), m.confining_pressure()});
}

double signed_tet_volume(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return dot(b - a, cross(c - a, d - a)) / 6;
}

// The membrane with every node moved radially by a random amount in
// [-fraction R, fraction R] (z unchanged, so every node stays in its half-plane).
std::vector<Vec3> radially_displaced(const Membrane& m, double fraction, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-fraction, fraction);
  std::vector<Vec3> nodes(m.nodes().begin(), m.nodes().end());
  for (Vec3& x : nodes) {
    const double r = axis_distance(x);
    const double scale = (r + u(rng) * m.settings().radius) / r;
    x.x *= scale;
    x.y *= scale;
  }
  return nodes;
}

// Independent volume: the solid is cut by the half-planes through the nodes'
// angles and the ring planes into wedges (axis segment A_j A_j+1, nodes
// a = (j, k), b = (j, k+1), c = (j+1, k+1), d = (j+1, k)), each split into 3
// tetrahedra consistent with the membrane's diagonal a-c.
double tetrahedral_volume(const Membrane& m) {
  double volume = 0;
  for (int j = 0; j + 1 < m.n_rings(); ++j) {
    for (int k = 0; k < m.n_around(); ++k) {
      const Vec3& a = m.nodes()[m.node_index(j, k)];
      const Vec3& b = m.nodes()[m.node_index(j, k + 1)];
      const Vec3& c = m.nodes()[m.node_index(j + 1, k + 1)];
      const Vec3& d = m.nodes()[m.node_index(j + 1, k)];
      const Vec3 axis_lo{0, 0, a.z};
      const Vec3 axis_hi{0, 0, d.z};
      const double pieces[3] = {signed_tet_volume(axis_lo, a, b, c),
                                signed_tet_volume(axis_lo, a, c, d),
                                signed_tet_volume(axis_lo, d, c, axis_hi)};
      for (double v : pieces) {
        EXPECT_GT(v, 0.0);
        volume += v;
      }
    }
  }
  return volume;
}

TEST(Membrane, MeshTopologyAndOutwardWinding) {
  const Membrane m(cell(16, 9));
  const int n = 16;
  const int rings = 9;
  ASSERT_EQ(m.nodes().size(), static_cast<std::size_t>(n * rings));
  ASSERT_EQ(m.triangles().size(), static_cast<std::size_t>(2 * n * (rings - 1)));
  // End rings on the platens.
  for (int k = 0; k < n; ++k) {
    EXPECT_EQ(m.nodes()[m.node_index(0, k)].z, m.z_lo());
    EXPECT_EQ(m.nodes()[m.node_index(rings - 1, k)].z, m.z_hi());
  }
  // Outward normals; each directed edge once; each undirected edge in two
  // triangles, except the end rings' edges (one).
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  for (std::size_t t = 0; t < m.triangles().size(); ++t) {
    const auto& tri = m.triangles()[t];
    const Vec3 centroid = (m.nodes()[tri[0]] + m.nodes()[tri[1]] + m.nodes()[tri[2]]) * (1.0 / 3);
    const Vec3 radial{centroid.x, centroid.y, 0};
    EXPECT_GT(dot(m.facet_normal(t), radial), 0.99 * norm(radial));
    for (int e = 0; e < 3; ++e) {
      ++directed[{tri[e], tri[(e + 1) % 3]}];
    }
  }
  for (const auto& [edge, count] : directed) {
    EXPECT_EQ(count, 1);
    const bool boundary =
        (m.ring_of(edge.first) == 0 && m.ring_of(edge.second) == 0) ||
        (m.ring_of(edge.first) == rings - 1 && m.ring_of(edge.second) == rings - 1);
    EXPECT_EQ(directed.count({edge.second, edge.first}), boundary ? 0u : 1u);
  }
  // Valence: 6 triangles and 6 neighbours inside, 3 and 4 on the end rings.
  for (std::size_t i = 0; i < m.nodes().size(); ++i) {
    const bool end = m.is_end_node(i);
    EXPECT_EQ(m.node_triangles(i).size(), end ? 3u : 6u);
    EXPECT_EQ(m.node_neighbours(i).size(), end ? 4u : 6u);
    for (std::uint32_t t : m.node_triangles(i)) {
      const auto& tri = m.triangles()[t];
      EXPECT_TRUE(tri[0] == i || tri[1] == i || tri[2] == i);
    }
    EXPECT_TRUE(std::is_sorted(m.node_neighbours(i).begin(), m.node_neighbours(i).end()));
  }
}

TEST(Membrane, UndeformedVolumeIsTheInscribedPrism) {
  const double h = 0.1;
  double previous_error = HUGE_VAL;
  for (int n : {8, 16, 64, 256, 1024}) {
    const Membrane m(cell(n, 5));
    const double exact = prism_volume(n, 0.025, h);
    EXPECT_NEAR(m.enclosed_volume(), exact, 1e-12 * exact) << "n_around = " << n;
    const double cylinder = pi * 0.025 * 0.025 * h;
    const double error = (cylinder - m.enclosed_volume()) / cylinder;
    // (2 pi/n)^2 / 6 to leading order: decreasing towards the cylinder.
    EXPECT_GT(error, 0.0);
    EXPECT_LT(error, previous_error);
    EXPECT_NEAR(error, std::pow(2 * pi / n, 2) / 6, 0.05 * std::pow(2 * pi / n, 2) / 6);
    previous_error = error;
  }
  EXPECT_LT(previous_error, 1e-5);
}

TEST(Membrane, VolumeStaysExactAfterRandomRadialDisplacements) {
  for (unsigned seed : {1u, 2u, 3u}) {
    Membrane m(cell(16, 9));
    const std::vector<Vec3> moved = radially_displaced(m, 0.15, seed);
    set_nodes(m, moved);
    const double reference = tetrahedral_volume(m);
    EXPECT_NEAR(m.enclosed_volume(), reference, 1e-12 * reference);
    EXPECT_GT(std::abs(reference - prism_volume(16, 0.025, 0.1)), 1e-3 * reference);
  }
}

TEST(Membrane, VolumeGradientMatchesFiniteDifferences) {
  Membrane m(cell(12, 5));
  const std::vector<Vec3> moved = radially_displaced(m, 0.1, 7);
  set_nodes(m, moved);
  const std::vector<Vec3> gradient = m.volume_gradient();
  const double step = 1e-7;
  const double scale = m.lateral_area() / static_cast<double>(m.nodes().size());
  for (std::size_t i = 0; i < moved.size(); ++i) {
    const int components = m.is_end_node(i) ? 2 : 3;
    for (int c = 0; c < components; ++c) {
      std::vector<Vec3> plus = moved;
      std::vector<Vec3> minus = moved;
      double* p = c == 0 ? &plus[i].x : (c == 1 ? &plus[i].y : &plus[i].z);
      double* q = c == 0 ? &minus[i].x : (c == 1 ? &minus[i].y : &minus[i].z);
      *p += step;
      *q -= step;
      set_nodes(m, plus);
      const double v_plus = m.enclosed_volume();
      set_nodes(m, minus);
      const double v_minus = m.enclosed_volume();
      const double fd = (v_plus - v_minus) / (2 * step);
      const double g = c == 0 ? gradient[i].x : (c == 1 ? gradient[i].y : gradient[i].z);
      EXPECT_NEAR(g, fd, 1e-6 * scale) << "node " << i << " component " << c;
    }
  }
}

TEST(Membrane, PressureForcesBalanceAndDoTheVolumeWork) {
  for (int n : {8, 16, 48}) {
    const Membrane m(cell(n, 7));
    const double p = m.confining_pressure();
    const double height = m.z_hi() - m.z_lo();
    const std::vector<Vec3> f = m.pressure_forces();
    Vec3 total;
    double radial = 0;
    for (std::size_t i = 0; i < f.size(); ++i) {
      total += f[i];
      const Vec3& x = m.nodes()[i];
      radial += dot(f[i], Vec3{x.x, x.y, 0} * (1.0 / axis_distance(x)));
    }
    const double scale = p * m.lateral_area();
    EXPECT_LT(norm(total), 1e-13 * scale);
    // Inward, and equal to p times the lateral area projected on each node's
    // radial direction, A cos(pi/n), which is also p dV/dR.
    const double projected = m.lateral_area() * std::cos(pi / n);
    EXPECT_NEAR(-radial, p * projected, 1e-12 * scale);
    EXPECT_NEAR(-radial, p * n * 0.025 * std::sin(2 * pi / n) * height, 1e-12 * scale);
    // For interior nodes the share-a-third rule is the pressure's virtual work.
    const std::vector<Vec3> g = m.volume_gradient();
    for (std::size_t i = 0; i < f.size(); ++i) {
      if (!m.is_end_node(i)) {
        EXPECT_LT(norm(f[i] + g[i] * p), 1e-12 * scale / static_cast<double>(f.size()));
      }
    }
  }
}

TEST(Membrane, ParticleForcesAreDistributedWithTheWeights) {
  const Membrane m(cell());
  const std::vector<FacetLoad> loads = {
      {5, {0.2, 0.3, 0.5}, Vec3{1.0, -2.0, 0.5}, 1e5},
      {5, {1.0, 0.0, 0.0}, Vec3{0.0, 1.0, 0.0}, 1e5},
      {40, {0.6, 0.4, 0.0}, Vec3{-3.0, 0.0, 1.0}, 1e5},
  };
  const std::vector<Vec3> f = m.particle_forces(loads);
  Vec3 total;
  for (const Vec3& fi : f) {
    total += fi;
  }
  EXPECT_LT(norm(total - Vec3{-2.0, -1.0, 1.5}), 1e-15);
  const auto& t5 = m.triangles()[5];
  EXPECT_LT(norm(f[t5[1]] - Vec3{0.3, -0.6, 0.15}), 1e-15);
  EXPECT_LT(norm(f[t5[2]] - Vec3{0.5, -1.0, 0.25}), 1e-15);
  EXPECT_LT(norm(f[t5[0]] - Vec3{0.2, 0.6, 0.1}), 1e-15);
}

TEST(Membrane, FreeMembraneShrinksAtTheCappedSpeed) {
  Membrane m(cell(16, 9));
  const double dt = 1e-4;
  const int steps = 200;
  for (int s = 0; s < steps; ++s) {
    const ServoReport r = m.update(dt, m.z_lo(), m.z_hi(), {});
    EXPECT_EQ(r.free_nodes, m.nodes().size());
    EXPECT_EQ(r.max_speed, m.settings().max_speed);
    EXPECT_EQ(r.particle_stress, 0.0);
    EXPECT_EQ(r.relative_error, -1.0);
  }
  const double radius = 0.025 - m.settings().max_speed * dt * steps;  // 5 mm in
  for (std::size_t i = 0; i < m.nodes().size(); ++i) {
    EXPECT_NEAR(axis_distance(m.nodes()[i]), radius, 1e-15);
    const Vec3 v = m.node_velocities()[i];
    EXPECT_NEAR(norm(v), m.settings().max_speed, 1e-15);
    EXPECT_LT(dot(v, m.nodes()[i]), 0.0);  // inward
  }
  EXPECT_NEAR(m.mean_radius(), radius, 1e-15);
  EXPECT_NEAR(m.enclosed_volume(), prism_volume(16, radius, 0.1), 1e-12 * m.enclosed_volume());
}

TEST(Membrane, PlatensCarryTheEndRingsAndStretchTheInteriorAffinely) {
  Membrane m(cell(16, 9));
  const double dt = 1e-3;
  m.update(dt, 0.0, 0.08, {});  // bottom up 10 mm, top down 10 mm
  for (int j = 0; j < m.n_rings(); ++j) {
    for (int k = 0; k < m.n_around(); ++k) {
      const Vec3& x = m.nodes()[m.node_index(j, k)];
      EXPECT_NEAR(x.z, 0.08 * j / (m.n_rings() - 1), 1e-15);
    }
  }
  EXPECT_EQ(m.z_lo(), 0.0);
  EXPECT_EQ(m.z_hi(), 0.08);
  const double radius = 0.025 - m.settings().max_speed * dt;
  EXPECT_NEAR(m.enclosed_volume(), prism_volume(16, radius, 0.08), 1e-12 * m.enclosed_volume());
  // The top ring's velocity includes the platen's.
  EXPECT_NEAR(m.node_velocities()[m.node_index(m.n_rings() - 1, 0)].z, -0.01 / dt, 1e-9);
  EXPECT_THROW(m.update(dt, 0.05, 0.05, {}), RuntimeFault);
}

// A rigid cylinder of particles (rings of spheres): the membrane closes in at
// the capped speed, then the servo balances every node; the particles' normal
// stress on the membrane then equals the target pressure. Facets larger than
// the particles (24 x 7) and about their size (64 x 20).
void expect_equilibrium_on_rigid_particles(int n_around, int n_rings, double stiffness,
                                           double relaxation) {
  SCOPED_TRACE(testing::Message() << n_around << " x " << n_rings << " nodes, k = " << stiffness
                                  << " N/m, alpha = " << relaxation);
  MembraneSettings s = cell(n_around, n_rings);
  s.z_lo = 0;
  s.z_hi = 0.05;
  s.max_speed = 0.2;
  s.relaxation = relaxation;
  Membrane m(s);
  const double particle_radius = 1.5e-3;
  const double centre_radius = 0.02;
  std::vector<Vec3> centres;
  for (int row = 0; row <= 25; ++row) {
    for (int k = 0; k < 83; ++k) {
      const double t = 2 * pi * (k + 0.37 * row) / 83;
      centres.push_back(
          Vec3{centre_radius * std::cos(t), centre_radius * std::sin(t), 0.002 * row});
    }
  }
  MembraneContactQuery query;
  std::vector<FacetLoad> loads;
  const double dt = 1e-5;
  // The facets' chords touch the particles once the nodes' radius is
  // (R_c + r) / cos(pi / n); they get there at v_max, touching nothing before.
  const double touch_radius = (centre_radius + particle_radius) / std::cos(pi / n_around);
  const int approach = static_cast<int>((0.025 - touch_radius) / (s.max_speed * dt) * 0.98);
  ServoReport r;
  int steps = 0;
  constexpr int max_steps = 20000;
  for (; steps < max_steps; ++steps) {
    loads.clear();
    for (const Vec3& c : centres) {
      m.find_contacts(c, particle_radius, query);
      for (const MembraneContact& contact : query.contacts) {
        ASSERT_FALSE(contact.centre_outside);
        const double normal_force = stiffness * contact.overlap;
        loads.push_back(
            {contact.triangle, contact.weights, contact.normal * (-normal_force), stiffness});
      }
    }
    if (steps < approach) {
      ASSERT_TRUE(loads.empty()) << "step " << steps;
    }
    r = m.update(dt, m.z_lo(), m.z_hi(), loads);
    if (steps < approach) {
      ASSERT_EQ(r.max_speed, s.max_speed);
    }
    if (!loads.empty() && r.free_nodes == 0 && r.max_imbalance < 1e-6) {
      break;
    }
  }
  EXPECT_LT(steps, max_steps) << "imbalance " << r.max_imbalance;
  EXPECT_EQ(r.free_nodes, 0u);
  EXPECT_LT(std::abs(r.relative_error), 0.01) << "particle stress " << r.particle_stress;
  EXPECT_LT(std::abs(m.particle_stress(loads) / m.confining_pressure() - 1), 0.01);
  // The lookup followed the nodes with a skin, not every step.
  EXPECT_LT(m.lookup_rebuilds(), static_cast<std::size_t>(steps) / 5);
  // No particle got through, and the membrane wraps the particles.
  std::vector<double> x;
  std::vector<double> y;
  std::vector<double> z;
  for (const Vec3& c : centres) {
    x.push_back(c.x);
    y.push_back(c.y);
    z.push_back(c.z);
  }
  EXPECT_TRUE(m.find_leaks(x, y, z).empty());
  EXPECT_LT(m.mean_radius(), centre_radius + particle_radius + 1e-3);
  EXPECT_GT(m.mean_radius(), centre_radius + particle_radius - 1e-3);
}

TEST(Membrane, ServoReachesEquilibriumOnARigidCylinderOfParticles) {
  expect_equilibrium_on_rigid_particles(24, 7, 2e5, 0.5);
  expect_equilibrium_on_rigid_particles(24, 7, 2e5, 1.0);
  expect_equilibrium_on_rigid_particles(64, 20, 2e5, 0.5);
}

// The law divides by the contacts' stiffness, so it stays stable for a spring
// 5000 times stiffer (nanometre overlaps, while a free node moves 2 um a step)
// and for a full step (alpha = 1): after the approach the particle stress holds
// at the target, no node is left without contact and the nodes do not chatter
// (their radial velocity changes sign only a few times). The nodes held by too
// few contacts then creep at alpha N / (k dt), slowly for so stiff a spring, so
// full balance of every node is not required here.
void expect_stable_on_stiff_particles(double relaxation) {
  SCOPED_TRACE(testing::Message() << "alpha = " << relaxation);
  MembraneSettings s = cell(24, 7);
  s.z_lo = 0;
  s.z_hi = 0.05;
  s.max_speed = 0.2;
  s.relaxation = relaxation;
  Membrane m(s);
  const double particle_radius = 1.5e-3;
  const double centre_radius = 0.02;
  const double stiffness = 1e9;  // [N/m]
  std::vector<Vec3> centres;
  for (int row = 0; row <= 25; ++row) {
    for (int k = 0; k < 83; ++k) {
      const double t = 2 * pi * (k + 0.37 * row) / 83;
      centres.push_back(
          Vec3{centre_radius * std::cos(t), centre_radius * std::sin(t), 0.002 * row});
    }
  }
  MembraneContactQuery query;
  std::vector<FacetLoad> loads;
  const double dt = 1e-5;
  constexpr int steps = 4000;  // the approach takes about 1750
  constexpr int watch = 2500;  // from here on
  std::vector<double> last_radial_speed(m.nodes().size(), 0.0);
  std::vector<int> sign_changes(m.nodes().size(), 0);
  for (int step = 0; step < steps; ++step) {
    loads.clear();
    for (const Vec3& c : centres) {
      m.find_contacts(c, particle_radius, query);
      for (const MembraneContact& contact : query.contacts) {
        loads.push_back({contact.triangle, contact.weights,
                         contact.normal * (-stiffness * contact.overlap), stiffness});
      }
    }
    const ServoReport r = m.update(dt, m.z_lo(), m.z_hi(), loads);
    if (step < watch) {
      continue;
    }
    ASSERT_EQ(r.free_nodes, 0u) << "step " << step;
    ASSERT_LT(std::abs(r.relative_error), 0.01) << "step " << step;
    ASSERT_LT(r.max_speed, 1e-3 * s.max_speed) << "step " << step;
    const std::vector<Vec3> directions = m.servo_directions();
    for (std::size_t i = 0; i < m.nodes().size(); ++i) {
      const double radial = dot(m.node_velocities()[i], directions[i]);
      sign_changes[i] += radial * last_radial_speed[i] < 0 ? 1 : 0;
      last_radial_speed[i] = radial;
    }
  }
  EXPECT_LE(*std::max_element(sign_changes.begin(), sign_changes.end()), 10);
}

TEST(Membrane, ServoIsStableForStiffContactsAndFullRelaxation) {
  expect_stable_on_stiff_particles(1.0);
  expect_stable_on_stiff_particles(0.2);
}

// Random spheres about a membrane's wall: centres at radii [rho_lo, 0.027] m
// from the axis and heights to 2 mm beyond either end, radii 20 um to 6 mm.
struct SpheresAroundTheWall {
  SpheresAroundTheWall(const Membrane& m, std::uint64_t seed, double rho_lo)
      : rng(seed), height(m.z_lo() - 0.002, m.z_hi() + 0.002), radial(rho_lo, 0.027) {}
  std::pair<Vec3, double> next() {
    const double t = angle(rng);
    const double rho = radial(rng);
    const Vec3 c{rho * std::cos(t), rho * std::sin(t), height(rng)};
    return {c, size(rng)};
  }
  std::mt19937_64 rng;
  std::uniform_real_distribution<double> angle{0, 2 * pi};
  std::uniform_real_distribution<double> height;
  std::uniform_real_distribution<double> radial;
  std::uniform_real_distribution<double> size{2e-5, 6e-3};
};

TEST(Membrane, ContactsAgreeWithBruteForceAndHaveNoDuplicates) {
  Membrane m(cell(16, 9));
  set_nodes(m, radially_displaced(m, 0.05, 11));
  SpheresAroundTheWall spheres(m, 99, 0.019);
  MembraneContactQuery query;
  int face_contacts = 0;
  int shared_features = 0;
  int touching = 0;
  for (int s = 0; s < 3000; ++s) {
    const auto [c, r] = spheres.next();
    m.find_contacts(c, r, query);
    std::set<std::uint32_t> brute;
    std::set<std::uint32_t> brute_faces;
    for (std::size_t k = 0; k < m.triangles().size(); ++k) {
      const auto& tri = m.triangles()[k];
      const auto q = geometry::closest_point_on_triangle(c, m.nodes()[tri[0]], m.nodes()[tri[1]],
                                                         m.nodes()[tri[2]]);
      if (q.distance_squared < r * r) {
        brute.insert(static_cast<std::uint32_t>(k));
        if (q.feature == geometry::TriangleFeature::face) {
          brute_faces.insert(static_cast<std::uint32_t>(k));
        }
      }
    }
    std::set<std::uint32_t> found;
    std::set<std::vector<std::uint32_t>> features;  // global ids of the kept features
    for (const MembraneContact& contact : query.contacts) {
      EXPECT_TRUE(brute.count(contact.triangle) == 1);
      EXPECT_GT(contact.overlap, 0.0);
      EXPECT_NEAR(norm(contact.normal), 1.0, 1e-12);
      found.insert(contact.triangle);
      const auto& tri = m.triangles()[contact.triangle];
      std::vector<std::uint32_t> id;
      if (contact.feature == geometry::TriangleFeature::face) {
        id = {contact.triangle, 0xffffffffu};
      } else if (geometry::is_edge(contact.feature)) {
        const int e = geometry::feature_index(contact.feature);
        id = {std::min(tri[e], tri[(e + 1) % 3]), std::max(tri[e], tri[(e + 1) % 3])};
      } else {
        id = {tri[geometry::feature_index(contact.feature)]};
      }
      EXPECT_TRUE(features.insert(id).second) << "a feature reported twice";
    }
    for (std::uint32_t k : brute_faces) {
      EXPECT_TRUE(found.count(k) == 1) << "a face contact was lost";
    }
    // A sphere that touches any facet (edge and vertex contacts too) keeps at least
    // one contact: the axis-distance early-out never drops a touching sphere.
    EXPECT_EQ(brute.empty(), query.contacts.empty());
    touching += brute.empty() ? 0 : 1;
    face_contacts += static_cast<int>(brute_faces.size());
    shared_features += static_cast<int>(brute.size() - found.size());
  }
  EXPECT_GT(face_contacts, 100);
  EXPECT_GT(shared_features, 100);  // the duplicate removal was exercised
  EXPECT_GT(touching, 300);
  EXPECT_LT(touching, 2700);  // and the early-out too: most spheres touch nothing
}

// The Verlet half of the contact search (Simulation::membrane_forces): the
// facets listed for a sphere are exactly those with a point within the given
// reach (not those whose bounding sphere is), and the contacts among them are
// find_contacts' own, in the same order.
TEST(Membrane, CandidateFacetsAreThoseWithinReachAndKeepEveryContact) {
  Membrane m(cell(16, 9));
  set_nodes(m, radially_displaced(m, 0.05, 11));
  SpheresAroundTheWall spheres(m, 7, 0.015);
  MembraneContactQuery query;
  MembraneContactQuery direct;
  std::size_t listed = 0;
  std::size_t within_bounding_spheres = 0;
  int with_contacts = 0;
  for (int s = 0; s < 3000; ++s) {
    const auto [c, r] = spheres.next();
    const double reach = r + 1e-3;  // the sphere and a margin of 1 mm
    std::vector<std::uint32_t> facets;
    m.candidate_facets(c, reach, query, facets);
    std::set<std::uint32_t> brute;
    for (std::size_t k = 0; k < m.triangles().size(); ++k) {
      const auto& tri = m.triangles()[k];
      const Vec3& a = m.nodes()[tri[0]];
      const Vec3& b = m.nodes()[tri[1]];
      const Vec3& cc = m.nodes()[tri[2]];
      if (geometry::closest_point_on_triangle(c, a, b, cc).distance_squared < reach * reach) {
        brute.insert(static_cast<std::uint32_t>(k));
      }
      const Vec3 centroid = (a + b + cc) * (1.0 / 3.0);
      const double bound = std::max({norm(a - centroid), norm(b - centroid), norm(cc - centroid)});
      within_bounding_spheres += norm(c - centroid) < reach + bound ? 1 : 0;
    }
    EXPECT_EQ(std::set<std::uint32_t>(facets.begin(), facets.end()), brute);
    EXPECT_EQ(facets.size(), brute.size()) << "a facet listed twice";
    listed += facets.size();

    m.contacts_among(c, r, facets, query);
    m.find_contacts(c, r, direct);
    ASSERT_EQ(query.contacts.size(), direct.contacts.size());
    for (std::size_t k = 0; k < direct.contacts.size(); ++k) {
      EXPECT_EQ(query.contacts[k].triangle, direct.contacts[k].triangle);
      EXPECT_EQ(query.contacts[k].overlap, direct.contacts[k].overlap);
    }
    with_contacts += direct.contacts.empty() ? 0 : 1;
  }
  EXPECT_GT(with_contacts, 300);
  // The filter is worth having: the bounding spheres would list far more.
  EXPECT_LT(2 * listed, within_bounding_spheres);
}

TEST(Membrane, ContactOverAFaceAndOneSidedPushBack) {
  const Membrane m(cell(16, 9));
  // Facet 2 q of quad (ring 3, sector 5): a point 0.3/0.3/0.4 of the way.
  const std::uint32_t t = 2 * (3 * 16 + 5);
  const auto& tri = m.triangles()[t];
  const Vec3 point = m.nodes()[tri[0]] * 0.3 + m.nodes()[tri[1]] * 0.3 + m.nodes()[tri[2]] * 0.4;
  const Vec3 n = m.facet_normal(t);
  MembraneContactQuery query;
  // Inside, 1 mm from the facet, radius 1.2 mm.
  m.find_contacts(point - n * 1e-3, 1.2e-3, query);
  ASSERT_EQ(query.contacts.size(), 1u);
  const MembraneContact& c = query.contacts[0];
  EXPECT_EQ(c.triangle, t);
  EXPECT_EQ(c.feature, geometry::TriangleFeature::face);
  EXPECT_NEAR(c.overlap, 0.2e-3, 1e-15);
  EXPECT_LT(norm(c.normal + n), 1e-12);
  EXPECT_NEAR(c.weights[0], 0.3, 1e-12);
  EXPECT_NEAR(c.weights[2], 0.4, 1e-12);
  EXPECT_FALSE(c.centre_outside);
  // A small fragment whose centre went through the facet is pushed back in.
  m.find_contacts(point + n * 1e-5, 2e-5, query);
  ASSERT_EQ(query.contacts.size(), 1u);
  EXPECT_TRUE(query.contacts[0].centre_outside);
  EXPECT_NEAR(query.contacts[0].overlap, 3e-5, 1e-15);
  EXPECT_LT(norm(query.contacts[0].normal + n), 1e-12);
  // Deep inside: no candidates at all.
  m.find_contacts(Vec3{0.001, 0.002, 0.04}, 0.01, query);
  EXPECT_TRUE(query.contacts.empty());
}

// Brute-force leak test: the surface radius along the horizontal ray through
// the centre, from every facet.
bool outside_brute_force(const Membrane& m, const Vec3& c) {
  if (c.z < m.z_lo() || c.z > m.z_hi()) {
    return true;
  }
  const double rho = axis_distance(c);
  const Vec3 dir{c.x / rho, c.y / rho, 0};
  const Vec3 origin{0, 0, c.z};
  double surface = -1;
  for (const auto& tri : m.triangles()) {
    const Vec3& a = m.nodes()[tri[0]];
    const Vec3 e1 = m.nodes()[tri[1]] - a;
    const Vec3 e2 = m.nodes()[tri[2]] - a;
    // Solve origin + s dir = a + u e1 + v e2 by Cramer's rule.
    const Vec3 rhs = origin - a;
    const double det = dot(-dir, cross(e1, e2));
    if (std::abs(det) < 1e-18) {
      continue;
    }
    const double s = dot(rhs, cross(e1, e2)) / det;
    const double u = dot(-dir, cross(rhs, e2)) / det;
    const double v = dot(-dir, cross(e1, rhs)) / det;
    if (u >= 0 && v >= 0 && u + v <= 1 && s > 0) {
      surface = std::max(surface, s);
    }
  }
  EXPECT_GT(surface, 0.0);
  return rho > surface;
}

TEST(Membrane, LeakDetectionFindsOutsideSpheresOnly) {
  Membrane m(cell(16, 9));
  // Inside, at the wall, outside through the side, above and below.
  const std::vector<Vec3> centres = {
      {0.0, 0.0, 0.04},     {0.02, 0.001, 0.0}, {0.0244, 0.0, 0.05},  // inside
      {0.0, 0.0252, 0.03},                                            // outside (side)
      {0.001, 0.0, 0.0905},                                           // above
      {0.0, 0.01, -0.0101},                                           // below
      {0.0, 0.0248, 0.03},                                            // inside, near a node
  };
  std::vector<double> x;
  std::vector<double> y;
  std::vector<double> z;
  for (const Vec3& c : centres) {
    x.push_back(c.x);
    y.push_back(c.y);
    z.push_back(c.z);
  }
  const std::vector<Leak> leaks = m.find_leaks(x, y, z);
  ASSERT_EQ(leaks.size(), 3u);
  EXPECT_EQ(leaks[0].particle, 3u);
  EXPECT_EQ(leaks[0].kind, LeakKind::outside_membrane);
  EXPECT_NEAR(leaks[0].limit, 0.025, 1e-12);  // through a node: the full radius
  EXPECT_EQ(leaks[1].particle, 4u);
  EXPECT_EQ(leaks[1].kind, LeakKind::above_top_platen);
  EXPECT_EQ(leaks[2].particle, 5u);
  EXPECT_EQ(leaks[2].kind, LeakKind::below_bottom_platen);
  const std::string message = leak_message(leaks[0]);
  EXPECT_NE(message.find("sphere 3"), std::string::npos) << message;
  EXPECT_NE(message.find("membrane"), std::string::npos) << message;
  EXPECT_NE(leak_message(leaks[1]).find("top platen"), std::string::npos);

  // A point half way between two nodes of a ring is outside the chord.
  const double t = pi / 16;
  const double chord = 0.025 * std::cos(t);
  const std::vector<double> xs = {(chord + 1e-6) * std::cos(t), (chord - 1e-6) * std::cos(t)};
  const std::vector<double> ys = {(chord + 1e-6) * std::sin(t), (chord - 1e-6) * std::sin(t)};
  const std::vector<double> zs = {0.0, 0.0};
  const std::vector<Leak> chord_leaks = m.find_leaks(xs, ys, zs);
  ASSERT_EQ(chord_leaks.size(), 1u);
  EXPECT_EQ(chord_leaks[0].particle, 0u);
  EXPECT_NEAR(chord_leaks[0].limit, chord, 1e-12);
}

TEST(Membrane, ACentreThroughAnEdgeOrANodeIsPushedBackIn) {
  // The undeformed mesh's nodes and vertical edges lie on the cylinder, the
  // facets inside it: a small fragment whose centre went out just beyond a node
  // or the middle of a vertical edge is nearest to that feature, and must be
  // pushed back towards the axis (before, an edge or a vertex pushed along the
  // line from it to the centre: further out, the leak of the eighth session's
  // clump D run).
  const Membrane m(cell(16, 9));
  const std::size_t a = 3 * 16 + 5;  // node (ring 3, sector 5)
  const std::size_t d = 4 * 16 + 5;  // the node above it
  const Vec3 node = m.nodes()[a];
  const Vec3 mid = 0.5 * (m.nodes()[a] + m.nodes()[d]);
  MembraneContactQuery query;
  for (const Vec3& on : {node, mid}) {
    const Vec3 radial = on * (1.0 / std::hypot(on.x, on.y));
    const Vec3 out{radial.x, radial.y, 0.0};
    const Vec3 centre = on + out * 1e-5;  // 10 um outside
    m.find_contacts(centre, 2e-5, query);
    ASSERT_FALSE(query.contacts.empty());
    for (const MembraneContact& c : query.contacts) {
      EXPECT_NE(c.feature, geometry::TriangleFeature::face);
      EXPECT_TRUE(c.centre_outside);
      EXPECT_NEAR(c.overlap, 3e-5, 1e-12);
      EXPECT_LT(dot(c.normal, out), -0.999);  // towards the axis
    }
    // The same point 10 um inside is pushed inwards too, by the plain overlap.
    m.find_contacts(on - out * 1e-5, 2e-5, query);
    ASSERT_FALSE(query.contacts.empty());
    for (const MembraneContact& c : query.contacts) {
      EXPECT_FALSE(c.centre_outside);
      EXPECT_LT(dot(c.normal, out), 0.0);
    }
  }
}

// The leaks found are exactly `expected` (particle index, kind), in order.
void expect_leaks(const std::vector<Leak>& leaks,
                  const std::vector<std::pair<std::size_t, LeakKind>>& expected) {
  ASSERT_EQ(leaks.size(), expected.size());
  for (std::size_t k = 0; k < leaks.size(); ++k) {
    EXPECT_EQ(leaks[k].particle, expected[k].first) << "leak " << k;
    EXPECT_EQ(leaks[k].kind, expected[k].second) << "leak " << k;
  }
}

TEST(Membrane, ALeakIsACentreBeyondTheCellByMoreThanItsSlack) {
  // The engine's leak check gives each sphere's radius as the slack: a centre
  // that went through by less still touches the surface (one-sided contacts
  // push it back in).
  const Membrane m(cell(16, 9));
  const double r = 1e-4;
  // Through a node on the side (radius 0.025), above the top platen (0.09),
  // below the bottom one (-0.01): 0.5 r and 1.5 r beyond each.
  const std::vector<double> x = {0.025 + 0.5 * r, 0.025 + 1.5 * r, 0.0, 0.0, 0.001, 0.001};
  const std::vector<double> y = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  const std::vector<double> z = {m.nodes()[3 * 16].z, m.nodes()[3 * 16].z, 0.09 + 0.5 * r,
                                 0.09 + 1.5 * r,      -0.01 - 0.5 * r,     -0.01 - 1.5 * r};
  const std::vector<double> slack(x.size(), r);
  EXPECT_EQ(m.find_leaks(x, y, z).size(), 6u);  // strict: every one is outside
  expect_leaks(m.find_leaks(x, y, z, slack), {{1, LeakKind::outside_membrane},
                                              {3, LeakKind::above_top_platen},
                                              {5, LeakKind::below_bottom_platen}});
}

TEST(Membrane, ACentreThroughByMoreThanItsRadiusIsHeldByItsNearestFacet) {
  // A fine fragment squeezed through by a coarse grain: its centre is 5 radii
  // beyond the facet, so it touches none. Without a hold depth nothing pushes
  // it (and check_leaks faults); with 1 mm the facet it went through pushes it
  // back in, one-sided, with overlap radius + distance.
  MembraneSettings held = cell(16, 9);
  held.hold_depth = 1e-3;
  const Membrane m0(cell(16, 9));
  const Membrane m(held);
  const std::uint32_t t = 2 * (3 * 16 + 5);
  const auto& tri = m.triangles()[t];
  const Vec3 point = m.nodes()[tri[0]] * 0.3 + m.nodes()[tri[1]] * 0.3 + m.nodes()[tri[2]] * 0.4;
  const Vec3 n = m.facet_normal(t);
  const double r = 2e-5;
  const Vec3 through = point + n * (5 * r);
  MembraneContactQuery query;
  m0.find_contacts(through, r, query);
  EXPECT_TRUE(query.contacts.empty());
  m.find_contacts(through, r, query);
  ASSERT_EQ(query.contacts.size(), 1u);
  const MembraneContact& c = query.contacts[0];
  EXPECT_EQ(c.triangle, t);
  EXPECT_EQ(c.feature, geometry::TriangleFeature::face);
  EXPECT_TRUE(c.centre_outside);
  EXPECT_NEAR(c.overlap, 6 * r, 1e-15);
  EXPECT_LT(norm(c.normal + n), 1e-12);
  EXPECT_NEAR(c.weights[2], 0.4, 1e-12);
  // The Verlet list of facets (radius plus a margin) lists it only with the hold.
  std::vector<std::uint32_t> facets;
  m0.candidate_facets(through, r + 1e-5, query, facets);
  EXPECT_TRUE(std::find(facets.begin(), facets.end(), t) == facets.end());
  m.candidate_facets(through, r + 1e-5, query, facets);
  EXPECT_TRUE(std::find(facets.begin(), facets.end(), t) != facets.end());
  m.contacts_among(through, r, facets, query);
  ASSERT_EQ(query.contacts.size(), 1u);
  EXPECT_EQ(query.contacts[0].overlap, c.overlap);
  // The same centre inside (5 radii in) touches nothing, held or not.
  m.find_contacts(point - n * (5 * r), r, query);
  EXPECT_TRUE(query.contacts.empty());
  // Beyond radius + hold depth: not held, a leak.
  const Vec3 gone = point + n * (r + 1.1e-3);
  m.find_contacts(gone, r, query);
  EXPECT_TRUE(query.contacts.empty());
  // The leak check with radius slack adds the hold depth, beyond the membrane
  // and beyond a platen (a plane that pushes a centre at any depth).
  const std::vector<double> x = {through.x, gone.x, 0.001, 0.001};
  const std::vector<double> y = {through.y, gone.y, 0.0, 0.0};
  const std::vector<double> z = {through.z, gone.z, m.z_lo() - 5 * r, m.z_hi() + r + 1.1e-3};
  const std::vector<double> slack(x.size(), r);
  const std::vector<Leak> strict = m0.find_leaks(x, y, z, slack);
  ASSERT_EQ(strict.size(), 4u);
  expect_leaks(m.find_leaks(x, y, z, slack),
               {{1, LeakKind::outside_membrane}, {3, LeakKind::above_top_platen}});
}

TEST(Membrane, HoldingChangesNoContactAndPushesOnlyCentresOutsideTheSurface) {
  // A bumpy membrane (nodes moved radially by up to 10 % of R): a centre in a
  // bulge can be beyond a tilted facet's plane and still inside the cell; the
  // hold must not push it. Every contact of a sphere that touches a facet is
  // the same with and without the hold.
  MembraneSettings held = cell(16, 9);
  held.hold_depth = 1e-3;
  Membrane m0(cell(16, 9));
  Membrane m(held);
  const std::vector<Vec3> bumpy = radially_displaced(m0, 0.1, 5);
  set_nodes(m0, bumpy);
  set_nodes(m, bumpy);
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> angle(0, 2 * pi);
  std::uniform_real_distribution<double> height(m.z_lo() + 1e-4, m.z_hi() - 1e-4);
  std::uniform_real_distribution<double> offset(-1.5e-3, 1.5e-3);
  std::uniform_real_distribution<double> size(1e-5, 2e-4);
  MembraneContactQuery with_hold;
  MembraneContactQuery without;
  int same = 0;
  int held_count = 0;
  int beyond_a_plane_inside = 0;  // the bulge case: no push
  for (int s = 0; s < 20000; ++s) {
    const double theta = angle(rng);
    const double zc = height(rng);
    const double rho = m.surface_radius(theta, zc) + offset(rng);
    const Vec3 c{rho * std::cos(theta), rho * std::sin(theta), zc};
    const double r = size(rng);
    m0.find_contacts(c, r, without);
    m.find_contacts(c, r, with_hold);
    if (!without.contacts.empty()) {
      ASSERT_EQ(with_hold.contacts.size(), without.contacts.size());
      for (std::size_t k = 0; k < without.contacts.size(); ++k) {
        EXPECT_EQ(with_hold.contacts[k].triangle, without.contacts[k].triangle);
        EXPECT_EQ(with_hold.contacts[k].overlap, without.contacts[k].overlap);
      }
      ++same;
      continue;
    }
    // The nearest facet whose plane the centre is beyond, by brute force.
    double nearest = std::numeric_limits<double>::infinity();
    std::uint32_t facet = 0;
    for (std::size_t k = 0; k < m.triangles().size(); ++k) {
      const auto& tri = m.triangles()[k];
      const Vec3& a = m.nodes()[tri[0]];
      const Vec3& b = m.nodes()[tri[1]];
      const Vec3& cc = m.nodes()[tri[2]];
      if (dot(c - a, cross(b - a, cc - a)) <= 0) {
        continue;
      }
      const double d = std::sqrt(geometry::closest_point_on_triangle(c, a, b, cc).distance_squared);
      if (d < nearest) {
        nearest = d;
        facet = static_cast<std::uint32_t>(k);
      }
    }
    const bool outside = outside_brute_force(m, c);
    if (outside && nearest < r + 1e-3) {
      ASSERT_EQ(with_hold.contacts.size(), 1u) << "s = " << s;
      const MembraneContact& h = with_hold.contacts[0];
      // The nearest facet (or one as near, at a shared edge or node).
      EXPECT_TRUE(h.triangle == facet ||
                  std::abs(std::sqrt(geometry::closest_point_on_triangle(
                                         c, m.nodes()[m.triangles()[h.triangle][0]],
                                         m.nodes()[m.triangles()[h.triangle][1]],
                                         m.nodes()[m.triangles()[h.triangle][2]])
                                         .distance_squared) -
                           nearest) < 1e-15);
      EXPECT_TRUE(h.centre_outside);
      EXPECT_NEAR(h.overlap, r + nearest, 1e-12);
      EXPECT_LT(dot(h.normal, Vec3{c.x / rho, c.y / rho, 0}), 0.0);  // inwards
      ++held_count;
    } else {
      EXPECT_TRUE(with_hold.contacts.empty()) << "s = " << s;
      beyond_a_plane_inside += !outside && nearest < r + 1e-3 ? 1 : 0;
    }
  }
  EXPECT_GT(same, 500);
  EXPECT_GT(held_count, 3000);
  EXPECT_GT(beyond_a_plane_inside, 50);
}

TEST(Membrane, LeakDetectionAgreesWithBruteForceOnADeformedMembrane) {
  Membrane m(cell(16, 9));
  set_nodes(m, radially_displaced(m, 0.1, 5));
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> angle(0, 2 * pi);
  std::uniform_real_distribution<double> height(m.z_lo() - 0.001, m.z_hi() + 0.001);
  std::uniform_real_distribution<double> radial(0.0, 0.03);
  std::vector<double> x;
  std::vector<double> y;
  std::vector<double> z;
  std::vector<bool> expected;
  for (int s = 0; s < 4000; ++s) {
    const double t = angle(rng);
    const double rho = radial(rng);
    const Vec3 c{rho * std::cos(t), rho * std::sin(t), height(rng)};
    x.push_back(c.x);
    y.push_back(c.y);
    z.push_back(c.z);
    expected.push_back(outside_brute_force(m, c));
  }
  const std::vector<Leak> leaks = m.find_leaks(x, y, z);
  std::vector<bool> found(x.size(), false);
  for (const Leak& leak : leaks) {
    EXPECT_NE(leak.kind, LeakKind::unresolved);
    found[leak.particle] = true;
  }
  int outside = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    EXPECT_EQ(found[i], expected[i]) << "sphere " << i;
    outside += expected[i] ? 1 : 0;
  }
  EXPECT_GT(outside, 500);
  EXPECT_LT(outside, 3500);
}

TEST(Membrane, NonFiniteCentreIsReported) {
  const Membrane m(cell());
  const std::vector<double> x = {0.0, std::nan("")};
  const std::vector<double> y = {0.0, 0.0};
  const std::vector<double> z = {0.0, 0.0};
  const std::vector<Leak> leaks = m.find_leaks(x, y, z);
  ASSERT_EQ(leaks.size(), 1u);
  EXPECT_EQ(leaks[0].particle, 1u);
  EXPECT_EQ(leaks[0].kind, LeakKind::not_finite);
}

TEST(Membrane, SetStateRestoresAndChecksCounts) {
  Membrane m(cell());
  std::vector<FacetLoad> loads = {{7, {0.2, 0.3, 0.5}, Vec3{0.3, 0.1, 0.0}, 1e5}};
  m.update(1e-3, m.z_lo(), m.z_hi() - 1e-3, loads);
  m.update(1e-3, m.z_lo(), m.z_hi() - 1e-3, {});  // node memories now matter
  Membrane copy(cell());
  copy.set_state(m.state());
  EXPECT_EQ(copy.enclosed_volume(), m.enclosed_volume());
  EXPECT_EQ(copy.surface_radius(0.3, 0.02), m.surface_radius(0.3, 0.02));
  // Bit for bit afterwards.
  m.update(1e-3, m.z_lo(), m.z_hi(), {});
  copy.update(1e-3, copy.z_lo(), copy.z_hi(), {});
  for (std::size_t i = 0; i < m.nodes().size(); ++i) {
    EXPECT_EQ(m.nodes()[i].x, copy.nodes()[i].x);
    EXPECT_EQ(m.nodes()[i].y, copy.nodes()[i].y);
    EXPECT_EQ(m.nodes()[i].z, copy.nodes()[i].z);
  }
  MembraneState bad = m.state();
  bad.nodes.resize(3);
  EXPECT_THROW(copy.set_state(bad), InputError);
  bad = m.state();
  bad.z_hi = bad.z_lo;
  EXPECT_THROW(copy.set_state(bad), InputError);
  bad = m.state();
  bad.stiffness_memory.resize(2);
  EXPECT_THROW(copy.set_state(bad), InputError);
  bad = m.state();
  bad.confining_pressure = -1;
  EXPECT_THROW(copy.set_state(bad), InputError);
}

void expect_input_error(const MembraneSettings& s, const std::string& key) {
  try {
    const Membrane m(s);
    ADD_FAILURE() << "no InputError for " << key;
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), key);
    EXPECT_EQ(e.source(), "test.toml [membrane]");
    const std::string what = e.what();
    EXPECT_NE(what.find("allowed"), std::string::npos) << what;
  }
}

// Following a moving sample (set_feed_forward): a rigid cylinder of radius
// R(t) = R0 + v t pushes every node outward with a spring k (R - r_node). A
// proportional servo keeps up only with the force error N = v k dt / alpha per
// node, a steady following error of the pressure; with the feed-forward beta
// that error is (1 - beta) of it, and at rest nothing changes.
double following_error(double beta, double speed) {
  MembraneSettings s = cell(16, 9);
  s.max_speed = 1.0;
  Membrane m(s);
  m.set_feed_forward(beta);
  // One load per node, through the first facet that has it as a vertex.
  const auto triangles = m.triangles();
  std::vector<std::pair<std::uint32_t, int>> facet_of(m.nodes().size(), {0, -1});
  for (std::uint32_t t = 0; t < triangles.size(); ++t) {
    for (int c = 0; c < 3; ++c) {
      auto& f = facet_of[triangles[t][static_cast<std::size_t>(c)]];
      if (f.second < 0) {
        f = {t, c};
      }
    }
  }
  const double k = 1e6, dt = 1e-6;
  double radius = s.radius - 2e-5;  // just inside the membrane: it closes on it first
  double error_sum = 0;
  int samples = 0;
  for (int step = 0; step < 4000; ++step) {
    std::vector<FacetLoad> loads;
    const auto nodes = m.nodes();
    for (std::size_t i = 0; i < nodes.size(); ++i) {
      const double r = std::hypot(nodes[i].x, nodes[i].y);
      const double overlap = radius - r;
      if (overlap > 0) {
        FacetLoad load;
        load.triangle = facet_of[i].first;
        load.weights[static_cast<std::size_t>(facet_of[i].second)] = 1.0;
        load.force = Vec3{nodes[i].x / r, nodes[i].y / r, 0} * (k * overlap);
        load.normal_stiffness = k;
        loads.push_back(load);
      }
    }
    const ServoReport report = m.update(dt, s.z_lo, s.z_hi, loads);
    if (step >= 3000) {
      error_sum += report.relative_error;
      ++samples;
    }
    if (step >= 1000) {
      radius += speed * dt;  // the sample expands from step 1000 on
    }
  }
  return error_sum / samples;
}

TEST(Membrane, FeedForwardCutsTheFollowingErrorOfAMovingSample) {
  // The lag: the pressure error while moving less that at rest (the loads sit
  // on one facet per node, whose normal is off the node's radial direction:
  // a small bias at rest, the same for every beta).
  const double speed = 0.2;  // [m/s]
  const double at_rest = following_error(0, 0.0);
  EXPECT_NEAR(following_error(0.5, 0.0), at_rest, 1e-9);  // at rest beta changes nothing
  const double proportional = following_error(0, speed) - at_rest;
  const double half = following_error(0.5, speed) - at_rest;
  const double most = following_error(0.8, speed) - at_rest;
  // Closed form: every node (16 x 9) holds N = v k dt / alpha = 0.4 N more than
  // its share of the pressure; over the lateral area 2 pi R H at 1e5 Pa: 3.67 %.
  const double lag = 16 * 9 * speed * 1e6 * 1e-6 / 0.5 / (1e5 * 2 * pi * 0.025 * 0.1);
  EXPECT_NEAR(proportional, lag, 0.1 * lag);
  EXPECT_NEAR(half / proportional, 0.5, 0.05);
  EXPECT_NEAR(most / proportional, 0.2, 0.05);
  Membrane m(cell());
  EXPECT_THROW(m.set_feed_forward(1.0), crushdem::InputError);
  EXPECT_THROW(m.set_feed_forward(-0.1), crushdem::InputError);
}

TEST(Membrane, InvalidSettingsAreInputErrors) {
  MembraneSettings s = cell();
  s.n_around = 7;
  expect_input_error(s, "n_around");
  s = cell();
  s.n_rings = 1;
  expect_input_error(s, "n_rings");
  s = cell();
  s.radius = 0;
  expect_input_error(s, "radius");
  s = cell();
  s.radius = -0.01;
  expect_input_error(s, "radius");
  s = cell();
  s.radius = std::nan("");
  expect_input_error(s, "radius");
  s = cell();
  s.z_hi = s.z_lo;
  expect_input_error(s, "z_hi");
  s = cell();
  s.z_hi = s.z_lo - 0.1;
  expect_input_error(s, "z_hi");
  s = cell();
  s.confining_pressure = 0;
  expect_input_error(s, "confining_pressure");
  s = cell();
  s.confining_pressure = -1e5;
  expect_input_error(s, "confining_pressure");
  s = cell();
  s.max_speed = 0;
  expect_input_error(s, "max_speed");
  s = cell();
  s.max_speed = -1;
  expect_input_error(s, "max_speed");
  s = cell();
  s.relaxation = 1.5;
  expect_input_error(s, "relaxation");
  s = cell();
  s.hold_depth = -1e-4;
  expect_input_error(s, "hold_depth");
  s = cell();
  s.hold_depth = std::numeric_limits<double>::infinity();
  expect_input_error(s, "hold_depth");
  Membrane m(cell());
  EXPECT_THROW(m.set_confining_pressure(0), InputError);
  m.set_confining_pressure(2e5);
  EXPECT_EQ(m.confining_pressure(), 2e5);
}

}  // namespace
}  // namespace crushdem::boundary
