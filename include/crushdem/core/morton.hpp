#pragma once
// Morton (Z-order) keys of points: the bits of three 21-bit cell coordinates
// interleaved, so that points close in space get close keys. Used to order
// spheres in memory (the engine's spatial sort, the Apollonian search tree).
#include <algorithm>
#include <cstdint>

namespace crushdem {

// Spreads the low 21 bits of v so that bit k moves to bit 3k.
[[nodiscard]] constexpr std::uint64_t spread_bits_3d(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

// Key of a point whose coordinates are given as fractions u in [0, 1] of a box
// (clamped), on a 2^21 grid per axis.
[[nodiscard]] inline std::uint64_t morton_key(double ux, double uy, double uz) {
  auto cell = [](double u) { return static_cast<std::uint64_t>(std::clamp(u, 0.0, 1.0) * 2097151.0); };
  return spread_bits_3d(cell(ux)) | spread_bits_3d(cell(uy)) << 1 | spread_bits_3d(cell(uz)) << 2;
}

}  // namespace crushdem
