// Apollonian packing: the paper's numbers, and invariants checked independently
// of the generator (tangency recomputed from coordinates, overlaps through a
// hierarchical grid of our own, the tetrahedral symmetry through a hash).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>
#include <tuple>
#include <unordered_map>
#include <vector>

#include "crushdem/packing/apollonian.hpp"

namespace {

using crushdem::packing::ApollonianPacking;
using crushdem::packing::ApollonianSchedule;
using crushdem::packing::ApollonianSettings;
using crushdem::packing::generate_apollonian;
using crushdem::packing::GenerationReport;

ApollonianPacking iterations(int n) {
  ApollonianSettings settings;
  settings.generations = n;
  return generate_apollonian(settings);
}

const ApollonianPacking& nine_iterations() {
  static const ApollonianPacking packing = iterations(9);
  return packing;
}

double gap(const ApollonianPacking& p, std::uint32_t a, std::uint32_t b) {
  const double d = std::hypot(p.x[a] - p.x[b], p.y[a] - p.y[b], p.z[a] - p.z[b]);
  if (a == 0 || b == 0) {  // internal tangency with the enclosing sphere
    const std::uint32_t s = a == 0 ? b : a;
    return p.radius[0] - p.radius[s] - d;
  }
  return d - p.radius[a] - p.radius[b];
}

}  // namespace

TEST(Apollonian, InitialConfigurationIsMutuallyTangent) {
  const auto p = iterations(0);
  ASSERT_EQ(p.particle_count(), 4u);
  EXPECT_NEAR(p.enclosing_radius(), 1.0 + std::sqrt(1.5), 1e-14);
  for (std::uint32_t a = 0; a < 5; ++a) {
    for (std::uint32_t b = a + 1; b < 5; ++b) {
      EXPECT_NEAR(gap(p, a, b), 0.0, 1e-14) << a << "-" << b;
    }
  }
  EXPECT_EQ(p.particle_contact_count(), 6u);
}

TEST(Apollonian, FirstIterationsByHand) {
  // Iteration 1 fills the 5 voids of the initial Descartes configuration:
  // the central sphere, radius sqrt(3/2) - 1, and 4 outer ones.
  const auto p = iterations(1);
  ASSERT_EQ(p.particle_count(), 9u);
  const double central = std::sqrt(1.5) - 1.0;
  int found = 0;
  for (std::size_t i = 5; i < p.radius.size(); ++i) {
    if (std::abs(p.radius[i] - central) < 1e-12) {
      ++found;
      EXPECT_NEAR(std::hypot(p.x[i], p.y[i], p.z[i]), 0.0, 1e-12);
    }
  }
  EXPECT_EQ(found, 1);
  // Iteration 2: 20 new spheres; the hexlets around each window close at once,
  // so each of them touches one sphere of another branch (20 extra contacts).
  const auto q = iterations(2);
  EXPECT_EQ(q.particle_count(), 29u);
}

TEST(Apollonian, ReproducesThePaperAfterNineIterations) {
  const auto& p = nine_iterations();
  // de Bono & McDowell, Section 4.3: 473,039 spheres, 4 of d = 2, 24 of the
  // smallest size d ~ 0.001824, over 10,000 distinct sizes.
  EXPECT_EQ(p.particle_count(), 473039u);
  const double r_min = *std::min_element(p.radius.begin() + 1, p.radius.end());
  EXPECT_NEAR(2 * r_min, 0.001824, 0.0000005);
  int smallest = 0;
  int biggest = 0;
  for (std::size_t i = 1; i < p.radius.size(); ++i) {
    smallest += p.radius[i] <= r_min * (1 + 1e-9) ? 1 : 0;
    biggest += p.radius[i] >= 1 - 1e-9 ? 1 : 0;
  }
  EXPECT_EQ(smallest, 24);
  EXPECT_EQ(biggest, 4);
  // "Over 10,000 different sizes": radii that differ at all in floating point.
  // Grouped with a physical tolerance (symmetric partners computed along
  // different reflection paths differ by rounding only) there are 8,765 sizes;
  // docs/apollonian.md discusses the difference.
  std::vector<double> sorted(p.radius.begin() + 1, p.radius.end());
  std::sort(sorted.begin(), sorted.end());
  std::size_t bitwise = 1;
  std::size_t physical = 1;
  double group_start = sorted[0];
  for (std::size_t i = 1; i < sorted.size(); ++i) {
    bitwise += sorted[i] != sorted[i - 1] ? 1 : 0;
    if (sorted[i] > group_start * (1 + 1e-9)) {
      ++physical;
      group_start = sorted[i];
    }
  }
  EXPECT_GT(bitwise, 10000u);
  EXPECT_EQ(physical, 8765u);
}

TEST(Apollonian, EveryListedContactIsATangencyAndSymmetric) {
  const auto& p = nine_iterations();
  std::size_t ends = 0;
  for (std::uint32_t a = 0; a < p.neighbours.size(); ++a) {
    for (std::uint32_t b : p.neighbours[a]) {
      ASSERT_NE(a, b);
      const double scale = std::min(p.radius[a], p.radius[b]);
      ASSERT_LE(std::abs(gap(p, a, b)), 1e-9 * scale) << a << "-" << b;
      ASSERT_TRUE(std::binary_search(p.neighbours[b].begin(), p.neighbours[b].end(), a));
      ++ends;
    }
  }
  EXPECT_EQ(ends % 2, 0u);
  // Every particle touches at least the 4 spheres of the void it filled.
  for (std::size_t i = 1; i < p.neighbours.size(); ++i) {
    ASSERT_GE(p.neighbours[i].size(), 4u) << i;
  }
}

// No two spheres overlap, none leaves the enclosing sphere, and no tangency is
// missing from the contact list - checked with a hierarchical grid written here,
// independent of the generator's search tree: level L holds spheres with radius
// in (2^-(L+1), 2^-L]; a sphere is compared with every sphere of its own and
// coarser levels in the cells its extent reaches.
TEST(Apollonian, NoOverlapNoEscapeNoMissedTangencyThroughAGrid) {
  const auto p = iterations(8);
  const double tol = 1e-9;
  const int levels = 12;
  struct Cell {
    int level;
    std::int64_t i, j, k;
    bool operator<(const Cell& o) const {
      return std::tie(level, i, j, k) < std::tie(o.level, o.i, o.j, o.k);
    }
  };
  auto level_of = [&](double r) {
    return std::clamp(static_cast<int>(std::floor(-std::log2(r))), 0, levels - 1);
  };
  auto cell_size = [](int level) { return 2.0 * std::ldexp(1.0, -level); };
  std::map<Cell, std::vector<std::uint32_t>> grid;
  for (std::uint32_t s = 1; s < p.radius.size(); ++s) {
    const int level = level_of(p.radius[s]);
    const double h = cell_size(level);
    grid[{level, static_cast<std::int64_t>(std::floor(p.x[s] / h)),
          static_cast<std::int64_t>(std::floor(p.y[s] / h)),
          static_cast<std::int64_t>(std::floor(p.z[s] / h))}]
        .push_back(s);
  }
  std::size_t tangencies = 0;
  for (std::uint32_t s = 1; s < p.radius.size(); ++s) {
    ASSERT_GE(gap(p, 0, s), -tol * p.radius[s]) << "sphere " << s << " leaves the container";
    const int own = level_of(p.radius[s]);
    for (int level = 0; level <= own; ++level) {
      const double h = cell_size(level);
      const double reach = p.radius[s] + h / 2;  // bigger spheres: radius <= h/2
      const auto lo = [&](double c) { return static_cast<std::int64_t>(std::floor((c - reach) / h)); };
      const auto hi = [&](double c) { return static_cast<std::int64_t>(std::floor((c + reach) / h)); };
      for (auto i = lo(p.x[s]); i <= hi(p.x[s]); ++i) {
        for (auto j = lo(p.y[s]); j <= hi(p.y[s]); ++j) {
          for (auto k = lo(p.z[s]); k <= hi(p.z[s]); ++k) {
            const auto it = grid.find({level, i, j, k});
            if (it == grid.end()) {
              continue;
            }
            for (std::uint32_t t : it->second) {
              if (t == s || (level == own && t < s)) {
                continue;  // each same-level pair once
              }
              const double g = gap(p, s, t);
              const double allowed = tol * std::min(p.radius[s], p.radius[t]);
              ASSERT_GE(g, -allowed) << "spheres " << s << " and " << t << " overlap";
              if (g <= allowed) {
                ++tangencies;
                ASSERT_TRUE(std::binary_search(p.neighbours[s].begin(), p.neighbours[s].end(), t))
                    << "tangency " << s << "-" << t << " missing from the contact list";
              }
            }
          }
        }
      }
    }
  }
  EXPECT_EQ(tangencies, p.particle_contact_count());
}

// The start has the symmetry of the regular tetrahedron (order 24): the images of
// every sphere under those 24 maps are spheres of the packing, so every size
// occurs a number of times that is a sum of orbit sizes (1, 4, 6, 12, 24).
TEST(Apollonian, TetrahedralSymmetry) {
  const auto p = iterations(7);
  auto key = [](double x, double y, double z) {
    return std::array<long long, 3>{std::llround(x * 1e8), std::llround(y * 1e8),
                                    std::llround(z * 1e8)};
  };
  std::set<std::array<long long, 3>> centres;
  for (std::size_t s = 1; s < p.radius.size(); ++s) {
    centres.insert(key(p.x[s], p.y[s], p.z[s]));
  }
  // T_d for vertices (+,+,+), (+,-,-), (-,+,-), (-,-,+): coordinate permutations
  // times sign flips of an even number of axes.
  const std::array<std::array<int, 3>, 6> perms{
      {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};
  const std::array<std::array<int, 3>, 4> signs{{{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}}};
  std::size_t images_missing = 0;
  for (std::size_t s = 1; s < p.radius.size(); ++s) {
    const double c[3] = {p.x[s], p.y[s], p.z[s]};
    for (const auto& perm : perms) {
      for (const auto& sign : signs) {
        const auto image = key(sign[0] * c[perm[0]], sign[1] * c[perm[1]], sign[2] * c[perm[2]]);
        images_missing += centres.count(image) == 0 ? 1 : 0;
      }
    }
  }
  EXPECT_EQ(images_missing, 0u);
  // Orbits of T_d have 1 (the centre), 4 (3-fold axes), 6, 12 or 24 members;
  // in this packing every size class is the centre, the 4 unit spheres, or a
  // union of orbits of 6, 12 and 24.
  std::vector<double> sorted(p.radius.begin() + 1, p.radius.end());
  std::sort(sorted.begin(), sorted.end());
  std::vector<int> multiplicities;
  for (std::size_t i = 0; i < sorted.size();) {
    std::size_t j = i;
    while (j < sorted.size() && sorted[j] <= sorted[i] * (1 + 1e-9)) {
      ++j;
    }
    multiplicities.push_back(static_cast<int>(j - i));
    i = j;
  }
  EXPECT_EQ(std::count(multiplicities.begin(), multiplicities.end(), 1), 1);
  EXPECT_EQ(multiplicities.back(), 4);  // the four unit spheres
  for (int m : multiplicities) {
    EXPECT_TRUE(m == 1 || m == 4 || m % 6 == 0) << "a size occurs " << m << " times";
  }
}

TEST(Apollonian, WordLengthGenerationCountsDuplicatesOfTheHexletRelation) {
  // Words of length 3: 5*4*4 = 80 reduced words, but S_i S_j S_i = S_j S_i S_j
  // (the hexlet) makes 10 pairs of them the same configuration, and that
  // configuration holds no new sphere: 80 - 20 = 60 new spheres.
  ApollonianSettings settings;
  settings.schedule = ApollonianSchedule::word_length;
  settings.generations = 3;
  std::vector<std::size_t> new_spheres;
  const auto p = generate_apollonian(
      settings, [&](const ApollonianPacking&, const GenerationReport& r) {
        new_spheres.push_back(r.new_spheres);
      });
  EXPECT_EQ(new_spheres, (std::vector<std::size_t>{0, 5, 20, 60}));
  EXPECT_EQ(p.particle_count(), 89u);
  // The stricter generation is a subset of the iterations schedule.
  EXPECT_LT(p.particle_count(), iterations(3).particle_count());
}

TEST(Apollonian, MinRadiusGivesExactlyTheSpheresAboveTheThreshold) {
  auto threshold = [](double r_min) {
    ApollonianSettings settings;
    settings.schedule = ApollonianSchedule::min_radius;
    settings.min_radius = r_min;
    return generate_apollonian(settings);
  };
  auto centre_keys = [](const ApollonianPacking& p, double r_min) {
    std::set<std::array<long long, 3>> keys;
    for (std::size_t s = 1; s < p.radius.size(); ++s) {
      if (p.radius[s] >= r_min) {
        keys.insert({std::llround(p.x[s] * 1e8), std::llround(p.y[s] * 1e8),
                     std::llround(p.z[s] * 1e8)});
      }
    }
    return keys;
  };
  const auto coarse = threshold(0.02);
  const auto fine = threshold(0.01);
  EXPECT_EQ(coarse.stopped_by, "min_radius");
  EXPECT_EQ(coarse.particle_count(), 26183u);
  for (std::size_t s = 1; s < coarse.radius.size(); ++s) {
    ASSERT_GE(coarse.radius[s], 0.02);
  }
  // Refining the threshold adds only smaller spheres: the finer packing cut at
  // 0.02 is exactly the coarse one.
  const auto coarse_keys = centre_keys(coarse, 0.02);
  EXPECT_EQ(centre_keys(fine, 0.02), coarse_keys);
  // The iteration schedule is not a threshold packing: after 9 iterations deep
  // cusps still miss spheres bigger than 0.02 (23,615 of the 26,183), but every
  // sphere it has above 0.02 belongs to the threshold packing.
  const auto iterated = centre_keys(nine_iterations(), 0.02);
  EXPECT_EQ(iterated.size(), 23615u);
  EXPECT_TRUE(std::includes(coarse_keys.begin(), coarse_keys.end(), iterated.begin(),
                            iterated.end()));
}

TEST(Apollonian, SphereCapStopsBeforeAGenerationThatWouldPassIt) {
  ApollonianSettings settings;
  settings.generations = 9;
  settings.max_spheres = 10000;
  const auto p = generate_apollonian(settings);
  EXPECT_EQ(p.particle_count(), 7289u);  // 6 iterations; the 7th would make 29,159
  EXPECT_EQ(p.stopped_by, "max_spheres");
}

TEST(Apollonian, DeterministicAcrossThreadCounts) {
  ApollonianSettings one;
  one.generations = 7;
  one.threads = 1;
  ApollonianSettings two = one;
  two.threads = 2;
  const auto a = generate_apollonian(one);
  const auto b = generate_apollonian(two);
  ASSERT_EQ(a.radius.size(), b.radius.size());
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.radius, b.radius);
  EXPECT_EQ(a.neighbours, b.neighbours);
}
