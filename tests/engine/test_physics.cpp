// Closed-form physics checks of the sphere engine (STYLE.md point 12, layer 2):
// restitution and contact duration of the linear and Hertz laws, oblique impact
// in the sliding and sticking limits of Maw, Barber & Fawcett (1976), sliding to
// rolling at 5/7 of the initial speed, energy conservation, and a bed's weight.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "crushdem/engine/simulation.hpp"

namespace {

using crushdem::Vec3;
using crushdem::boundary::PlaneWall;
using crushdem::engine::Simulation;
using crushdem::engine::SimulationSettings;
using crushdem::state::ParticleStore;
using crushdem::state::SphereInit;

constexpr double density = 2650;  // kg/m^3
constexpr double radius = 1e-3;   // m

double sphere_mass(double r) { return density * 4.0 / 3.0 * std::numbers::pi * r * r * r; }

SimulationSettings no_gravity_linear(double kn, double restitution) {
  SimulationSettings s;
  s.gravity = {0, 0, 0};
  s.contact.law = "linear";
  s.contact.normal_stiffness = kn;
  s.contact.restitution = restitution;
  s.contact.friction = 0;
  s.time.safety_factor = 0.01;
  return s;
}

struct ImpactResult {
  double restitution;
  double duration;  // time with a non-zero contact force [s]
};

// Two equal spheres approaching head-on with relative speed v.
ImpactResult head_on(const SimulationSettings& settings, double v) {
  ParticleStore p;
  p.add({.x = -radius * 1.01, .vx = v / 2, .radius = radius, .density = density});
  p.add({.x = radius * 1.01, .vx = -v / 2, .radius = radius, .density = density});
  Simulation sim(settings, std::move(p));
  double start = -1;
  double end = -1;
  for (int k = 0; k < 2000000 && end < 0; ++k) {
    sim.step();
    const bool touching = sim.contact_count() > 0 &&
                          std::abs(sim.particles().fx[0]) > 0;
    if (touching && start < 0) {
      start = sim.time() - sim.timestep();
    }
    if (!touching && start >= 0) {
      end = sim.time() - sim.timestep();
    }
  }
  const auto& q = sim.particles();
  return {(q.vx[1] - q.vx[0]) / v, end - start};
}

}  // namespace

TEST(ContactLawLinear, RestitutionAndDurationMatchTheClampedDashpot) {
  const double kn = 1e5;
  const double e_target = 0.5;
  const auto settings = no_gravity_linear(kn, e_target);
  const double v = 0.2;
  const ImpactResult r = head_on(settings, v);
  // Closed form: delta'' = -(kn delta + cn delta') / m_eff while the force is
  // positive. With zeta from e, delta(t) = v/wd exp(-zeta w0 t) sin(wd t); the
  // force kn delta + cn delta' reaches 0 (the law clamps it) slightly before the
  // overlap does; from then on the spheres fly apart at delta'(t_end).
  const double m_eff = sphere_mass(radius) / 2;
  const double l = std::log(e_target);
  const double zeta = -l / std::sqrt(std::numbers::pi * std::numbers::pi + l * l);
  const double w0 = std::sqrt(kn / m_eff);
  const double wd = w0 * std::sqrt(1 - zeta * zeta);
  const double cn = 2 * zeta * std::sqrt(m_eff * kn);
  auto delta = [&](double t) { return v / wd * std::exp(-zeta * w0 * t) * std::sin(wd * t); };
  auto rate = [&](double t) {
    return v * std::exp(-zeta * w0 * t) * (std::cos(wd * t) - zeta * w0 / wd * std::sin(wd * t));
  };
  auto force = [&](double t) { return kn * delta(t) + cn * rate(t); };
  double lo = 0.5 * std::numbers::pi / wd;  // after the peak force
  double hi = std::numbers::pi / wd;        // the overlap closes here
  for (int k = 0; k < 200; ++k) {
    const double mid = 0.5 * (lo + hi);
    (force(mid) > 0 ? lo : hi) = mid;
  }
  const double t_end = 0.5 * (lo + hi);
  const double e_exact = -rate(t_end) / v;
  EXPECT_NEAR(r.restitution, e_exact, 0.005 * e_exact);
  EXPECT_NEAR(r.duration, t_end, 0.01 * t_end);
  // Without the clamp, e would be the target exactly; the clamp makes it larger.
  EXPECT_GT(e_exact, e_target);
  EXPECT_LT(e_exact, e_target + 0.1);
}

TEST(ContactLawLinear, UndampedImpactIsElasticWithHalfPeriodDuration) {
  const double kn = 1e5;
  const ImpactResult r = head_on(no_gravity_linear(kn, 0), 0.2);
  const double m_eff = sphere_mass(radius) / 2;
  EXPECT_NEAR(r.restitution, 1.0, 1e-3);
  const double t_c = std::numbers::pi * std::sqrt(m_eff / kn);
  EXPECT_NEAR(r.duration, t_c, 0.01 * t_c);
}

TEST(ContactLawHertz, UndampedImpactMatchesHertzDurationAndIsElastic) {
  SimulationSettings s;
  s.gravity = {0, 0, 0};
  s.contact.law = "hertz_mindlin";
  s.contact.shear_modulus = 28e9;
  s.contact.poisson_ratio = 0.25;
  s.contact.friction = 0;
  s.time.timestep = 2e-9;
  const double v = 0.5;
  const ImpactResult r = head_on(s, v);
  // Hertz: F = 4/3 E* sqrt(R*) delta^1.5; delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5),
  // t_c = 2.9432 delta_max / v (Johnson, Contact Mechanics, 11.2).
  const double young = 2 * 28e9 * 1.25;
  const double e_star = young / (2 * (1 - 0.25 * 0.25));
  const double r_star = radius / 2;
  const double m_star = sphere_mass(radius) / 2;
  const double delta_max = std::pow(15 * m_star * v * v / (16 * e_star * std::sqrt(r_star)), 0.4);
  const double t_c = 2.9432 * delta_max / v;
  EXPECT_NEAR(r.restitution, 1.0, 2e-3);
  EXPECT_NEAR(r.duration, t_c, 0.01 * t_c);
}

TEST(ContactLawHertz, DampedRestitutionIsCloseToTheTarget) {
  SimulationSettings s;
  s.gravity = {0, 0, 0};
  s.contact.law = "hertz_mindlin";
  s.contact.restitution = 0.5;
  s.contact.friction = 0;
  s.time.timestep = 2e-9;
  // Tsuji's coefficient makes e independent of the impact speed; with the
  // clamp it lands within a few percent above the target.
  const double e_slow = head_on(s, 0.1).restitution;
  const double e_fast = head_on(s, 1.0).restitution;
  EXPECT_NEAR(e_slow, e_fast, 0.01);
  EXPECT_GT(e_slow, 0.5);
  EXPECT_LT(e_slow, 0.6);
}

namespace {

struct Rebound {
  double vt;     // tangential velocity of the centre after the impact [m/s]
  double vn;     // normal velocity after [m/s]
  double omega;  // spin about the axis normal to the plane of incidence [rad/s]
};

// A sphere hits the floor z = 0 with normal speed vn0 and tangential vt0 along x.
Rebound oblique(double vt0, double vn0, double mu, double kt_ratio, double restitution) {
  SimulationSettings s;
  s.gravity = {0, 0, 0};
  s.contact.law = "linear";
  s.contact.normal_stiffness = 1e5;
  s.contact.tangential_stiffness = 1e5 * kt_ratio;
  s.contact.restitution = restitution;
  s.contact.friction = mu;
  s.time.safety_factor = 0.005;
  s.walls.push_back(PlaneWall{"floor", {0, 0, 0}, {0, 0, 1}, {}});
  ParticleStore p;
  p.add({.z = radius * 1.001, .vx = vt0, .vz = -vn0, .radius = radius, .density = density});
  Simulation sim(s, std::move(p));
  bool touched = false;
  for (int k = 0; k < 1000000; ++k) {
    sim.step();
    const bool now = sim.wall_contact_count() > 0;
    touched = touched || now;
    if (touched && !now) {
      break;
    }
  }
  const auto& q = sim.particles();
  return {q.vx[0], q.vz[0], q.wy[0]};
}

}  // namespace

TEST(ObliqueImpact, GrossSlidingMatchesTheRigidBodyImpulse) {
  // Large incidence angle: the contact slides throughout (Maw, Barber & Fawcett's
  // regime psi > 4 kt-ratio dependent limit). Tangential impulse mu (1+e) m vn0:
  //   vt' = vt0 - mu (1 + e_n) vn0,  omega' = (5/2) mu (1 + e_n) vn0 / r.
  const double vn0 = 0.1;
  const double vt0 = 1.0;
  const double mu = 0.3;
  const Rebound r = oblique(vt0, vn0, mu, 2.0 / 7.0, 0);
  const double e_n = r.vn / vn0;
  EXPECT_NEAR(e_n, 1.0, 2e-3);
  const double impulse = mu * (1 + e_n) * vn0;
  EXPECT_NEAR(r.vt, vt0 - impulse, 1e-3 * vt0);
  EXPECT_NEAR(std::abs(r.omega), 2.5 * impulse / radius, 1e-2 * 2.5 * impulse / radius);
}

TEST(ObliqueImpact, StickingLimitMatchesTheTangentialOscillator) {
  // mu -> infinity: no slip; the contact point's tangential velocity obeys
  // v_c'' = -kt (1/m + r^2/I) v_c = -(7/2)(kt/m) v_c, so after the normal contact
  // time t_c = pi sqrt(m/kn) it is v_c0 cos(w_t t_c) (MBF's no-slip limit for
  // linear springs). The centre: vt' = vt0 + (2/7)(v_c' - v_c0).
  const double vn0 = 0.1;
  const double vt0 = 0.05;
  const double ratio = 0.5;
  const Rebound r = oblique(vt0, vn0, 1e6, ratio, 0);
  const double m = sphere_mass(radius);
  const double t_c = std::numbers::pi * std::sqrt(m / 1e5);
  const double w_t = std::sqrt(3.5 * 1e5 * ratio / m);
  const double vc_end = vt0 * std::cos(w_t * t_c);
  const double vt_expected = vt0 + 2.0 / 7.0 * (vc_end - vt0);
  EXPECT_NEAR(r.vt, vt_expected, 0.01 * vt0);
  // Reversal of the contact-point velocity (v_c = v + omega x r, omega about y):
  const double vc_measured = r.vt - r.omega * radius;
  EXPECT_NEAR(vc_measured, vc_end, 0.02 * vt0);
}

TEST(Friction, SlidingSphereEndsRollingAtFiveSeventhsOfItsSpeed) {
  SimulationSettings s;
  s.contact.law = "linear";
  s.contact.normal_stiffness = 1e5;
  s.contact.restitution = 0.3;
  s.contact.friction = 0.4;
  s.time.safety_factor = 0.05;
  s.walls.push_back(PlaneWall{"floor", {0, 0, 0}, {0, 0, 1}, {}});
  const double m = sphere_mass(radius);
  const double rest = radius - m * 9.81 / 1e5;  // resting overlap
  ParticleStore p;
  p.add({.z = rest, .vx = 0.5, .radius = radius, .density = density});
  Simulation sim(s, std::move(p));
  // Sliding lasts v0 / (3.5 mu g) = 0.036 s; run well past it.
  const auto steps = static_cast<std::uint64_t>(0.08 / sim.timestep());
  sim.run(steps);
  const auto& q = sim.particles();
  EXPECT_NEAR(q.vx[0], 0.5 * 5.0 / 7.0, 0.005 * 0.5);
  EXPECT_NEAR(q.wy[0] * radius, q.vx[0], 0.005 * 0.5);  // rolling without slip
}

TEST(EnergyConservation, UndampedElasticCollisionsKeepEnergyOver1e5Steps) {
  // Spheres in a closed box, no gravity, no damping, no friction: kinetic plus
  // spring energy is conserved; measured when no contact is active the energy
  // is purely kinetic.
  SimulationSettings s = no_gravity_linear(1e5, 0);
  s.time.safety_factor = 0.005;
  const double l = 0.012;
  for (int axis = 0; axis < 3; ++axis) {
    Vec3 n;
    (axis == 0 ? n.x : axis == 1 ? n.y : n.z) = 1;
    s.walls.push_back(PlaneWall{"lo", {0, 0, 0}, n, {}});
    s.walls.push_back(PlaneWall{"hi", {l, l, l}, -n, {}});
  }
  ParticleStore p;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      for (int k = 0; k < 3; ++k) {
        p.add({.x = 0.002 + 0.004 * i, .y = 0.002 + 0.004 * j, .z = 0.002 + 0.004 * k,
               .vx = u(rng), .vy = u(rng), .vz = u(rng), .radius = radius, .density = density});
      }
    }
  }
  Simulation sim(s, std::move(p));
  const double e0 = sim.kinetic_energy();
  double worst = 0;
  int samples = 0;
  for (int k = 0; k < 100000; ++k) {
    sim.step();
    if (sim.contact_count() == 0 && sim.wall_contact_count() == 0) {
      worst = std::max(worst, std::abs(sim.kinetic_energy() - e0) / e0);
      ++samples;
    }
  }
  EXPECT_GT(samples, 1000);
  EXPECT_LT(worst, 1e-6);
}

TEST(SettledBed, FloorForceEqualsTheWeight) {
  SimulationSettings s;
  s.contact.law = "linear";
  s.contact.normal_stiffness = 1e5;
  s.contact.restitution = 0.5;
  s.contact.friction = 0.5;
  // No local damping: Cundall's damping is an external force on each sphere
  // (it breaks action = reaction), so while a bed creeps it carries part of the
  // weight; viscous contact damping does not (docs/physics.md).
  s.local_damping = 0;
  s.threads = 1;
  const double l = 0.013;
  s.walls.push_back(PlaneWall{"floor", {0, 0, 0}, {0, 0, 1}, {}});
  s.walls.push_back(PlaneWall{"x_lo", {0, 0, 0}, {1, 0, 0}, {}});
  s.walls.push_back(PlaneWall{"x_hi", {l, 0, 0}, {-1, 0, 0}, {}});
  s.walls.push_back(PlaneWall{"y_lo", {0, 0, 0}, {0, 1, 0}, {}});
  s.walls.push_back(PlaneWall{"y_hi", {0, l, 0}, {0, -1, 0}, {}});
  ParticleStore p;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> jitter(-0.0001, 0.0001);
  std::uniform_real_distribution<double> size(0.8, 1.2);
  double weight = 0;
  for (int k = 0; k < 6; ++k) {
    for (int i = 0; i < 5; ++i) {
      for (int j = 0; j < 5; ++j) {
        const double r = radius * size(rng);
        p.add({.x = 0.0013 + 0.0026 * i + jitter(rng), .y = 0.0013 + 0.0026 * j + jitter(rng),
               .z = 0.0013 + 0.0026 * k, .radius = r, .density = density});
        weight += sphere_mass(r) * 9.81;
      }
    }
  }
  Simulation sim(s, std::move(p));
  sim.run(static_cast<std::uint64_t>(0.3 / sim.timestep()));
  // Settled: what still moves are a few rattlers rolling on the floor (no
  // rolling resistance), so the walls' forces are averaged over 0.05 s. They
  // carry the weight: the floor most of it, the frictional side walls the rest
  // (Janssen); horizontal forces cancel.
  Vec3 total;
  double floor = 0;
  const auto window = static_cast<std::uint64_t>(0.05 / sim.timestep());
  for (std::uint64_t k = 0; k < window; ++k) {
    sim.step();
    for (std::size_t w = 0; w < 5; ++w) {
      total += sim.wall_force(w) * (1.0 / static_cast<double>(window));
    }
    floor += sim.wall_force(0).z / static_cast<double>(window);
  }
  EXPECT_LT(sim.kinetic_energy(), 1e-4 * weight * 0.0026);
  EXPECT_NEAR(-total.z, weight, 2e-3 * weight);
  EXPECT_GT(-floor, 0.8 * weight);
  EXPECT_NEAR(total.x, 0.0, 2e-3 * weight);
  EXPECT_NEAR(total.y, 0.0, 2e-3 * weight);
}
