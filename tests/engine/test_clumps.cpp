// Rigid clumps in the engine (issue 4): free rotation against Euler's equations,
// the intermediate-axis instability, a clump carrying its weight on a plane, a
// dumbbell's impact against a wall against the rigid-body impulse solution,
// several contact points between two clumps, and no self-interaction.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "crushdem/analysis/packing_analysis.hpp"
#include "crushdem/engine/simulation.hpp"

namespace {

using crushdem::Quaternion;
using crushdem::Vec3;
using crushdem::boundary::PlaneWall;
using crushdem::engine::Simulation;
using crushdem::engine::SimulationSettings;
using crushdem::geometry::ShapeTemplate;
using crushdem::geometry::SubSphere;
using crushdem::state::ClumpInit;
using crushdem::state::ClumpStore;
using crushdem::state::ParticleStore;

constexpr double density = 2650;  // kg/m^3
constexpr double r0 = 1e-3;       // m

// Three unequal sub-spheres off one line: three distinct principal moments.
ShapeTemplate asymmetric_shape() {
  return ShapeTemplate("asym", {SubSphere{{0, 0, 0}, r0}, SubSphere{{1.3 * r0, 0, 0}, 0.8 * r0},
                                SubSphere{{0, 0.8 * r0, 0.2 * r0}, 0.6 * r0}});
}

SimulationSettings free_space() {
  SimulationSettings s;
  s.gravity = {0, 0, 0};
  s.contact.law = "linear";
  s.contact.normal_stiffness = 1e5;
  s.contact.friction = 0.5;
  s.time.safety_factor = 0.2;
  return s;
}

Simulation one_clump(const ShapeTemplate& shape, const SimulationSettings& s, Vec3 angular_velocity,
                     double timestep) {
  ClumpStore clumps;
  clumps.shapes.push_back(shape);
  ParticleStore elements;
  ClumpInit init;
  init.diameter = shape.equivalent_diameter();
  init.density = density;
  init.angular_velocity = angular_velocity;
  clumps.add(init, elements);
  auto settings = s;
  settings.time.timestep = timestep;
  return Simulation(settings, std::move(elements), std::move(clumps));
}

// Euler's equations for the body-frame angular velocity, with the orientation:
// I w' = (I w) x w, q' = q (0, w / 2). Fourth-order Runge-Kutta.
struct RigidRotor {
  std::array<double, 3> moment;
  Vec3 w;
  Quaternion q;
  void derivative(const Vec3& wb, const Quaternion& qq, Vec3& dw, Quaternion& dq) const {
    const Vec3 l{moment[0] * wb.x, moment[1] * wb.y, moment[2] * wb.z};
    const Vec3 t = cross(l, wb);
    dw = {t.x / moment[0], t.y / moment[1], t.z / moment[2]};
    const Quaternion p = qq * Quaternion{0, wb.x, wb.y, wb.z};
    dq = {0.5 * p.w, 0.5 * p.x, 0.5 * p.y, 0.5 * p.z};
  }
  void step(double h) {
    auto add = [](const Quaternion& a, const Quaternion& b, double s) {
      return Quaternion{a.w + s * b.w, a.x + s * b.x, a.y + s * b.y, a.z + s * b.z};
    };
    Vec3 k1w, k2w, k3w, k4w;
    Quaternion k1q, k2q, k3q, k4q;
    derivative(w, q, k1w, k1q);
    derivative(w + 0.5 * h * k1w, add(q, k1q, 0.5 * h), k2w, k2q);
    derivative(w + 0.5 * h * k2w, add(q, k2q, 0.5 * h), k3w, k3q);
    derivative(w + h * k3w, add(q, k3q, h), k4w, k4q);
    w += (h / 6) * (k1w + 2 * k2w + 2 * k3w + k4w);
    Quaternion sum = add(add(add(k1q, k2q, 2), k3q, 2), k4q, 1);
    q = add(q, sum, h / 6).normalized();
  }
};

Vec3 body_angular_velocity(const Simulation& sim) {
  const auto& c = sim.clumps();
  return c.orientation(0).rotate_inverse({c.wx[0], c.wy[0], c.wz[0]});
}

double rotational_energy(const Simulation& sim) { return sim.kinetic_energy(); }

TEST(ClumpDynamics, TorqueFreeRotationFollowsEulersEquations) {
  const auto shape = asymmetric_shape();
  const auto& pm = shape.principal_moments();
  ASSERT_LT(pm[0], pm[1]);
  ASSERT_LT(pm[1], pm[2]);
  // Near the stable major axis, with a generic wobble.
  const Vec3 w0{30, -20, 100};  // rad/s, world = body at q = 1
  const double dt = 1e-5;       // 1e-3 rad per step about the fastest axis
  auto settings = free_space();
  settings.contact.normal_stiffness = 1;  // no contacts here: only the timestep check sees it
  auto sim = one_clump(shape, settings, w0, dt);
  const auto& c = sim.clumps();
  RigidRotor ref{{c.i1[0], c.i2[0], c.i3[0]}, w0, {}};
  const Vec3 l0{c.lx[0], c.ly[0], c.lz[0]};
  const double e0 = rotational_energy(sim);
  double worst_energy = 0;
  for (int k = 0; k < 20000; ++k) {  // 0.2 s, about 3 turns
    sim.step();
    for (int sub = 0; sub < 10; ++sub) {
      ref.step(dt / 10);
    }
    worst_energy = std::max(worst_energy, std::abs(rotational_energy(sim) / e0 - 1));
  }
  // Angular momentum: world L recomputed from (q, w), not the stored one.
  const Quaternion q = c.orientation(0);
  const Vec3 wb = body_angular_velocity(sim);
  const Vec3 l = q.rotate({c.i1[0] * wb.x, c.i2[0] * wb.y, c.i3[0] * wb.z});
  EXPECT_NEAR(norm(l - l0) / norm(l0), 0, 1e-12);
  EXPECT_LT(worst_energy, 1e-5);
  EXPECT_NEAR(std::abs(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z - 1), 0, 1e-14);
  // The trajectory itself: body-frame w and the orientation match Euler's
  // equations (second-order scheme at 1e-3 rad/step).
  EXPECT_LT(norm(wb - ref.w) / norm(w0), 2e-3);
  const double dot_q = std::abs(q.w * ref.q.w + q.x * ref.q.x + q.y * ref.q.y + q.z * ref.q.z);
  EXPECT_GT(dot_q, 1 - 1e-5);
}

TEST(ClumpDynamics, IntermediateAxisIsUnstableTheOthersAreNot) {
  const auto shape = asymmetric_shape();
  const double spin = 100;  // rad/s
  const double dt = 1e-5;
  for (int axis = 0; axis < 3; ++axis) {
    Vec3 w{1e-3 * spin, 1e-3 * spin, 1e-3 * spin};  // small perturbation
    (axis == 0 ? w.x : axis == 1 ? w.y : w.z) = spin;
    auto settings = free_space();
    settings.contact.normal_stiffness = 1;
    auto sim = one_clump(shape, settings, w, dt);
    double lowest = spin;  // smallest body-frame component along the spin axis seen
    for (int k = 0; k < 100000; ++k) {  // 1 s
      sim.step();
      const Vec3 wb = body_angular_velocity(sim);
      lowest = std::min(lowest, axis == 0 ? wb.x : axis == 1 ? wb.y : wb.z);
    }
    if (axis == 1) {
      EXPECT_LT(lowest, -0.9 * spin) << "the intermediate axis should flip (Dzhanibekov)";
    } else {
      EXPECT_GT(lowest, 0.99 * spin) << "axis " << axis << " should be stable";
    }
  }
}

TEST(ClumpDynamics, SubSpheresOfOneClumpNeverInteract) {
  const auto shape = asymmetric_shape();  // overlapping sub-spheres
  auto sim = one_clump(shape, free_space(), {}, 0);
  sim.run(1000);
  EXPECT_EQ(sim.pair_contacts().size(), 0U);
  const auto& c = sim.clumps();
  EXPECT_EQ(c.vx[0], 0.0);
  EXPECT_EQ(c.vy[0], 0.0);
  EXPECT_EQ(c.vz[0], 0.0);
  EXPECT_EQ(c.wx[0], 0.0);
  EXPECT_EQ(c.wy[0], 0.0);
  EXPECT_EQ(c.wz[0], 0.0);
}

TEST(ClumpDynamics, FreeSpheresAmongSubSpheresFallFreely) {
  // A free sphere before 120 clumps' 360 sub-spheres and one after them, all far
  // apart, under gravity: the first half step skips blocks of 256 slots that
  // hold only sub-spheres (move_clumps places those), so this checks that a block
  // with a free sphere, at its start or its end, is still integrated:
  // z = z0 + v0 t - g t^2 / 2 (velocity Verlet is exact for a constant force).
  auto s = free_space();
  s.gravity = {0, 0, -9.81};
  ClumpStore clumps;
  clumps.shapes.push_back(asymmetric_shape());
  ParticleStore elements;
  crushdem::state::SphereInit free_sphere;
  free_sphere.radius = r0;
  free_sphere.density = density;
  free_sphere.vz = 0.3;
  elements.add(free_sphere);  // slot 0
  for (int k = 0; k < 120; ++k) {
    ClumpInit init;
    init.diameter = clumps.shapes[0].equivalent_diameter();
    init.density = density;
    init.position = {10 * r0 * (k + 1), 0, 0};
    clumps.add(init, elements);
  }
  free_sphere.x = -10 * r0;
  free_sphere.vz = -0.2;
  elements.add(free_sphere);  // slot 361
  ASSERT_EQ(elements.size(), 362U);
  s.time.timestep = 1e-6;
  Simulation sim(s, std::move(elements), std::move(clumps));
  const int steps = 2000;
  sim.run(steps);
  const double t = steps * 1e-6;
  const auto& p = sim.particles();
  ASSERT_EQ(p.clump[0], ParticleStore::no_clump);
  ASSERT_EQ(p.clump[361], ParticleStore::no_clump);
  EXPECT_NEAR(p.z[0], 0.3 * t - 0.5 * 9.81 * t * t, 1e-12);
  EXPECT_NEAR(p.vz[0], 0.3 - 9.81 * t, 1e-12);
  EXPECT_NEAR(p.z[361], -0.2 * t - 0.5 * 9.81 * t * t, 1e-12);
  EXPECT_NEAR(p.x[361], -10 * r0, 1e-15);
  // The clumps fall alike.
  EXPECT_NEAR(sim.clumps().z[60], -0.5 * 9.81 * t * t, 1e-12);
}

TEST(ClumpDynamics, ClumpRestingOnAPlaneCarriesItsWeight) {
  // Clump C (three equal sub-spheres on a triangle), dropped tilted onto a floor.
  const ShapeTemplate shape("C", {SubSphere{{0.57735 * r0, 0, 0}, r0},
                                  SubSphere{{-0.288675 * r0, 0.5 * r0, 0}, r0},
                                  SubSphere{{-0.288675 * r0, -0.5 * r0, 0}, r0}});
  auto s = free_space();
  s.gravity = {0, 0, -9.81};
  s.contact.restitution = 0.5;
  s.local_damping = 0.7;
  s.walls.push_back(PlaneWall{"floor", {0, 0, 0}, {0, 0, 1}, {}});
  ClumpStore clumps;
  clumps.shapes.push_back(shape);
  ParticleStore elements;
  ClumpInit init;
  init.diameter = shape.equivalent_diameter();
  init.density = density;
  init.position = {0, 0, 2.5 * r0};
  init.orientation = Quaternion::from_axis_angle(Vec3{1, 1, 0} * (1 / std::sqrt(2.0)), 0.6);
  clumps.add(init, elements);
  Simulation sim(s, std::move(elements), std::move(clumps));
  const double weight = sim.clumps().mass[0] * 9.81;
  sim.run(100000);  // 0.4 s at 4 us
  EXPECT_NEAR(sim.wall_force(0).z / weight, -1.0, 1e-4);  // force on the wall: downwards
  EXPECT_EQ(sim.wall_contact_count(), 3U);                // it came to rest flat on its three spheres
  EXPECT_LT(sim.kinetic_energy(), 1e-15);
  // Resting flat: the body's minor-extent axis (largest moment) is vertical.
  const Vec3 axis3 = sim.clumps().orientation(0).rotate({0, 0, 1});
  EXPECT_GT(std::abs(axis3.z), 1 - 1e-6);
}

TEST(ClumpDynamics, DumbbellImpactTransfersSpinAsTheImpulseSolutionPredicts) {
  // Two overlapping spheres, centres +-0.8 r on the body axis; the axis tilted
  // by theta from the wall normal; frictionless, elastic (no damping) impact.
  const double a = 0.8 * r0;
  const ShapeTemplate shape("dumbbell", {SubSphere{{-a, 0, 0}, r0}, SubSphere{{a, 0, 0}, r0}});
  auto s = free_space();
  s.contact.friction = 0;
  s.contact.normal_stiffness = 1e6;
  s.time.safety_factor = 0.05;
  s.walls.push_back(PlaneWall{"floor", {0, 0, 0}, {0, 0, 1}, {}});
  const double theta = std::numbers::pi / 4;
  // The body x axis (the dumbbell's) at angle theta from z, in the x-z plane.
  const Quaternion q = Quaternion::from_axis_angle({0, -1, 0}, std::numbers::pi / 2 - theta);
  ClumpStore clumps;
  clumps.shapes.push_back(shape);
  ParticleStore elements;
  ClumpInit init;
  init.diameter = shape.equivalent_diameter();
  init.density = density;
  init.orientation = q;
  const double v0 = 0.1;
  init.velocity = {0, 0, -v0};
  const Vec3 axis = q.rotate({1, 0, 0});
  ASSERT_NEAR(axis.z, std::cos(theta), 1e-12);
  init.position = Vec3{0, 0, a * std::cos(theta) + r0 + 1e-6};  // the lower sphere just above the floor
  clumps.add(init, elements);
  Simulation sim(s, std::move(elements), std::move(clumps));
  const auto& c = sim.clumps();
  // The lower sphere is member 0 (body offset -a along the axis).
  ASSERT_LT(sim.particles().z[c.member_slot[0]], sim.particles().z[c.member_slot[1]]);
  const double m = c.mass[0];
  const double i_perp = c.i2[0];  // moment about an axis normal to the dumbbell
  ASSERT_NEAR(c.i2[0], c.i3[0], 1e-12 * c.i2[0]);
  const double lever = a * std::sin(theta);
  const double impulse = 2 * v0 / (1 / m + lever * lever / i_perp);
  bool touched = false;
  for (int k = 0; k < 200000; ++k) {
    sim.step();
    const bool now = sim.wall_contact_count() > 0;
    if (touched && !now) {
      break;
    }
    touched = touched || now;
  }
  ASSERT_TRUE(touched);
  const double vz_expected = -v0 + impulse / m;
  const double w_expected = impulse * lever / i_perp;  // about +y or -y
  EXPECT_NEAR(c.vz[0] / vz_expected, 1.0, 0.01);
  EXPECT_NEAR(std::abs(c.wy[0]) / w_expected, 1.0, 0.01);
  EXPECT_NEAR(c.wx[0], 0.0, 1e-9 * w_expected);
  EXPECT_NEAR(c.wz[0], 0.0, 1e-9 * w_expected);
  // Elastic and frictionless: kinetic energy conserved through the impact.
  EXPECT_NEAR(sim.kinetic_energy() / (0.5 * m * v0 * v0), 1.0, 1e-3);
}

TEST(ClumpContacts, TwoRodsSideBySideTouchAtThreePointsEachWithItsOwnHistory) {
  // Rods of 3 collinear sub-spheres (radius r, centres r apart, as the peers'
  // clump case), parallel along x, overlapping by 1% of r at each of the 3 pairs.
  const ShapeTemplate rod("rod", {SubSphere{{-r0, 0, 0}, r0}, SubSphere{{0, 0, 0}, r0},
                                  SubSphere{{r0, 0, 0}, r0}});
  auto s = free_space();
  ClumpStore clumps;
  clumps.shapes.push_back(rod);
  ParticleStore elements;
  for (int k = 0; k < 2; ++k) {
    ClumpInit init;
    init.diameter = rod.equivalent_diameter();
    init.density = density;
    // Principal axis 1 (smallest moment) is the rod's axis: keep it along x.
    const Vec3 body_axis = rod.direction_to_body({1, 0, 0});
    ASSERT_GT(std::abs(body_axis.x), 1 - 1e-9);
    init.position = {0, k * 1.98 * r0, 0};
    init.velocity = {k == 1 ? 0.01 : 0.0, 0, 0};  // the second rod slides along the first
    clumps.add(init, elements);
  }
  Simulation sim(s, std::move(elements), std::move(clumps));
  sim.run(3);  // (the overlap pushes them apart within some 20 steps)
  EXPECT_EQ(sim.contact_count(), 3U);
  const auto& pairs = sim.pair_contacts();
  const auto& owner = sim.particles().clump;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    EXPECT_NE(owner[pairs.i[k]], owner[pairs.j[k]]) << "a same-clump pair in the list";
    if (pairs.touching(k)) {
      EXPECT_GT(std::abs(pairs.sx[k]), 0.0) << "each contact point keeps its own spring";
    }
  }
  // The analysis sees 3 contact points and 1 distinct neighbour per clump.
  const auto index = crushdem::state::body_index(sim.particles(), sim.clumps());
  std::vector<crushdem::analysis::ContactPair> contacts;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (pairs.touching(k)) {
      contacts.emplace_back(index.body_of_element[pairs.i[k]], index.body_of_element[pairs.j[k]]);
    }
  }
  const auto z = crushdem::analysis::coordination(index.bodies, contacts);
  EXPECT_EQ(z.contact_points[0], 3U);
  EXPECT_EQ(z.contact_points[1], 3U);
  EXPECT_EQ(z.distinct_neighbours[0], 1U);
  EXPECT_EQ(z.distinct_neighbours[1], 1U);
}

// Two spinning asymmetric clumps on a collision course in free space.
Simulation colliding_clumps(const SimulationSettings& s) {
  const auto shape = asymmetric_shape();
  ClumpStore clumps;
  clumps.shapes.push_back(shape);
  ParticleStore elements;
  ClumpInit a;
  a.diameter = shape.equivalent_diameter();
  a.density = density;
  a.velocity = {0.05, 0.01, 0};
  a.angular_velocity = {0, 0, 20};
  clumps.add(a, elements);
  ClumpInit b = a;
  b.position = {4 * r0, 0.5 * r0, 0.3 * r0};
  b.velocity = {-0.05, 0, 0.01};
  b.angular_velocity = {10, 0, 0};
  b.orientation = Quaternion::from_axis_angle({0, 0, 1}, 2.0);
  clumps.add(b, elements);
  return Simulation(s, std::move(elements), std::move(clumps));
}

TEST(ClumpContacts, LookingAtTheStateBetweenStepsChangesNoBit) {
  // As Integration.LookingAtTheStateBetweenStepsChangesNoBit for spheres: the
  // bodies' pending second half kick done by an observer or by the next step.
  auto s = free_space();
  s.contact.restitution = 0.8;
  s.local_damping = 0.7;
  Simulation looked_at = colliding_clumps(s);
  Simulation alone = colliding_clumps(s);
  std::size_t most_contacts = 0;
  for (int k = 0; k < 20000; ++k) {
    looked_at.step();
    most_contacts = std::max(most_contacts, looked_at.contact_count());
    (void)looked_at.clumps();  // completes the kick every step
  }
  alone.run(20000);
  ASSERT_GT(most_contacts, 0U) << "the clumps should have collided";
  const auto& a = looked_at.clumps();
  const auto& b = alone.clumps();
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a.x[k], b.x[k]);
    EXPECT_EQ(a.vx[k], b.vx[k]);
    EXPECT_EQ(a.lz[k], b.lz[k]);
    EXPECT_EQ(a.qw[k], b.qw[k]);
    EXPECT_EQ(a.wy[k], b.wy[k]);
  }
}

TEST(ClumpContacts, CollisionConservesLinearMomentumAndDissipates) {
  auto s = free_space();
  s.contact.restitution = 0.8;
  Simulation sim = colliding_clumps(s);
  auto momentum = [&] {
    const auto& c = sim.clumps();
    Vec3 p;
    for (std::size_t k = 0; k < c.size(); ++k) {
      p += c.mass[k] * Vec3{c.vx[k], c.vy[k], c.vz[k]};
    }
    return p;
  };
  const Vec3 p0 = momentum();
  const double e0 = sim.kinetic_energy();
  std::size_t most_contacts = 0;
  for (int k = 0; k < 20000; ++k) {
    sim.step();
    most_contacts = std::max(most_contacts, sim.contact_count());
  }
  ASSERT_GT(most_contacts, 0U) << "the clumps should have collided";
  EXPECT_LT(norm(momentum() - p0), 1e-12 * norm(p0));
  EXPECT_LT(sim.kinetic_energy(), e0);
  EXPECT_EQ(sim.contact_count(), 0U) << "they should have separated";
}

}  // namespace

namespace {

// 64 clumps (the asymmetric shape) plus 16 free spheres on a jittered 4 x 4 x 5
// lattice, in a shuffled order, converging on the centre: they pile into one
// cluster (contacts between clumps, and clumps and spheres, for thousands of
// steps), falling onto a floor.
Simulation converging_cloud(const SimulationSettings& s) {
  const auto shape = asymmetric_shape();
  ClumpStore clumps;
  clumps.shapes.push_back(shape);
  ParticleStore elements;
  std::vector<int> order(80);
  for (int k = 0; k < 80; ++k) {
    order[static_cast<std::size_t>(k)] = k;
  }
  std::mt19937 rng(11);
  std::shuffle(order.begin(), order.end(), rng);
  std::uniform_real_distribution<double> jitter(-0.3 * r0, 0.3 * r0);
  for (const int k : order) {
    const Vec3 at{(k % 4 - 1.5) * 4 * r0 + jitter(rng), (k / 4 % 4 - 1.5) * 4 * r0 + jitter(rng),
                  (k / 16 - 2.0) * 4 * r0 + jitter(rng)};
    if (k % 5 == 4) {
      elements.add({.x = at.x,
                    .y = at.y,
                    .z = at.z,
                    .vx = -0.2 * at.x / (4 * r0),
                    .vy = -0.2 * at.y / (4 * r0),
                    .vz = -0.2 * at.z / (4 * r0),
                    .radius = 0.8 * r0,
                    .density = density});
      continue;
    }
    ClumpInit c;
    c.diameter = shape.equivalent_diameter();
    c.density = density;
    c.position = at;
    c.orientation = Quaternion::from_axis_angle({0.3, 1, 0.2}, 0.7 * k);
    c.velocity = -0.2 / (4 * r0) * at;
    clumps.add(c, elements);
  }
  return Simulation(s, std::move(elements), std::move(clumps));
}

}  // namespace

TEST(ClumpContacts, SpatialSortKeepsEachBodysMembersTogetherAndTheTrajectories) {
  // With spatial_sort the slots are re-sorted at each rebuild: a clump's members
  // take its centre's Morton key and stay side by side, and the bodies follow
  // their members' order, so the integration's body loops stream through the
  // element arrays. The same bodies (found by id) follow the same trajectories
  // to rounding: only the summation order changes.
  auto s = free_space();
  s.gravity = {0, 0, -300};  // strong, to pile up within 30 ms
  s.walls.push_back(PlaneWall{"floor", {0, 0, -11 * r0}, {0, 0, 1}, {}});
  s.contact.restitution = 0.5;
  s.local_damping = 0.3;
  s.neighbour_skin = 0.2 * r0;
  s.adaptive_skin = false;  // a uniform skin: many rebuilds, so the sort is exercised often
  auto sorted_settings = s;
  sorted_settings.spatial_sort = true;
  Simulation plain = converging_cloud(s);
  Simulation sorted = converging_cloud(sorted_settings);
  std::size_t most_contacts = 0;
  auto max_gap = [&] {
    double gap = 0;
    const auto& a = plain.clumps();
    const auto& c = sorted.clumps();
    for (std::uint32_t b = 0; b < a.size(); ++b) {
      for (std::uint32_t t = 0; t < c.size(); ++t) {
        if (c.id[t] == a.id[b]) {
          gap = std::max({gap, std::abs(a.x[b] - c.x[t]), std::abs(a.z[b] - c.z[t])});
        }
      }
    }
    return gap;
  };
  // The first collisions (the bodies meet after ~6000 steps): the same motion to
  // rounding. Later the pile is chaotic (a difference of 1e-14 m grows x1e3 per
  // 1500 steps), so the trajectories are compared here.
  plain.run(8000);
  sorted.run(8000);
  ASSERT_GE(sorted.contact_count(), 10U);
  ASSERT_GT(sorted.broad_phase().builds(), 2U);
  EXPECT_LT(max_gap(), 1e-12);
  // On into a pile on the floor, through many more rebuilds.
  for (int k = 0; k < 44; ++k) {
    plain.run(500);
    sorted.run(500);
    most_contacts = std::max(most_contacts, sorted.contact_count());
  }
  ASSERT_GT(most_contacts, 60U) << "the cloud should have piled up";
  ASSERT_GT(sorted.wall_contact_count(), 20U);
  ASSERT_GT(sorted.broad_phase().builds(), 100U);

  const auto& c = sorted.clumps();
  const auto& p = sorted.particles();
  ASSERT_EQ(c.size(), 64U);
  std::uint32_t previous_first = 0;
  bool reordered = false;
  for (std::uint32_t b = 0; b < c.size(); ++b) {
    const std::uint32_t first = c.member_slot[c.member_begin[b]];
    for (std::size_t k = c.member_begin[b]; k < c.member_begin[b + 1]; ++k) {
      EXPECT_EQ(c.member_slot[k], first + (k - c.member_begin[b])) << "body " << b;
      EXPECT_EQ(p.clump[c.member_slot[k]], b);
      EXPECT_EQ(p.slot_of(c.member_handle[k]), c.member_slot[k]);
    }
    if (b > 0) {
      EXPECT_GT(first, previous_first) << "bodies in their members' slot order";
    }
    previous_first = first;
    reordered = reordered || c.id[b] != plain.clumps().id[b];
  }
  EXPECT_TRUE(reordered) << "the sort left every body in its slot";

  // Every body once, ids unchanged.
  std::vector<std::uint64_t> ids(c.id.begin(), c.id.end());
  std::sort(ids.begin(), ids.end());
  for (std::uint64_t k = 0; k < ids.size(); ++k) {
    EXPECT_EQ(ids[k], k);
  }
}
