#pragma once
// Broad phase: candidate pairs of spheres that may touch within the next steps.
//
// A hierarchical grid (Ogarko & Luding 2012, "A fast multilevel algorithm for
// contact detection of arbitrarily polydisperse objects", the HGrid of
// MercuryDPM): level L has cubic cells of size h_L = h_0 * 2^L, and a sphere
// lives in the finest level whose cell is at least its interaction diameter
// (2 r + skin). Pairs are searched from each sphere towards its own level
// (neighbouring cells) and the coarser levels only (cells its expanded box
// overlaps), so the cost per sphere does not grow with the size ratio.
//
// Verlet skin: the candidate list holds every pair whose surface gap is below
// `skin`; it stays valid until some sphere has moved by more than skin / 2
// since the last build (needs_rebuild checks it), so most steps reuse it.
// Per-sphere skins (SphereView::half_skin): sphere i brings a half skin h_i,
// a pair is kept when its gap is below h_i + h_j, and the list stays valid
// until some sphere has moved more than its own h_i (a fast sphere can take a
// larger one, so that it does not force the whole list's rebuild every few
// steps; docs/broad-phase.md).
#include <cstddef>
#include <cstdint>
#include <vector>

namespace crushdem::contact {

struct CandidatePair {
  std::uint32_t i;  // slot of the first sphere, i < j
  std::uint32_t j;
};

struct BroadPhaseSettings {
  double skin = 0;  // [m] extra gap within which pairs are kept (Verlet skin), >= 0
  int threads = 0;  // OpenMP threads for the build; 0 = library default
};

// Positions and radii by slot (structure of arrays); all the same length.
struct SphereView {
  const double* x;
  const double* y;
  const double* z;
  const double* radius;
  std::size_t count;
  // Optional: two spheres of the same group never pair, unless the group is
  // no_group (a clump's members: ParticleStore::clump, whose "no clump" is
  // the same value). Filtered before the pairs are sorted, so a clump's many
  // members cost the build their distance tests only.
  const std::uint32_t* group = nullptr;
  static constexpr std::uint32_t no_group = 0xFFFFFFFFu;
  // Optional: each sphere's half skin h_i >= 0 [m] (then BroadPhaseSettings::skin
  // is not used); without it every sphere has skin / 2.
  const double* half_skin = nullptr;
};

class BroadPhase {
public:
  explicit BroadPhase(const BroadPhaseSettings& settings = {});
  ~BroadPhase();
  BroadPhase(const BroadPhase&) = delete;
  BroadPhase& operator=(const BroadPhase&) = delete;
  BroadPhase(BroadPhase&&) noexcept;
  BroadPhase& operator=(BroadPhase&&) noexcept;

  // Rebuilds the grid and the candidate list from scratch and remembers the
  // positions for needs_rebuild(). Pairs are returned sorted by (i, j), so the
  // result is deterministic whatever the thread count.
  void build(const SphereView& spheres);

  // True if some sphere moved more than skin/2 (its half skin) from its
  // position at the last build, or the number of spheres / any radius / any
  // half skin changed.
  [[nodiscard]] bool needs_rebuild(const SphereView& spheres) const;

  [[nodiscard]] const std::vector<CandidatePair>& pairs() const;
  [[nodiscard]] std::size_t builds() const;  // number of builds so far
  [[nodiscard]] int levels() const;          // grid levels used by the last build (non-empty ones)
  [[nodiscard]] int hashed_levels() const;   // of those, sparse levels kept in a hash table

private:
  struct Impl;
  Impl* impl_;
};

// Reference: all pairs with gap < skin by brute force, O(N^2), sorted (tests only).
std::vector<CandidatePair> brute_force_pairs(const SphereView& spheres,
                                             double skin);  // honours group and half_skin

}  // namespace crushdem::contact
