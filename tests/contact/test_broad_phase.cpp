// Tests of the hierarchical-grid broad phase against the O(N^2) reference:
// exact equality of the candidate lists on seeded random sets (size ratios 1 to
// 1000, dense and sparse domains, touching, overlapping and coincident pairs,
// negative coordinates, spheres on cell boundaries), the Verlet-skin rebuild
// criterion, and determinism across thread counts.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "crushdem/contact/broad_phase.hpp"

namespace crushdem::contact {
namespace {

struct Spheres {
  std::vector<double> x, y, z, r;
  void add(double px, double py, double pz, double pr) {
    x.push_back(px);
    y.push_back(py);
    z.push_back(pz);
    r.push_back(pr);
  }
  [[nodiscard]] SphereView view() const { return {x.data(), y.data(), z.data(), r.data(), x.size()}; }
};

constexpr double kPi = 3.14159265358979323846;

// n spheres, radii log-uniform in [r_min, r_min * ratio], centres uniform in a
// cube around `centre` sized for the nominal packing fraction phi (overlaps
// allowed, so beds are dense in centres); then every 40th sphere gets an exactly
// touching neighbour along x and every 97th a coincident twin.
Spheres random_set(std::size_t n, double ratio, double phi, std::uint32_t seed,
                   double centre = -0.01, double r_min = 1e-3) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<double> radii(n);
  double volume = 0;
  for (double& radius : radii) {
    radius = r_min * std::exp(unit(rng) * std::log(ratio));
    volume += 4.0 / 3.0 * kPi * radius * radius * radius;
  }
  const double side = std::cbrt(volume / phi);
  Spheres s;
  for (std::size_t i = 0; i < n; ++i) {
    s.add(centre + side * (unit(rng) - 0.5), centre + side * (unit(rng) - 0.5),
          centre + side * (unit(rng) - 0.5), radii[i]);
    if (i % 40 == 0) s.add(s.x[i] + s.r[i] + radii[i], s.y[i], s.z[i], radii[i]);
    if (i % 97 == 0) s.add(s.x[i], s.y[i], s.z[i], radii[i] * 0.5);
  }
  return s;
}

std::vector<CandidatePair> grid_pairs(const Spheres& s, double skin, int threads = 1) {
  BroadPhase broad({skin, threads});
  broad.build(s.view());
  return broad.pairs();
}

void expect_sorted_unique(const std::vector<CandidatePair>& pairs) {
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    ASSERT_LT(pairs[k].i, pairs[k].j);
    if (k > 0) {
      const bool increasing = pairs[k - 1].i < pairs[k].i ||
                              (pairs[k - 1].i == pairs[k].i && pairs[k - 1].j < pairs[k].j);
      ASSERT_TRUE(increasing) << "at " << k;
    }
  }
}

void expect_same(const std::vector<CandidatePair>& a, const std::vector<CandidatePair>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a[k].i, b[k].i) << "at " << k;
    ASSERT_EQ(a[k].j, b[k].j) << "at " << k;
  }
}

struct Case {
  double ratio;
  double skin;
};

class BroadPhaseRandom : public ::testing::TestWithParam<Case> {};

TEST_P(BroadPhaseRandom, EqualsBruteForce) {
  const Case c = GetParam();
  const Spheres s = random_set(3000, c.ratio, 0.6, 1234 + static_cast<std::uint32_t>(c.ratio));
  const auto reference = brute_force_pairs(s.view(), c.skin);
  ASSERT_GT(reference.size(), s.x.size() / 2);  // dense enough to matter
  BroadPhase broad({c.skin, 1});
  broad.build(s.view());
  expect_sorted_unique(broad.pairs());
  expect_same(broad.pairs(), reference);
  if (c.ratio >= 100) {
    EXPECT_GE(broad.levels(), 6);
  }
  if (c.ratio == 1) {
    EXPECT_LE(broad.levels(), 2);  // the spheres and their half-size twins
  }
}

INSTANTIATE_TEST_SUITE_P(SizeRatios, BroadPhaseRandom,
                         ::testing::Values(Case{1, 0.5e-3}, Case{10, 0.5e-3}, Case{100, 0.5e-3},
                                           Case{1000, 0.5e-3}, Case{1, 0}, Case{10, 0},
                                           Case{100, 0}, Case{1000, 0}),
                         [](const ::testing::TestParamInfo<Case>& param_info) {
                           const Case& c = param_info.param;
                           return "ratio" + std::to_string(static_cast<int>(c.ratio)) +
                                  (c.skin > 0 ? "_skin" : "_noskin");
                         });

TEST(BroadPhase, PerSphereHalfSkinsEqualBruteForce) {
  // Each sphere its own half skin (adaptive skin): a pair is a candidate when
  // its gap is below h_i + h_j. Half skins from 0 to 4 mm (most at 0.25 mm, as
  // the adaptive skin gives slow spheres h0 and a few fast ones up to 8 h0),
  // over size ratios 1 to 1000, on 1 and 2 threads: the grid's list equals
  // the brute force's.
  for (const double ratio : {1.0, 20.0, 1000.0}) {
    const Spheres s = random_set(3000, ratio, 0.6, 4321 + static_cast<std::uint32_t>(ratio));
    std::mt19937_64 rng(99);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::vector<double> h(s.x.size());
    for (double& v : h) {
      const double u = unit(rng);
      v = u < 0.05 ? 0.0 : u < 0.9 ? 0.25e-3 : 0.25e-3 + 3.75e-3 * unit(rng);
    }
    SphereView view = s.view();
    view.half_skin = h.data();
    const auto reference = brute_force_pairs(view, 0);
    ASSERT_GT(reference.size(), brute_force_pairs(s.view(), 0.5e-3).size());  // the big skins count
    for (const int threads : {1, 2}) {
      BroadPhase broad({0, threads});
      broad.build(view);
      expect_sorted_unique(broad.pairs());
      expect_same(broad.pairs(), reference);
    }
  }
}

TEST(BroadPhase, PerSphereHalfSkinIsEachPairsSumOfHalfSkins) {
  // Two spheres of radius 1 mm, gap 0.3 mm: a candidate for h = 0.1 + 0.21 mm,
  // not for 0.1 + 0.19 mm; a uniform skin of 0.5 mm (2 x 0.25) keeps them.
  Spheres s;
  s.add(0, 0, 0, 1e-3);
  s.add(2.3e-3, 0, 0, 1e-3);
  std::vector<double> h{0.1e-3, 0.21e-3};
  SphereView view = s.view();
  view.half_skin = h.data();
  BroadPhase broad({0, 1});
  broad.build(view);
  EXPECT_EQ(broad.pairs().size(), 1u);
  EXPECT_EQ(brute_force_pairs(view, 0).size(), 1u);
  h[1] = 0.19e-3;
  broad.build(view);
  EXPECT_TRUE(broad.pairs().empty());
  EXPECT_TRUE(brute_force_pairs(view, 0).empty());
  EXPECT_EQ(brute_force_pairs(s.view(), 0.5e-3).size(), 1u);
}

TEST(BroadPhase, NeedsRebuildAtEachSpheresOwnHalfSkin) {
  const double h0 = 0.2e-3;
  Spheres s = random_set(500, 4, 0.5, 22);
  std::vector<double> h(s.x.size(), h0);
  h[17] = 3 * h0;
  SphereView view = s.view();
  view.half_skin = h.data();
  BroadPhase broad({0, 1});
  broad.build(view);
  EXPECT_FALSE(broad.needs_rebuild(view));
  EXPECT_TRUE(broad.needs_rebuild(s.view()));  // uniform now: another list
  Spheres moved = s;
  SphereView moved_view = moved.view();
  moved_view.half_skin = h.data();
  moved.x[17] += 2.9 * h0;  // within its own 3 h0
  EXPECT_FALSE(broad.needs_rebuild(moved_view));
  moved.x[17] = s.x[17] + 3.1 * h0;
  EXPECT_TRUE(broad.needs_rebuild(moved_view));
  moved.x[17] = s.x[17];
  moved.x[18] += 1.1 * h0;  // beyond its h0
  EXPECT_TRUE(broad.needs_rebuild(moved_view));
  moved.x[18] = s.x[18];
  std::vector<double> other = h;
  other[5] *= 1.5;
  moved_view.half_skin = other.data();
  EXPECT_TRUE(broad.needs_rebuild(moved_view));  // a changed half skin
}

TEST(BroadPhase, SpheresOfOneGroupNeverPair) {
  // Groups as clumps' members: the spheres in one 20 mm cube share a group,
  // every fifth sphere is in none. The grid's list equals the brute force's
  // with groups, and the ungrouped list less its same-group pairs, on 1 and 2
  // threads, with size ratio 10 (several levels, so coarse searches too).
  const Spheres s = random_set(3000, 10, 0.6, 77);
  std::vector<std::uint32_t> group(s.x.size());
  for (std::size_t i = 0; i < group.size(); ++i) {
    const auto cell = [](double v) { return static_cast<std::uint32_t>(std::floor(v / 20e-3) + 1000); };
    group[i] = i % 5 == 0 ? SphereView::no_group
                          : cell(s.x[i]) * 1000003u + cell(s.y[i]) * 1009u + cell(s.z[i]);
  }
  SphereView view = s.view();
  view.group = group.data();
  const double skin = 0.5e-3;
  std::vector<CandidatePair> filtered;
  std::size_t same = 0;
  for (const auto& p : brute_force_pairs(s.view(), skin)) {
    const bool together = group[p.i] != SphereView::no_group && group[p.i] == group[p.j];
    same += together ? 1 : 0;
    if (!together) filtered.push_back(p);
  }
  ASSERT_GT(same, 500u);  // the groups matter
  expect_same(brute_force_pairs(view, skin), filtered);
  for (int threads : {1, 2}) {
    BroadPhase broad({skin, threads});
    broad.build(view);
    expect_sorted_unique(broad.pairs());
    expect_same(broad.pairs(), filtered);
  }
}

TEST(BroadPhase, SparseDomainUsesHashedLevelsAndEqualsBruteForce) {
  // Two dense clusters 10 m apart plus fine fragments scattered over the whole
  // span: the fine levels' bounding boxes hold far more cells than spheres.
  Spheres s = random_set(1200, 30, 0.6, 7, -5.0);
  const Spheres far = random_set(1200, 30, 0.6, 8, 5.0);
  for (std::size_t i = 0; i < far.x.size(); ++i) s.add(far.x[i], far.y[i], far.z[i], far.r[i]);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> span(-5.5, 5.5);
  for (int i = 0; i < 400; ++i) s.add(span(rng), span(rng) * 1e-3, span(rng) * 1e-3, 1e-3);
  const double skin = 0.5e-3;
  BroadPhase broad({skin, 2});
  broad.build(s.view());
  EXPECT_GE(broad.hashed_levels(), 1);
  const auto reference = brute_force_pairs(s.view(), skin);
  ASSERT_GT(reference.size(), 1000u);
  expect_same(broad.pairs(), reference);
}

TEST(BroadPhase, SpheresOnCellBoundaries) {
  // A lattice whose spacing is the interaction diameter: neighbours sit exactly
  // one cell apart and gaps straddle the skin by rounding.
  const double radius = 1e-3;
  const double skin = 0.5e-3;
  Spheres s;
  for (int i = -6; i < 6; ++i) {
    for (int j = -6; j < 6; ++j) {
      for (int k = -6; k < 6; ++k) {
        s.add(i * (2 * radius + skin), j * (2 * radius + skin), k * 2 * radius, radius);
      }
    }
  }
  for (const double sk : {skin, 0.0, 0.25e-3}) {
    const auto reference = brute_force_pairs(s.view(), sk);
    expect_same(grid_pairs(s, sk), reference);
    if (sk > 0) {
      EXPECT_FALSE(reference.empty());
    }
  }
}

TEST(BroadPhase, EmptyAndSingleSphere) {
  BroadPhase broad({0.5e-3, 0});
  Spheres empty;
  broad.build(empty.view());
  EXPECT_TRUE(broad.pairs().empty());
  EXPECT_EQ(broad.levels(), 0);
  EXPECT_EQ(broad.builds(), 1u);
  Spheres one;
  one.add(-1.0, 2.0, -3.0, 1e-3);
  broad.build(one.view());
  EXPECT_TRUE(broad.pairs().empty());
  EXPECT_EQ(broad.levels(), 1);
  EXPECT_EQ(broad.builds(), 2u);
  EXPECT_TRUE(brute_force_pairs(one.view(), 0.5e-3).empty());
}

TEST(BroadPhase, PointsAndCoincidentSpheres) {
  // Zero radii with zero skin (no cell size from the spheres) and all centres equal.
  Spheres points;
  for (int i = 0; i < 50; ++i) points.add(0.1 * i, -0.2 * i, 0, 0);
  expect_same(grid_pairs(points, 0), brute_force_pairs(points.view(), 0));
  expect_same(grid_pairs(points, 0.15), brute_force_pairs(points.view(), 0.15));
  Spheres same;
  for (int i = 0; i < 20; ++i) same.add(1, 1, 1, 1e-3 * (1 + i));
  const auto pairs = grid_pairs(same, 0);
  EXPECT_EQ(pairs.size(), 20u * 19u / 2u);
  expect_same(pairs, brute_force_pairs(same.view(), 0));
}

TEST(BroadPhase, NeedsRebuildAroundHalfTheSkin) {
  const double skin = 0.4e-3;
  Spheres s = random_set(500, 4, 0.5, 21);
  BroadPhase broad({skin, 1});
  EXPECT_TRUE(broad.needs_rebuild(s.view()));  // never built
  broad.build(s.view());
  EXPECT_FALSE(broad.needs_rebuild(s.view()));
  const double diagonal = 1 / std::sqrt(3.0);
  Spheres moved = s;
  moved.x[17] += 0.49 * skin * diagonal;
  moved.y[17] -= 0.49 * skin * diagonal;
  moved.z[17] += 0.49 * skin * diagonal;
  EXPECT_FALSE(broad.needs_rebuild(moved.view()));
  moved.x[17] = s.x[17] + 0.51 * skin * diagonal;
  moved.y[17] = s.y[17] - 0.51 * skin * diagonal;
  moved.z[17] = s.z[17] + 0.51 * skin * diagonal;
  EXPECT_TRUE(broad.needs_rebuild(moved.view()));
  Spheres grown = s;
  grown.r[3] *= 1.0000001;
  EXPECT_TRUE(broad.needs_rebuild(grown.view()));
  Spheres more = s;
  more.add(0, 0, 0, 1e-3);
  EXPECT_TRUE(broad.needs_rebuild(more.view()));
  broad.build(moved.view());
  EXPECT_FALSE(broad.needs_rebuild(moved.view()));
  EXPECT_EQ(broad.builds(), 2u);
}

TEST(BroadPhase, ZeroSkinAlwaysRebuilds) {
  const Spheres s = random_set(200, 2, 0.5, 5);
  BroadPhase broad({0, 1});
  broad.build(s.view());
  EXPECT_TRUE(broad.needs_rebuild(s.view()));
}

TEST(BroadPhase, ListStaysValidWhileNoSphereMovedHalfTheSkin) {
  // The Verlet guarantee: after moves below skin/2 every touching pair is still a candidate.
  const double skin = 0.5e-3;
  const Spheres s = random_set(2000, 10, 0.6, 33);
  BroadPhase broad({skin, 2});
  broad.build(s.view());
  std::mt19937_64 rng(34);
  std::normal_distribution<double> normal(0.0, 1.0);
  Spheres moved = s;
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    double d[3] = {normal(rng), normal(rng), normal(rng)};
    const double length = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    const double step = 0.499 * skin / length;
    moved.x[i] += d[0] * step;
    moved.y[i] += d[1] * step;
    moved.z[i] += d[2] * step;
  }
  ASSERT_FALSE(broad.needs_rebuild(moved.view()));
  const auto touching = brute_force_pairs(moved.view(), 0);
  ASSERT_FALSE(touching.empty());
  const auto& candidates = broad.pairs();
  std::size_t k = 0;
  for (const CandidatePair& p : touching) {
    while (k < candidates.size() &&
           (candidates[k].i < p.i || (candidates[k].i == p.i && candidates[k].j < p.j))) {
      ++k;
    }
    ASSERT_LT(k, candidates.size());
    ASSERT_TRUE(candidates[k].i == p.i && candidates[k].j == p.j) << p.i << " " << p.j;
  }
}

TEST(BroadPhase, DeterministicAcrossThreadCounts) {
  for (const double ratio : {1.0, 100.0}) {
    const Spheres s = random_set(3000, ratio, 0.6, 77);
    const auto one = grid_pairs(s, 0.5e-3, 1);
    const auto two = grid_pairs(s, 0.5e-3, 2);
    ASSERT_FALSE(one.empty());
    expect_same(one, two);
    BroadPhase broad({0.5e-3, 2});
    broad.build(s.view());
    broad.build(s.view());  // reused buffers give the same answer
    expect_same(broad.pairs(), one);
  }
}

TEST(BroadPhase, MovesKeepTheState) {
  const Spheres s = random_set(300, 3, 0.6, 3);
  BroadPhase a({0.5e-3, 1});
  a.build(s.view());
  const auto expected = a.pairs();
  BroadPhase b(std::move(a));
  expect_same(b.pairs(), expected);
  BroadPhase c;
  c = std::move(b);
  expect_same(c.pairs(), expected);
  EXPECT_EQ(c.builds(), 1u);
}

}  // namespace
}  // namespace crushdem::contact
