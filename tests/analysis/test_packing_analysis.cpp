// Hand-checkable cases for the packing quantities (DESIGN.md section 4).
#include "crushdem/analysis/packing_analysis.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

namespace {

using crushdem::analysis::ContactPair;
using crushdem::analysis::ParticleSet;

double sphere_volume(double d) { return std::numbers::pi / 6.0 * d * d * d; }

ParticleSet spheres(const std::vector<double>& diameters) {
  ParticleSet set;
  for (double d : diameters) {
    set.diameter.push_back(d);
    set.volume.push_back(sphere_volume(d));
  }
  return set;
}

}  // namespace

namespace crushdem::analysis {

TEST(Volumetrics, KnownContainer) {
  // A 2 x 3 x 4 box (V_T = 24) holding solids of volume 2 and 4.
  ParticleSet set;
  set.diameter = {1.0, 1.5};
  set.volume = {2.0, 4.0};
  const Volumetrics v = volumetrics(set, 2.0 * 3.0 * 4.0);
  EXPECT_DOUBLE_EQ(v.v_solid, 6.0);
  EXPECT_DOUBLE_EQ(v.v_total, 24.0);
  EXPECT_DOUBLE_EQ(v.v_voids, 18.0);
  EXPECT_DOUBLE_EQ(v.voids_ratio, 3.0);
  EXPECT_DOUBLE_EQ(v.porosity, 0.75);
}

TEST(Volumetrics, SpheresInEnclosingSphere) {
  // One sphere of radius 1 inside a sphere of radius 2: n = 1 - 1/8, e = 7.
  const Volumetrics v = volumetrics(spheres({2.0}), 4.0 / 3.0 * std::numbers::pi * 8.0);
  EXPECT_NEAR(v.porosity, 0.875, 1e-15);
  EXPECT_NEAR(v.voids_ratio, 7.0, 1e-13);
}

TEST(Coordination, SeveralContactPointsBetweenOnePair) {
  // Pair (0,1) touches at 3 points (clumps), pair (2,0) at one.
  const std::vector<ContactPair> contacts = {{0, 1}, {1, 0}, {0, 1}, {2, 0}};
  const Coordination z = coordination(4, contacts);
  EXPECT_EQ(z.contact_points, (std::vector<std::uint32_t>{4, 3, 1, 0}));
  EXPECT_EQ(z.distinct_neighbours, (std::vector<std::uint32_t>{2, 1, 1, 0}));
  EXPECT_DOUBLE_EQ(z.mean_contact_points, 2.0 * 4.0 / 4.0);
  EXPECT_DOUBLE_EQ(z.mean_distinct_neighbours, 2.0 * 2.0 / 4.0);
}

TEST(Coordination, RejectsSelfContactAndUnknownParticle) {
  EXPECT_THROW(coordination(3, {{1, 1}}), std::invalid_argument);
  EXPECT_THROW(coordination(3, {{0, 3}}), std::invalid_argument);
}

TEST(SmallestParticles, UniformSetIsAllSmallest) {
  // Every neighbour has the same size, so Z_sm = Z_bg = 0 for all: V_sm* = 1.
  const ParticleSet set = spheres({2e-3, 2e-3, 2e-3, 2e-3});
  const SmallestParticles s = smallest_particles(set, {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {0, 2}});
  EXPECT_EQ(s.count, 4U);
  EXPECT_DOUBLE_EQ(s.v_sm_star, 1.0);
  EXPECT_EQ(s.z_smaller, (std::vector<std::uint32_t>{0, 0, 0, 0}));
  EXPECT_EQ(s.z_bigger, (std::vector<std::uint32_t>{0, 0, 0, 0}));
}

TEST(SmallestParticles, SphereTouchingOnlyBiggerOnesIsSmallest) {
  // Particle 0 (d = 0.5) sits among three of d = 1.
  const ParticleSet set = spheres({0.5, 1.0, 1.0, 1.0});
  const SmallestParticles s = smallest_particles(set, {{0, 1}, {0, 2}, {3, 0}, {1, 2}});
  EXPECT_EQ(s.z_smaller[0], 0U);
  EXPECT_EQ(s.z_bigger[0], 3U);
  EXPECT_TRUE(s.is_smallest[0]);
  // Each big one has one smaller neighbour and none bigger: not smallest.
  for (std::size_t p = 1; p < 4; ++p) {
    EXPECT_EQ(s.z_smaller[p], 1U) << p;
    EXPECT_EQ(s.z_bigger[p], 0U) << p;
    EXPECT_FALSE(s.is_smallest[p]) << p;
  }
  EXPECT_EQ(s.count, 1U);
  EXPECT_DOUBLE_EQ(s.v_sm, sphere_volume(0.5));
  EXPECT_NEAR(s.v_sm_star, 0.125 / 3.125, 1e-15);
}

TEST(SmallestParticles, BigSphereWithThreeSmallerAndOneBiggerIsNot) {
  // 0: d = 1 touching 1..3 (d = 0.5) and 4 (d = 2): Z_sm = 3 > Z_bg = 1.
  const ParticleSet set = spheres({1.0, 0.5, 0.5, 0.5, 2.0});
  const SmallestParticles s = smallest_particles(set, {{0, 1}, {2, 0}, {0, 3}, {4, 0}});
  EXPECT_EQ(s.z_smaller[0], 3U);
  EXPECT_EQ(s.z_bigger[0], 1U);
  EXPECT_FALSE(s.is_smallest[0]);
  EXPECT_TRUE(s.is_smallest[1]);
  EXPECT_TRUE(s.is_smallest[2]);
  EXPECT_TRUE(s.is_smallest[3]);
  EXPECT_FALSE(s.is_smallest[4]);  // Z_sm = 1 > Z_bg = 0
  EXPECT_EQ(s.count, 3U);
  // V_sm* = 3 (0.5^3) / (1 + 3 (0.5^3) + 2^3) = 0.375 / 9.375
  EXPECT_NEAR(s.v_sm_star, 0.04, 1e-15);
}

TEST(SmallestParticles, RattlerIsSmallestWhateverItsSize) {
  // Particle 2 is the biggest but touches nothing: 0 <= 0.
  const ParticleSet set = spheres({1.0, 0.5, 3.0});
  const SmallestParticles s = smallest_particles(set, {{0, 1}});
  EXPECT_FALSE(s.is_smallest[0]);
  EXPECT_TRUE(s.is_smallest[1]);
  EXPECT_TRUE(s.is_smallest[2]);
  EXPECT_DOUBLE_EQ(s.v_sm, sphere_volume(0.5) + sphere_volume(3.0));
}

TEST(SmallestParticles, EveryContactPointCounts) {
  // A clump pair touching at 3 points gives 3 to Z, not 1: particle 0 touches
  // 1 (smaller) at 3 points and 2 (bigger) at 2 points, so Z_sm = 3 > Z_bg = 2.
  const ParticleSet set = spheres({1.0, 0.5, 2.0});
  const SmallestParticles s = smallest_particles(set, {{0, 1}, {0, 1}, {1, 0}, {0, 2}, {2, 0}});
  EXPECT_EQ(s.z_smaller[0], 3U);
  EXPECT_EQ(s.z_bigger[0], 2U);
  EXPECT_FALSE(s.is_smallest[0]);
}

TEST(SmallestParticles, SizesWithinToleranceCountInNeither) {
  const ParticleSet set = spheres({1.0, 1.0 + 1e-12});
  const SmallestParticles loose = smallest_particles(set, {{0, 1}}, 1e-9);
  EXPECT_EQ(loose.z_smaller[1], 0U);
  EXPECT_EQ(loose.z_bigger[0], 0U);
  EXPECT_EQ(loose.count, 2U);
  const SmallestParticles exact = smallest_particles(set, {{0, 1}}, 0.0);
  EXPECT_EQ(exact.z_smaller[1], 1U);
  EXPECT_EQ(exact.z_bigger[0], 1U);
  EXPECT_EQ(exact.count, 1U);
  EXPECT_TRUE(exact.is_smallest[0]);
}

TEST(OlderCriteria, LowCoordinationAndPhysicallySmallest) {
  // Particle 0 has 6 contacts (> 5); the others 1 or 2.
  const ParticleSet set = spheres({2.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.5});
  const std::vector<ContactPair> contacts = {{0, 1}, {0, 2}, {0, 3}, {0, 4},
                                             {0, 5}, {0, 6}, {5, 6}};
  const CriterionVolume low = low_coordination_particles(set, contacts, 5);
  EXPECT_EQ(low.count, 6U);
  const double v_solid = 8.0 + 4.0 + 2 * 0.125;  // in units of pi/6
  EXPECT_NEAR(low.volume_star, (4.0 + 0.25) / v_solid, 1e-15);
  const CriterionVolume finest = physically_smallest_class(set);
  EXPECT_EQ(finest.count, 2U);
  EXPECT_NEAR(finest.volume_star, 0.25 / v_solid, 1e-15);
}

TEST(ParticleSizeDistribution, TwoSizesPercentFinerByMass) {
  // 10 particles of d = 1 (volume 1 each) and 2 of d = 2 (volume 8 each):
  // mass finer than or equal to d = 1 is 10 / 26 of the total.
  ParticleSet set;
  for (int k = 0; k < 10; ++k) {
    set.diameter.push_back(1.0);
    set.volume.push_back(1.0);
  }
  for (int k = 0; k < 2; ++k) {
    set.diameter.push_back(2.0);
    set.volume.push_back(8.0);
  }
  const auto psd = particle_size_distribution(set);
  ASSERT_EQ(psd.size(), 2U);
  EXPECT_DOUBLE_EQ(psd[0].diameter, 1.0);
  EXPECT_EQ(psd[0].count, 10U);
  EXPECT_NEAR(psd[0].percent_finer, 100.0 * 10.0 / 26.0, 1e-12);
  EXPECT_EQ(psd[0].number_larger, 2U);
  EXPECT_DOUBLE_EQ(psd[1].diameter, 2.0);
  EXPECT_EQ(psd[1].count, 2U);
  EXPECT_DOUBLE_EQ(psd[1].percent_finer, 100.0);
  EXPECT_EQ(psd[1].number_larger, 0U);
  EXPECT_EQ(distinct_sizes(set), 2U);
}

TEST(ParticleSizeDistribution, GroupsRelativeToTheFirstValueOfAClass) {
  // With tolerance 1e-3: 1.0006 is within 1e-3 of 1.0, 1.0012 is not (even
  // though it is within 1e-3 of 1.0006), so it starts a new class.
  ParticleSet set;
  set.diameter = {1.0012, 1.0, 1.0006};
  set.volume = {1.0, 1.0, 1.0};
  const auto psd = particle_size_distribution(set, 1e-3);
  ASSERT_EQ(psd.size(), 2U);
  EXPECT_DOUBLE_EQ(psd[0].diameter, 1.0);
  EXPECT_EQ(psd[0].count, 2U);
  EXPECT_EQ(psd[0].number_larger, 1U);
  EXPECT_EQ(psd[1].count, 1U);
  EXPECT_EQ(distinct_sizes(set, 1e-3), 2U);
  EXPECT_EQ(distinct_sizes(set, 0.0), 3U);
}

namespace {

// An exact power law N(L > d) = d^-2.5 sampled at d_m = (2^m)^(-1/2.5),
// m = 1..11, where N(L > d_m) = 2^m: 2^m particles of size d_m (m >= 1) and
// 2 particles of size 1 (the largest, N = 0). Volumes are irrelevant to N.
ParticleSet exact_power_law_set() {
  ParticleSet set;
  auto add = [&set](double d, int count) {
    for (int k = 0; k < count; ++k) {
      set.diameter.push_back(d);
      set.volume.push_back(sphere_volume(d));
    }
  };
  add(1.0, 2);
  for (int m = 1; m <= 11; ++m) {
    add(std::pow(std::pow(2.0, m), -1.0 / 2.5), 1 << m);
  }
  return set;
}

}  // namespace

TEST(FractalDimension, ExactPowerLawOverAGivenRange) {
  const ParticleSet set = exact_power_law_set();
  const FractalFit fit = fit_fractal_dimension(set, 1e-3, 1.0);
  EXPECT_EQ(fit.points, 11U);  // d = 1 has N = 0 and is not fitted
  EXPECT_NEAR(fit.dimension, 2.5, 1e-12);
  EXPECT_NEAR(fit.r2, 1.0, 1e-12);
  EXPECT_NEAR(fit.dimension_stderr, 0.0, 1e-9);
  EXPECT_NEAR(fit.d_hi, std::pow(2.0, -0.4), 1e-15);
  EXPECT_NEAR(fit.d_lo, std::pow(2.0, -4.4), 1e-15);
  EXPECT_NEAR(fit.decades, 4.0 * std::log10(2.0), 1e-12);
  EXPECT_FALSE(fit.d_lo_automatic);
  EXPECT_FALSE(fit.d_hi_automatic);
}

TEST(FractalDimension, AutomaticRangeOnExactPowerLaw) {
  // d_hi: largest size with N(L > d) >= 10 is d_4 (N = 16); the data are
  // exactly straight, so every candidate passes and d_lo = d_11, the finest.
  const FractalFit fit = fit_fractal_dimension(exact_power_law_set());
  EXPECT_TRUE(fit.d_lo_automatic);
  EXPECT_TRUE(fit.d_hi_automatic);
  EXPECT_EQ(fit.points, 8U);
  EXPECT_NEAR(fit.d_hi, std::pow(16.0, -0.4), 1e-15);
  EXPECT_NEAR(fit.d_lo, std::pow(2048.0, -0.4), 1e-15);
  EXPECT_NEAR(fit.decades, 0.4 * 7.0 * std::log10(2.0), 1e-12);
  EXPECT_NEAR(fit.dimension, 2.5, 1e-12);
  EXPECT_NEAR(fit.r2, 1.0, 1e-12);
  EXPECT_NEAR(fit.bend_decades, 0.0, 1e-9);
}

TEST(FractalDimension, AutomaticRangeDropsAnIncompleteFineTail) {
  // Five particles far finer than the rest: an incomplete tail. Its point
  // N(L > d) = 4096 at d = 2^-5.4 lies 0.45 decades below the power law
  // (2^13.5); a range including it bends, so the rule must stop at d_11.
  ParticleSet set = exact_power_law_set();
  for (int k = 0; k < 5; ++k) {
    set.diameter.push_back(std::pow(2.0, -5.4));
    set.volume.push_back(sphere_volume(std::pow(2.0, -5.4)));
  }
  const FractalFit automatic = fit_fractal_dimension(set);
  EXPECT_NEAR(automatic.d_lo, std::pow(2048.0, -0.4), 1e-15);
  EXPECT_NEAR(automatic.dimension, 2.5, 1e-12);
  const FractalFit everything = fit_fractal_dimension(set, 1e-6, 1.0);
  EXPECT_EQ(everything.points, 12U);
  EXPECT_GT(std::abs(everything.dimension - 2.5), 0.01);
  EXPECT_LT(everything.r2, 1.0 - 1e-4);
  EXPECT_GT(everything.bend_decades, 0.05);
}

TEST(FractalDimension, UniformSetHasNoFit) {
  const FractalFit fit = fit_fractal_dimension(spheres({1.0, 1.0, 1.0}));
  EXPECT_EQ(fit.points, 0U);
  EXPECT_TRUE(std::isnan(fit.dimension));
}

TEST(Fits, ThroughOriginExactData) {
  const OriginFit fit = fit_through_origin({1.0, 2.0, 3.0}, {3.0, 6.0, 9.0});
  EXPECT_DOUBLE_EQ(fit.slope, 3.0);
  EXPECT_DOUBLE_EQ(fit.r2, 1.0);
  EXPECT_EQ(fit.points, 3U);
}

TEST(Fits, ThroughOriginNoisyData) {
  // c = sum(xy)/sum(x^2) = 27/14; SS_res = sum(y^2) - c sum(xy) = 54 - 729/14
  // = 27/14; SS_tot about mean 4 = 6; R^2 = 1 - 27/84 = 19/28.
  const OriginFit fit = fit_through_origin({1.0, 2.0, 3.0}, {2.0, 5.0, 5.0});
  EXPECT_NEAR(fit.slope, 27.0 / 14.0, 1e-15);
  EXPECT_NEAR(fit.r2, 19.0 / 28.0, 1e-15);
}

TEST(Fits, StraightLineExactAndNoisy) {
  const LineFit exact = fit_line({0.0, 1.0, 2.0, 3.0}, {1.0, 3.0, 5.0, 7.0});
  EXPECT_DOUBLE_EQ(exact.slope, 2.0);
  EXPECT_DOUBLE_EQ(exact.intercept, 1.0);
  EXPECT_DOUBLE_EQ(exact.r2, 1.0);
  // x = 0,1,2; y = 0,2,1: slope 1/2, intercept 1/2, SS_res = 3/2, SS_tot = 2,
  // R^2 = 1/4, stderr = sqrt(SS_res / (n - 2) / Sxx) = sqrt(3/4).
  const LineFit noisy = fit_line({0.0, 1.0, 2.0}, {0.0, 2.0, 1.0});
  EXPECT_NEAR(noisy.slope, 0.5, 1e-15);
  EXPECT_NEAR(noisy.intercept, 0.5, 1e-15);
  EXPECT_NEAR(noisy.r2, 0.25, 1e-15);
  EXPECT_NEAR(noisy.slope_stderr, std::sqrt(0.75), 1e-15);
}

}  // namespace crushdem::analysis
