// Random samples of spheres and clumps: no overlap (checked by brute force over
// all pairs of sub-spheres), containment, the requested counts, sizes and shape
// fractions, uniform orientations, determinism, and the errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "crushdem/core/error.hpp"
#include "crushdem/geometry/shape_template.hpp"
#include "crushdem/packing/random_sample.hpp"

namespace {

using crushdem::InputError;
using crushdem::Quaternion;
using crushdem::Vec3;
using crushdem::geometry::load_shape_template;
using crushdem::geometry::ShapeTemplate;
using crushdem::packing::BoxRegion;
using crushdem::packing::CylinderRegion;
using crushdem::packing::PlacedBody;
using crushdem::packing::random_sample;
using crushdem::packing::RandomSampleSettings;

constexpr double kPi = 3.14159265358979323846;

ShapeTemplate shape(const std::string& name) {
  return load_shape_template(std::filesystem::path(CRUSHDEM_SOURCE_DIR) / "examples" / "shapes" /
                             (name + ".toml"));
}

std::vector<ShapeTemplate> shapes(const std::vector<std::string>& names) {
  std::vector<ShapeTemplate> out;
  out.reserve(names.size());
  for (const auto& n : names) {
    out.push_back(shape(n));
  }
  return out;
}

// A world sub-sphere and the body it belongs to, computed here from the
// template (not through the library's world_spheres).
struct WorldSphere {
  Vec3 centre;
  double radius = 0;
  std::size_t body = 0;
};

std::vector<WorldSphere> all_spheres(const std::vector<ShapeTemplate>& templates,
                                     const std::vector<PlacedBody>& bodies) {
  std::vector<WorldSphere> out;
  for (std::size_t b = 0; b < bodies.size(); ++b) {
    const auto& body = bodies[b];
    const auto& t = templates.at(body.shape);
    const double scale = body.diameter / t.equivalent_diameter();
    for (const auto& s : t.spheres()) {
      out.push_back(
          {body.position + body.orientation.rotate(scale * s.centre), scale * s.radius, b});
    }
  }
  return out;
}

// The smallest surface gap between sub-spheres of different bodies, as a
// fraction of the smaller radius, over all pairs.
double smallest_relative_gap(const std::vector<WorldSphere>& spheres) {
  double smallest = 1e300;
  for (std::size_t i = 0; i < spheres.size(); ++i) {
    for (std::size_t j = i + 1; j < spheres.size(); ++j) {
      const auto& a = spheres[i];
      const auto& b = spheres[j];
      if (a.body == b.body) {
        continue;
      }
      const double gap = crushdem::norm(a.centre - b.centre) - a.radius - b.radius;
      smallest = std::min(smallest, gap / std::min(a.radius, b.radius));
    }
  }
  return smallest;
}

void expect_inside(const BoxRegion& box, const std::vector<WorldSphere>& spheres) {
  for (const auto& s : spheres) {
    const Vec3& p = s.centre;
    const double r = s.radius;
    ASSERT_TRUE(p.x - r >= box.lo.x && p.x + r <= box.hi.x && p.y - r >= box.lo.y &&
                p.y + r <= box.hi.y && p.z - r >= box.lo.z && p.z + r <= box.hi.z)
        << "body " << s.body << " at " << p.x << " " << p.y << " " << p.z << " r " << r;
  }
}

void expect_inside(const CylinderRegion& c, const std::vector<WorldSphere>& spheres) {
  for (const auto& s : spheres) {
    const double rho = std::hypot(s.centre.x - c.centre_x, s.centre.y - c.centre_y);
    ASSERT_LE(rho + s.radius, c.radius * (1 + 1e-15)) << "body " << s.body;
    ASSERT_GE(s.centre.z - s.radius, c.z_lo) << "body " << s.body;
    ASSERT_LE(s.centre.z + s.radius, c.z_hi) << "body " << s.body;
  }
}

void expect_unit_quaternions(const std::vector<PlacedBody>& bodies) {
  for (const auto& b : bodies) {
    ASSERT_NEAR(b.orientation.norm(), 1.0, 1e-14);
  }
}

bool bitwise_equal(const std::vector<PlacedBody>& a, const std::vector<PlacedBody>& b) {
  if (a.size() != b.size()) {
    return false;
  }
  const auto bits = [](const PlacedBody& p) {
    return std::array<std::uint64_t, 8>{std::bit_cast<std::uint64_t>(p.diameter),
                                        std::bit_cast<std::uint64_t>(p.position.x),
                                        std::bit_cast<std::uint64_t>(p.position.y),
                                        std::bit_cast<std::uint64_t>(p.position.z),
                                        std::bit_cast<std::uint64_t>(p.orientation.w),
                                        std::bit_cast<std::uint64_t>(p.orientation.x),
                                        std::bit_cast<std::uint64_t>(p.orientation.y),
                                        std::bit_cast<std::uint64_t>(p.orientation.z)};
  };
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].shape != b[i].shape || bits(a[i]) != bits(b[i])) {
      return false;
    }
  }
  return true;
}

// The key of the InputError random_sample throws ("" if none).
std::string error_key(const std::vector<ShapeTemplate>& templates,
                      const RandomSampleSettings& settings) {
  try {
    (void)random_sample(templates, settings, "test.toml");
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("test.toml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(e.key()), std::string::npos) << e.what();
    return e.key();
  }
  return "";
}

RandomSampleSettings box_settings(std::size_t count, double side, double d) {
  RandomSampleSettings s;
  s.region = BoxRegion{{0, 0, 0}, {side, side, side}};
  s.count = count;
  s.d_min = d;
  s.d_max = d;
  s.seed = 7;
  return s;
}

}  // namespace

TEST(RandomSample, MonodisperseSpheresInBox) {
  const auto templates = shapes({"sphere"});
  auto settings = box_settings(500, 12.0, 1.0);
  settings.region = BoxRegion{{-2, 1, 3}, {10, 13, 15}};
  const auto bodies = random_sample(templates, settings, "test.toml");
  ASSERT_EQ(bodies.size(), 500u);
  for (const auto& b : bodies) {
    EXPECT_EQ(b.shape, 0u);
    EXPECT_EQ(b.diameter, 1.0);
  }
  const auto spheres = all_spheres(templates, bodies);
  expect_inside(std::get<BoxRegion>(settings.region), spheres);
  EXPECT_GE(smallest_relative_gap(spheres), 0.0);
  expect_unit_quaternions(bodies);
  EXPECT_NEAR(crushdem::packing::solid_fraction(templates, bodies, settings.region),
              500 * kPi / 6 / (12.0 * 12.0 * 12.0), 1e-14);
}

TEST(RandomSample, PolydisperseClumpMixtureInBox) {
  const auto templates = shapes({"sphere", "A", "B", "C", "D1"});
  auto settings = box_settings(2000, 16.0, 1.0);
  settings.d_min = 0.6;
  settings.d_max = 1.4;
  settings.shape_fractions = {1, 2, 1, 3, 1};  // any scale: 1/8, 2/8, 1/8, 3/8, 1/8
  const auto bodies = random_sample(templates, settings, "test.toml");
  ASSERT_EQ(bodies.size(), 2000u);

  // Diameters within the range, placed largest first, spread over the range.
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    EXPECT_GE(bodies[i].diameter, 0.6);
    EXPECT_LE(bodies[i].diameter, 1.4);
    if (i > 0) {
      EXPECT_LE(bodies[i].diameter, bodies[i - 1].diameter);
    }
  }
  EXPECT_GT(bodies.front().diameter, 1.39);
  EXPECT_LT(bodies.back().diameter, 0.61);
  double mean_d = 0;
  for (const auto& b : bodies) {
    mean_d += b.diameter / 2000;
  }
  EXPECT_NEAR(mean_d, 1.0, 4 * 0.8 / std::sqrt(12.0 * 2000));

  // Number fractions within 4 standard deviations of the binomial.
  std::vector<double> counts(templates.size(), 0);
  for (const auto& b : bodies) {
    ASSERT_LT(b.shape, templates.size());
    counts[b.shape] += 1;
  }
  const double total = 8;
  for (std::size_t k = 0; k < templates.size(); ++k) {
    const double p = settings.shape_fractions[k] / total;
    EXPECT_NEAR(counts[k], 2000 * p, 4 * std::sqrt(2000 * p * (1 - p))) << templates[k].name();
  }

  const auto spheres = all_spheres(templates, bodies);
  expect_inside(std::get<BoxRegion>(settings.region), spheres);
  EXPECT_GE(smallest_relative_gap(spheres), 0.0);
  expect_unit_quaternions(bodies);
}

TEST(RandomSample, TriaxialCellOfShapeCInCylinder) {
  // The preparation of DESIGN.md: 800 clumps of d_e = 2 mm in a cylinder of
  // H/D = 2, here at a solid fraction of 0.3.
  const auto templates = shapes({"C"});
  const double d = 2e-3;
  const double solid = 800 * kPi / 6 * d * d * d;
  const double radius = std::cbrt(solid / 0.3 / (4 * kPi));  // V = pi R^2 (4 R)
  RandomSampleSettings settings;
  const CylinderRegion cylinder{0.01, -0.02, radius, 0.5, 0.5 + 4 * radius};
  settings.region = cylinder;
  settings.count = 800;
  settings.d_min = d;
  settings.d_max = d;
  settings.seed = 2024;
  // 0.3 is close to what random addition reaches in so small a cylinder
  // (D = 9.6 d): bodies may lie against the wall, and many tries are allowed.
  settings.wall_fit = crushdem::packing::WallFit::sub_spheres;
  settings.max_attempts_per_body = 1000000;
  const auto bodies = random_sample(templates, settings, "test.toml");
  ASSERT_EQ(bodies.size(), 800u);
  EXPECT_NEAR(crushdem::packing::solid_fraction(templates, bodies, settings.region), 0.3, 1e-12);
  const auto spheres = all_spheres(templates, bodies);
  expect_inside(cylinder, spheres);
  EXPECT_GE(smallest_relative_gap(spheres), 0.0);
  expect_unit_quaternions(bodies);

  // Some bodies lie against the wall closer than their bounding radius.
  const double reach = templates[0].bounding_radius() * d;
  std::size_t near_wall = 0;
  for (const auto& b : bodies) {
    const double rho =
        std::hypot(b.position.x - cylinder.centre_x, b.position.y - cylinder.centre_y);
    near_wall += (cylinder.radius - rho < reach || b.position.z - cylinder.z_lo < reach ||
                  cylinder.z_hi - b.position.z < reach)
                     ? 1
                     : 0;
  }
  EXPECT_GT(near_wall, 10u);
}

TEST(RandomSample, AnyOrientationKeepsTheBoundingRadiusFromTheWalls) {
  const auto templates = shapes({"B", "C"});
  RandomSampleSettings settings;
  const CylinderRegion cylinder{0, 0, 5, 0, 20};
  settings.region = cylinder;
  settings.count = 400;
  settings.d_min = 0.8;
  settings.d_max = 1.2;
  settings.shape_fractions = {1, 1};
  const auto bodies = random_sample(templates, settings, "test.toml");
  ASSERT_EQ(bodies.size(), 400u);
  for (const auto& b : bodies) {
    const double reach = templates[b.shape].bounding_radius() * b.diameter;
    EXPECT_GE(cylinder.radius - std::hypot(b.position.x, b.position.y), reach * (1 - 1e-12));
    EXPECT_GE(b.position.z - cylinder.z_lo, reach * (1 - 1e-12));
    EXPECT_GE(cylinder.z_hi - b.position.z, reach * (1 - 1e-12));
  }
  const auto spheres = all_spheres(templates, bodies);
  expect_inside(cylinder, spheres);
  EXPECT_GE(smallest_relative_gap(spheres), 0.0);
}

TEST(RandomSample, PrismClumpsInCylinder) {
  const auto templates = shapes({"D1", "B", "sphere"});
  RandomSampleSettings settings;
  const CylinderRegion cylinder{0, 0, 6, -6, 6};
  settings.region = cylinder;
  settings.count = 600;
  settings.d_min = 0.8;
  settings.d_max = 1.2;
  settings.shape_fractions = {0.5, 0.3, 0.2};
  settings.seed = 3;
  const auto bodies = random_sample(templates, settings, "test.toml");
  ASSERT_EQ(bodies.size(), 600u);
  const auto spheres = all_spheres(templates, bodies);
  expect_inside(cylinder, spheres);
  EXPECT_GE(smallest_relative_gap(spheres), 0.0);
}

TEST(RandomSample, MinimumGapIsKept) {
  const auto templates = shapes({"A", "D1"});
  auto settings = box_settings(400, 9.0, 1.0);
  settings.shape_fractions = {1, 1};
  settings.d_min = 0.7;
  settings.min_gap_fraction = 0.25;
  const auto bodies = random_sample(templates, settings, "test.toml");
  ASSERT_EQ(bodies.size(), 400u);
  const double gap = smallest_relative_gap(all_spheres(templates, bodies));
  EXPECT_GE(gap, 0.25 - 1e-12);
  EXPECT_LT(gap, 0.5);  // the constraint is active in a sample this dense
}

TEST(RandomSample, WorldSpheresMatchTheTemplate) {
  const auto templates = shapes({"C"});
  auto settings = box_settings(20, 10.0, 1.5);
  const auto bodies = random_sample(templates, settings, "test.toml");
  const auto mine = all_spheres(templates, bodies);
  std::size_t k = 0;
  for (const auto& body : bodies) {
    for (const auto& s : crushdem::packing::world_spheres(templates[0], body)) {
      ASSERT_LT(k, mine.size());
      EXPECT_NEAR(crushdem::norm(s.centre - mine[k].centre), 0.0, 1e-14);
      EXPECT_DOUBLE_EQ(s.radius, mine[k].radius);
      ++k;
    }
  }
  EXPECT_EQ(k, mine.size());
}

TEST(RandomSample, SameSeedSameSampleOtherSeedOther) {
  const auto templates = shapes({"sphere", "A", "C"});
  auto settings = box_settings(300, 10.0, 1.0);
  settings.d_min = 0.5;
  settings.shape_fractions = {1, 1, 1};
  const auto first = random_sample(templates, settings, "test.toml");
  const auto again = random_sample(templates, settings, "test.toml");
  EXPECT_TRUE(bitwise_equal(first, again));
  settings.seed += 1;
  const auto other = random_sample(templates, settings, "test.toml");
  ASSERT_EQ(other.size(), first.size());
  std::size_t same_positions = 0;
  for (std::size_t i = 0; i < first.size(); ++i) {
    same_positions += first[i].position.x == other[i].position.x ? 1 : 0;
  }
  EXPECT_EQ(same_positions, 0u);
}

TEST(RandomSample, OrientationsAreUniform) {
  // Dilute, so that rejections hardly condition the orientations.
  const auto templates = shapes({"B"});
  auto settings = box_settings(2000, 40.0, 1.0);
  settings.seed = 11;
  const auto bodies = random_sample(templates, settings, "test.toml");
  ASSERT_EQ(bodies.size(), 2000u);
  expect_unit_quaternions(bodies);
  // Haar measure: every entry R_ij = e_i . R e_j of the rotation matrix has
  // mean 0 and mean square 1/3 (standard deviations of the means over 2000
  // bodies: 0.013 and 0.0067).
  const Vec3 axes[] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  for (const auto& axis : axes) {
    Vec3 mean;
    Vec3 mean_square;
    for (const auto& b : bodies) {
      const Vec3 u = b.orientation.rotate(axis);
      mean += u * (1.0 / 2000);
      mean_square += Vec3{u.x * u.x, u.y * u.y, u.z * u.z} * (1.0 / 2000);
    }
    EXPECT_LT(crushdem::norm(mean), 0.05);
    EXPECT_NEAR(mean_square.x, 1.0 / 3.0, 0.03);
    EXPECT_NEAR(mean_square.y, 1.0 / 3.0, 0.03);
    EXPECT_NEAR(mean_square.z, 1.0 / 3.0, 0.03);
  }
}

TEST(RandomSample, TooDenseIsRefusedNamingTheCount) {
  const auto templates = shapes({"sphere"});
  // More solid than the box holds: refused before placement.
  {
    const auto settings = box_settings(1000, 3.0, 1.0);
    try {
      (void)random_sample(templates, settings, "test.toml");
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_EQ(e.key(), "sample.count");
      EXPECT_NE(std::string(e.what()).find("sample.count"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("too dense"), std::string::npos) << e.what();
    }
  }
  // Solid fraction 0.78 < 1, beyond random packing: refused when a body fails.
  {
    auto settings = box_settings(40, 3.0, 1.0);
    settings.max_attempts_per_body = 2000;
    try {
      (void)random_sample(templates, settings, "test.toml");
      FAIL() << "no error";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_EQ(e.key(), "sample.count");
      EXPECT_NE(what.find("sample.count"), std::string::npos) << what;
      EXPECT_NE(what.find("of 40 bodies were placed"), std::string::npos) << what;
      EXPECT_NE(what.find("solid fraction"), std::string::npos) << what;
      EXPECT_NE(what.find("too small or the sample too dense"), std::string::npos) << what;
    }
  }
}

TEST(RandomSample, BadSettingsAreRefusedNamingTheKey) {
  const auto templates = shapes({"sphere", "B"});
  const auto good = box_settings(10, 5.0, 1.0);
  EXPECT_EQ(error_key(templates, good), "");

  auto s = good;
  s.count = 0;
  EXPECT_EQ(error_key(templates, s), "sample.count");
  s = good;
  s.d_min = 0;
  EXPECT_EQ(error_key(templates, s), "sample.d_min");
  s = good;
  s.d_min = -1;
  EXPECT_EQ(error_key(templates, s), "sample.d_min");
  s = good;
  s.d_max = 0.5;
  EXPECT_EQ(error_key(templates, s), "sample.d_max");
  s = good;
  s.d_max = std::nan("");
  EXPECT_EQ(error_key(templates, s), "sample.d_max");
  s = good;
  s.shape_fractions = {1};
  EXPECT_EQ(error_key(templates, s), "sample.shape_fractions");
  s.shape_fractions = {1, -0.5};
  EXPECT_EQ(error_key(templates, s), "sample.shape_fractions");
  s.shape_fractions = {0, 0};
  EXPECT_EQ(error_key(templates, s), "sample.shape_fractions");
  s.shape_fractions = {0, 1};
  EXPECT_EQ(error_key(templates, s), "");
  s = good;
  s.min_gap_fraction = -0.1;
  EXPECT_EQ(error_key(templates, s), "sample.min_gap_fraction");
  s = good;
  s.max_attempts_per_body = 0;
  EXPECT_EQ(error_key(templates, s), "sample.max_attempts_per_body");
  s = good;
  s.region = BoxRegion{{0, 0, 0}, {5, 0, 5}};
  EXPECT_EQ(error_key(templates, s), "sample.region");
  s.region = BoxRegion{{0, 0, 0}, {5, 5, -5}};
  EXPECT_EQ(error_key(templates, s), "sample.region");
  s.region = CylinderRegion{0, 0, 0, 0, 5};
  EXPECT_EQ(error_key(templates, s), "sample.region");
  s.region = CylinderRegion{0, 0, 3, 5, 5};
  EXPECT_EQ(error_key(templates, s), "sample.region");
  s.region = CylinderRegion{0, 0, 3, 0, 5};
  EXPECT_EQ(error_key(templates, s), "");
  EXPECT_EQ(error_key({}, good), "sample.shapes");

  // A body that cannot fit in any orientation: sphere d = 5 fits a 5-box
  // exactly; B (length 1.5 d_e) of d_e = 3.5 does not.
  s = good;
  s.count = 1;
  s.d_min = s.d_max = 5;
  EXPECT_EQ(error_key(templates, s), "");
  s.d_min = s.d_max = 3.5;
  s.shape_fractions = {0, 1};
  EXPECT_EQ(error_key(templates, s), "sample.d_max");
  s.region = CylinderRegion{0, 0, 2, 0, 100};
  s.d_min = s.d_max = 3;  // bounding radius 0.7495 * 3 > 2 (the radius)
  EXPECT_EQ(error_key(templates, s), "sample.d_max");
}
