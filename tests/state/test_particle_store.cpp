// Stable handles survive removals; stale handles are detected; masses are real.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "crushdem/state/particle_store.hpp"

using crushdem::state::ParticleHandle;
using crushdem::state::ParticleStore;

TEST(ParticleStore, MassAndMomentOfASolidSphere) {
  ParticleStore p;
  p.add({.radius = 0.001, .density = 2650});
  const double m = 2650 * 4.0 / 3.0 * std::numbers::pi * 1e-9;
  EXPECT_NEAR(p.mass[0], m, 1e-15 * m);
  EXPECT_NEAR(p.moment[0], 0.4 * m * 1e-6, 1e-15 * m * 1e-6);
  EXPECT_DOUBLE_EQ(p.inv_inertial_mass[0], 1.0 / p.mass[0]);
}

TEST(ParticleStore, RemovalMovesTheLastSlotAndKeepsHandles) {
  ParticleStore p;
  const ParticleHandle a = p.add({.x = 1, .radius = 1, .density = 1});
  const ParticleHandle b = p.add({.x = 2, .radius = 1, .density = 1});
  const ParticleHandle c = p.add({.x = 3, .radius = 1, .density = 1});
  const auto moved = p.remove(a);
  ASSERT_TRUE(moved.has_value());
  EXPECT_EQ(*moved, 2u);  // c moved from slot 2 into slot 0
  EXPECT_EQ(p.size(), 2u);
  EXPECT_FALSE(p.alive(a));
  ASSERT_TRUE(p.slot_of(c).has_value());
  EXPECT_EQ(*p.slot_of(c), 0u);
  EXPECT_DOUBLE_EQ(p.x[*p.slot_of(c)], 3.0);
  EXPECT_DOUBLE_EQ(p.x[*p.slot_of(b)], 2.0);
  EXPECT_EQ(p.handle[0], c);
}

TEST(ParticleStore, RecycledIndexGetsANewGenerationSoStaleHandlesFail) {
  ParticleStore p;
  const ParticleHandle a = p.add({.radius = 1, .density = 1});
  p.remove(a);
  const ParticleHandle b = p.add({.radius = 2, .density = 1});
  EXPECT_EQ(b.index, a.index);
  EXPECT_NE(b.generation, a.generation);
  EXPECT_NE(b.key(), a.key());
  EXPECT_FALSE(p.slot_of(a).has_value());
  EXPECT_TRUE(p.slot_of(b).has_value());
  EXPECT_FALSE(p.slot_of(ParticleHandle{}).has_value());
  EXPECT_FALSE(p.slot_of(ParticleHandle{57, 0}).has_value());
}

TEST(ParticleStore, RemovingTheLastSlotMovesNothing) {
  ParticleStore p;
  p.add({.radius = 1, .density = 1});
  const ParticleHandle b = p.add({.radius = 1, .density = 1});
  EXPECT_FALSE(p.remove(b).has_value());
  EXPECT_EQ(p.size(), 1u);
}
