// Hierarchical-grid broad phase (Ogarko & Luding 2012, Comput. Phys. Commun.
// 183, 931-936; the HGrid of MercuryDPM).
//
// Reach of sphere i: R_i = r_i + h_i, h_i its half skin (skin / 2 for every
// sphere unless SphereView::half_skin gives each its own). A pair is a
// candidate when its surface gap is below the sum of the half skins,
//     |x_i - x_j| - r_i - r_j < h_i + h_j   <=>   |x_i - x_j|^2 < (R_i + R_j)^2,
// evaluated in the squared form by one function (within_reach) that the grid
// and brute_force_pairs share, so the two agree bit for bit. Interaction
// diameter D_i = 2 R_i (2 r_i + skin with a uniform skin).
//
// Levels. With D_max the largest interaction diameter, level k (k = 0 coarsest)
// holds the spheres with D_max / 2^(k+1) < D_i <= D_max / 2^k, i.e. each sphere
// sits in the finest level of the factor-2 ladder h_k = D_max 2^-k whose cell is
// >= D_i. Empty levels are dropped, and each kept level's cell is then shrunk to
// the largest D_i it holds (times 1 + 1e-6 against rounding of cell indices), so
// a monodisperse bed has one level with cells of exactly 2 r + skin.
//
// Search. Two spheres of one level can only be candidates if their cells are
// neighbours (cell >= D_i, D_j >= R_i + R_j); each such pair is visited once
// through the 13-cell half shell plus the own cell. A sphere then searches
// every coarser level M in the box x_i +- (R_i + R_max(M)), which covers at
// most 3 (mostly 2) cells per axis because R_i <= h_M / 2. Finer levels are
// never searched, so a big sphere does not scan the many small cells it covers:
// the work per sphere is O(1) per level, and the number of levels grows only as
// log2 of the size ratio.
//
// Storage. Spheres are counting-sorted by (level, cell) into one flat packed
// array (x, y, z, R), with cell_start offsets; no per-cell allocation, and all
// buffers are kept between builds. A level is dense (an array over the cells of
// the bounding box of its own members, rebuilt each time because the domain is
// not known in advance) when that box has at most 8 cells per member + 4096;
// otherwise (a sparse level: tiny fragments spread through a big domain) its
// occupied cells go into an open-addressing hash table keyed by the packed cell
// coordinates. Dense levels make the half shell and the coarse-level box rows
// contiguous ranges of the packed array (cells are x-fastest).
//
// Output. Pairs are gathered per thread (OpenMP, any schedule), then
// counting-sorted by i and sorted by j inside each row, so the list is sorted by
// (i, j) with i < j and identical for every thread count.
#include "crushdem/contact/broad_phase.hpp"

#include <omp.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

namespace crushdem::contact {
namespace {

// Relative enlargement of cells and search boxes so that rounding in the cell
// index floor((x - origin) / h) never hides a candidate (cell units are at
// most 2^20, so the rounding error is below 1e-9 of a cell).
constexpr double kSafety = 1e-6;
// Cell coordinates fit 21 bits per axis: the cell is at least extent / 2^20.
constexpr int kCoordinateBits = 21;
constexpr double kMaxCellsPerAxis = 1 << 20;
// Dense level if its bounding box has at most this many cells per member (+ the constant).
constexpr double kDenseCellsPerSphere = 8;
constexpr double kDenseCellsExtra = 4096;
// Occupancy bitmap of a hashed level: at most this many bits per member (+ the constant).
constexpr double kBitmapBitsPerSphere = 64;
constexpr double kBitmapBitsExtra = 4096;
constexpr int kRawLevels = 64;
constexpr std::uint64_t kEmptyKey = std::numeric_limits<std::uint64_t>::max();

inline bool within_reach(double dx, double dy, double dz, double reach_i, double reach_j) {
  const double reach = reach_i + reach_j;
  return dx * dx + dy * dy + dz * dz < reach * reach;
}

// R_i = r_i + h_i of slot i.
inline double reach_of(const SphereView& s, std::size_t i, double half_skin) {
  return s.radius[i] + (s.half_skin != nullptr ? s.half_skin[i] : half_skin);
}

struct PackedSphere {
  double x, y, z, r;  // r: the reach R = radius + half skin
};

// Candidates found by one thread; `used` entries of `data` are valid.
struct PairBuffer {
  std::vector<std::uint64_t> data;
  std::size_t used = 0;
  std::vector<std::uint32_t> hits;  // scratch: packed indices of one range's hits
};

struct Level {
  double cell = 0;        // [m] cell edge
  double inv_cell = 0;    // [1/m]
  double max_reach = 0;     // [m] largest reach R in the level
  double max_diameter = 0;     // [m] largest 2 R in the level
  std::array<double, 3> lo{};  // [m] bounding box of the members' centres
  std::array<double, 3> hi{};
  std::array<int, 3> dims{};   // cells per axis
  bool dense = true;
  std::uint32_t first = 0;  // packed range [first, last)
  std::uint32_t last = 0;
  std::size_t cell_offset = 0;  // this level's cells in cell_start
  std::size_t cell_count = 0;   // dense: dims product; hashed: occupied cells
  std::size_t hash_offset = 0;  // this level's slots in hash_key / hash_cell
  std::uint64_t hash_mask = 0;
  int hash_shift = 0;
  // Hashed levels: occupancy bitmap over blocks of 2^block_shift cells per axis,
  // so that searches into empty space (most of a sparse level) skip the hash.
  int block_shift = 0;
  std::array<int, 3> block_dims{};
  std::size_t bitmap_offset = 0;  // in 64-bit words
};

inline std::uint64_t pack_key(int cx, int cy, int cz) {
  return static_cast<std::uint64_t>(cx) | (static_cast<std::uint64_t>(cy) << kCoordinateBits) |
         (static_cast<std::uint64_t>(cz) << (2 * kCoordinateBits));
}

inline std::uint64_t hash_slot(std::uint64_t key, int shift) {
  return (key * 0x9E3779B97F4A7C15ULL) >> shift;
}

inline std::uint64_t ordered_pair(std::uint32_t a, std::uint32_t b) {
  return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
}

// Coarsest-first ladder index of interaction diameter d: floor(log2(d_max / d)).
inline int raw_level(double d_max, double d) {
  if (!(d > 0)) return kRawLevels - 1;
  const double q = d_max / d;
  if (!(q < 0x1p62)) return kRawLevels - 1;
  // floor(log2 q) is the unbiased binary exponent of q (q >= 1 is normal).
  const auto exponent = static_cast<int>((std::bit_cast<std::uint64_t>(q) >> 52) & 0x7FF) - 1023;
  return std::clamp(exponent, 0, kRawLevels - 1);
}

}  // namespace

struct BroadPhase::Impl {
  BroadPhaseSettings settings;
  std::size_t builds = 0;
  std::vector<CandidatePair> pairs;

  // Positions, radii and per-sphere half skins (empty if uniform) at the last
  // build, for needs_rebuild().
  std::vector<double> x0, y0, z0, r0, h0;

  // Grid, rebuilt by every build (buffers reused).
  std::vector<Level> levels;
  std::vector<std::uint8_t> level_of;    // per slot: compact level
  std::vector<std::uint32_t> cell_of;    // per slot: cell id inside its level
  std::vector<std::uint32_t> cell_start;  // all levels' cells, + 1: packed offsets
  std::vector<std::uint32_t> cursor;
  std::vector<std::uint64_t> hash_key;
  std::vector<std::uint32_t> hash_cell;
  std::vector<std::uint64_t> bitmap;
  std::vector<std::uint32_t> tile_of, tile_start, order;  // tile order for hashed levels
  std::vector<PackedSphere> packed;
  std::vector<std::uint32_t> slot;       // packed index -> slot
  int hashed_levels = 0;

  // Output assembly.
  std::vector<PairBuffer> thread_pairs;
  std::vector<std::uint64_t> by_j;
  std::vector<std::uint32_t> row_start;

  void build(const SphereView& s);
  void build_grid(const SphereView& s);
  void find_pairs(int threads, const std::uint32_t* group);  // group: SphereView::group
  void sort_pairs(std::size_t count);

  // Cell id of (cx, cy, cz) in a hashed level, or -1 if the cell is empty.
  [[nodiscard]] std::int64_t find_cell(const Level& level, int cx, int cy, int cz) const {
    const std::uint64_t key = pack_key(cx, cy, cz);
    std::uint64_t h = hash_slot(key, level.hash_shift);
    for (;;) {
      const std::uint64_t k = hash_key[level.hash_offset + h];
      if (k == key) return hash_cell[level.hash_offset + h];
      if (k == kEmptyKey) return -1;
      h = (h + 1) & level.hash_mask;
    }
  }

  [[nodiscard]] std::size_t block_bit(const Level& level, int cx, int cy, int cz) const {
    const int b = level.block_shift;
    return level.bitmap_offset * 64 +
           (static_cast<std::size_t>(cz >> b) * level.block_dims[1] + (cy >> b)) *
               level.block_dims[0] +
           (cx >> b);
  }
  [[nodiscard]] bool block_occupied(const Level& level, int cx, int cy, int cz) const {
    const std::size_t bit = block_bit(level, cx, cy, cz);
    return (bitmap[bit >> 6] >> (bit & 63)) & 1U;
  }
  // True if some block overlapping the cell box [c0, c1] holds a sphere.
  [[nodiscard]] bool any_block_occupied(const Level& level, const std::array<int, 3>& c0,
                                        const std::array<int, 3>& c1) const {
    const int b = level.block_shift;
    for (int z = c0[2] >> b; z <= c1[2] >> b; ++z) {
      for (int y = c0[1] >> b; y <= c1[1] >> b; ++y) {
        for (int x = c0[0] >> b; x <= c1[0] >> b; ++x) {
          if (block_occupied(level, x << b, y << b, z << b)) return true;
        }
      }
    }
    return false;
  }

  std::uint32_t insert_cell(Level& level, std::uint64_t key) {
    std::uint64_t h = hash_slot(key, level.hash_shift);
    for (;;) {
      const std::size_t at = level.hash_offset + h;
      if (hash_key[at] == key) return hash_cell[at];
      if (hash_key[at] == kEmptyKey) {
        hash_key[at] = key;
        const auto id = static_cast<std::uint32_t>(level.cell_count++);
        hash_cell[at] = id;
        return id;
      }
      h = (h + 1) & level.hash_mask;
    }
  }
};

namespace {

// Tests packed sphere a against the packed range [q0, q1) and appends the
// candidates. Branch-free: every packed index q is written and the count
// advances only on a hit, because hits (a fifth to a third of the tests) are
// too irregular to predict; only the hits are then turned into slot pairs.
// group (may be null): SphereView::group, by slot.
inline void test_range(const PackedSphere& a, std::uint32_t slot_a, const PackedSphere* packed,
                       const std::uint32_t* slot, std::uint32_t q0, std::uint32_t q1,
                       const std::uint32_t* group, PairBuffer& out) {
  if (q1 <= q0) return;
  if (out.hits.size() < q1 - q0) out.hits.resize(2 * (q1 - q0));
  std::uint32_t* hit_q = out.hits.data();
  std::size_t hits = 0;
  for (std::uint32_t q = q0; q < q1; ++q) {
    const PackedSphere& b = packed[q];
    const bool hit = within_reach(a.x - b.x, a.y - b.y, a.z - b.z, a.r, b.r);
    hit_q[hits] = q;
    hits += hit ? 1 : 0;
  }
  if (hits == 0) return;
  const std::size_t need = out.used + hits;
  if (need > out.data.size()) out.data.resize(std::max(need, 2 * out.data.size()));
  std::uint64_t* dst = out.data.data() + out.used;
  if (group == nullptr || group[slot_a] == SphereView::no_group) {
    for (std::size_t k = 0; k < hits; ++k) dst[k] = ordered_pair(slot_a, slot[hit_q[k]]);
    out.used = need;
    return;
  }
  const std::uint32_t own = group[slot_a];
  std::size_t kept = 0;
  for (std::size_t k = 0; k < hits; ++k) {
    const std::uint32_t b = slot[hit_q[k]];
    dst[kept] = ordered_pair(slot_a, b);
    kept += group[b] != own ? 1 : 0;
  }
  out.used += kept;
}

inline int cell_index(double x, double lo, double inv_cell, int dims) {
  const auto c = static_cast<int>((x - lo) * inv_cell);  // x >= lo: truncation is floor
  return std::min(c, dims - 1);
}

}  // namespace

void BroadPhase::Impl::build_grid(const SphereView& s) {
  const std::size_t n = s.count;

  // Global bounding box and the interaction-diameter range.
  const double half_skin = 0.5 * settings.skin;
  std::array<double, 3> lo{s.x[0], s.y[0], s.z[0]};
  std::array<double, 3> hi = lo;
  double reach_max = 0;
  for (std::size_t i = 0; i < n; ++i) {
    reach_max = std::max(reach_max, reach_of(s, i, half_skin));
    lo[0] = std::min(lo[0], s.x[i]);
    hi[0] = std::max(hi[0], s.x[i]);
    lo[1] = std::min(lo[1], s.y[i]);
    hi[1] = std::max(hi[1], s.y[i]);
    lo[2] = std::min(lo[2], s.z[i]);
    hi[2] = std::max(hi[2], s.z[i]);
  }
  const double d_max = 2 * reach_max;
  const double extent = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
  double min_cell = extent / kMaxCellsPerAxis;  // keeps cell coordinates within 21 bits
  if (!(min_cell > 0)) min_cell = std::max(d_max, 1.0);

  // Assign ladder levels and keep the non-empty ones, finest first.
  std::array<std::uint32_t, kRawLevels> raw_count{};
  level_of.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const int k = raw_level(d_max, 2 * reach_of(s, i, half_skin));
    level_of[i] = static_cast<std::uint8_t>(k);
    ++raw_count[static_cast<std::size_t>(k)];
  }
  std::array<std::uint8_t, kRawLevels> compact{};
  levels.clear();
  for (int k = kRawLevels - 1; k >= 0; --k) {
    if (raw_count[static_cast<std::size_t>(k)] == 0) continue;
    compact[static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(levels.size());
    Level level;
    level.lo = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                std::numeric_limits<double>::infinity()};
    level.hi = {-level.lo[0], -level.lo[0], -level.lo[0]};
    level.last = raw_count[static_cast<std::size_t>(k)];  // member count for now
    levels.push_back(level);
  }
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t c = compact[level_of[i]];
    level_of[i] = c;
    Level& level = levels[c];
    level.max_reach = std::max(level.max_reach, reach_of(s, i, half_skin));
    level.lo[0] = std::min(level.lo[0], s.x[i]);
    level.hi[0] = std::max(level.hi[0], s.x[i]);
    level.lo[1] = std::min(level.lo[1], s.y[i]);
    level.hi[1] = std::max(level.hi[1], s.y[i]);
    level.lo[2] = std::min(level.lo[2], s.z[i]);
    level.hi[2] = std::max(level.hi[2], s.z[i]);
  }

  // Cell sizes, dense or hashed storage, offsets.
  std::uint32_t first = 0;
  std::size_t hash_slots = 0;
  std::size_t bitmap_words = 0;
  hashed_levels = 0;
  for (Level& level : levels) {
    const std::uint32_t members = level.last;
    level.first = first;
    level.last = first + members;
    first = level.last;
    level.max_diameter = 2 * level.max_reach;
    level.cell = std::max(level.max_diameter * (1 + kSafety), min_cell);
    level.inv_cell = 1 / level.cell;
    double box_cells = 1;
    for (std::size_t a = 0; a < 3; ++a) {
      level.dims[a] = static_cast<int>((level.hi[a] - level.lo[a]) * level.inv_cell) + 1;
      box_cells *= level.dims[a];
    }
    level.dense = box_cells <= kDenseCellsPerSphere * members + kDenseCellsExtra;
    if (level.dense) {
      level.cell_count = static_cast<std::size_t>(box_cells);
    } else {
      ++hashed_levels;
      int bits = 4;
      while ((std::size_t{1} << bits) < 2 * std::size_t{members}) ++bits;
      level.hash_offset = hash_slots;
      level.hash_mask = (std::uint64_t{1} << bits) - 1;
      level.hash_shift = 64 - bits;
      hash_slots += std::size_t{1} << bits;
      level.cell_count = 0;  // counted while inserting
      const double max_bits = kBitmapBitsPerSphere * members + kBitmapBitsExtra;
      double blocks = box_cells;
      for (level.block_shift = 0; blocks > max_bits; ++level.block_shift) {
        blocks = 1;
        for (std::size_t a = 0; a < 3; ++a) {
          blocks *= ((level.dims[a] - 1) >> (level.block_shift + 1)) + 1;
        }
      }
      for (std::size_t a = 0; a < 3; ++a) {
        level.block_dims[a] = ((level.dims[a] - 1) >> level.block_shift) + 1;
      }
      level.bitmap_offset = bitmap_words;
      bitmap_words += (static_cast<std::size_t>(blocks) + 63) / 64;
    }
  }

  // Cell of every sphere. Serial, so the hashed levels number their cells in a
  // fixed order: that of coarse tiles (about 16 spheres each, x fastest), which
  // keeps a sparse level's packed spheres, and the coarse cells they search,
  // close in memory even when slots are in random spatial order.
  cell_of.resize(n);
  hash_key.assign(hash_slots, kEmptyKey);
  hash_cell.resize(hash_slots);
  bitmap.assign(bitmap_words, 0);
  auto assign_cell = [&](std::size_t i) {
    Level& level = levels[level_of[i]];
    const int cx = cell_index(s.x[i], level.lo[0], level.inv_cell, level.dims[0]);
    const int cy = cell_index(s.y[i], level.lo[1], level.inv_cell, level.dims[1]);
    const int cz = cell_index(s.z[i], level.lo[2], level.inv_cell, level.dims[2]);
    if (level.dense) {
      cell_of[i] = static_cast<std::uint32_t>(
          (static_cast<std::size_t>(cz) * level.dims[1] + cy) * level.dims[0] + cx);
    } else {
      cell_of[i] = insert_cell(level, pack_key(cx, cy, cz));
      const std::size_t bit = block_bit(level, cx, cy, cz);
      bitmap[bit >> 6] |= std::uint64_t{1} << (bit & 63);
    }
  };
  if (hashed_levels == 0) {
    for (std::size_t i = 0; i < n; ++i) assign_cell(i);
  } else {
    const double per_axis = std::max(1.0, std::cbrt(static_cast<double>(n) / 16));
    const double inv_tile = extent > 0 ? per_axis / extent : 0;
    std::array<int, 3> tiles{};
    for (std::size_t a = 0; a < 3; ++a) {
      tiles[a] = static_cast<int>((hi[a] - lo[a]) * inv_tile) + 1;
    }
    tile_of.resize(n);
    tile_start.assign(static_cast<std::size_t>(tiles[0]) * tiles[1] * tiles[2] + 1, 0);
    for (std::size_t i = 0; i < n; ++i) {
      const int tx = cell_index(s.x[i], lo[0], inv_tile, tiles[0]);
      const int ty = cell_index(s.y[i], lo[1], inv_tile, tiles[1]);
      const int tz = cell_index(s.z[i], lo[2], inv_tile, tiles[2]);
      tile_of[i] = static_cast<std::uint32_t>(
          (static_cast<std::size_t>(tz) * tiles[1] + ty) * tiles[0] + tx);
      ++tile_start[tile_of[i] + 1];
    }
    for (std::size_t t = 0; t + 1 < tile_start.size(); ++t) tile_start[t + 1] += tile_start[t];
    order.resize(n);
    for (std::size_t i = 0; i < n; ++i) order[tile_start[tile_of[i]]++] = static_cast<std::uint32_t>(i);
    for (const std::uint32_t i : order) assign_cell(i);
  }
  // Cell offsets, now that the hashed levels know how many cells they occupy.
  std::size_t total = 0;
  for (Level& level : levels) {
    level.cell_offset = total;
    total += level.cell_count;
  }

  // Counting sort of the spheres by (level, cell) into the packed array.
  cell_start.assign(total + 1, 0);
  for (std::size_t i = 0; i < n; ++i) ++cell_start[levels[level_of[i]].cell_offset + cell_of[i] + 1];
  for (std::size_t c = 0; c < total; ++c) cell_start[c + 1] += cell_start[c];
  cursor.assign(cell_start.begin(), cell_start.end() - 1);
  packed.resize(n);
  slot.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t at = cursor[levels[level_of[i]].cell_offset + cell_of[i]]++;
    packed[at] = {s.x[i], s.y[i], s.z[i], reach_of(s, i, half_skin)};
    slot[at] = static_cast<std::uint32_t>(i);
  }
}

void BroadPhase::Impl::find_pairs(int threads, const std::uint32_t* group) {
  const auto n_levels = static_cast<int>(levels.size());
  const auto n = static_cast<std::int64_t>(packed.size());
  if (thread_pairs.size() < static_cast<std::size_t>(threads)) thread_pairs.resize(static_cast<std::size_t>(threads));
  for (auto& buffer : thread_pairs) buffer.used = 0;
  const PackedSphere* P = packed.data();
  const std::uint32_t* S = slot.data();
  const std::uint32_t* start = cell_start.data();

#pragma omp parallel num_threads(threads)
  {
    PairBuffer& out = thread_pairs[static_cast<std::size_t>(omp_get_thread_num())];

    // 1. Pairs inside each level: own cell and the 13-cell half shell.
#pragma omp for schedule(dynamic, 256) nowait
    for (std::int64_t p = 0; p < n; ++p) {
      const auto pu = static_cast<std::uint32_t>(p);
      int l = 0;
      while (pu >= levels[static_cast<std::size_t>(l)].last) ++l;
      const Level& level = levels[static_cast<std::size_t>(l)];
      const PackedSphere& a = P[p];
      const std::uint32_t sa = S[p];
      const int cx = cell_index(a.x, level.lo[0], level.inv_cell, level.dims[0]);
      const int cy = cell_index(a.y, level.lo[1], level.inv_cell, level.dims[1]);
      const int cz = cell_index(a.z, level.lo[2], level.inv_cell, level.dims[2]);
      if (level.dense) {
        const int nx = level.dims[0];
        const int ny = level.dims[1];
        const int nz = level.dims[2];
        const std::size_t off = level.cell_offset;
        auto cell = [&](int x, int y, int z) {
          return off + (static_cast<std::size_t>(z) * ny + y) * nx + x;
        };
        const int xa = std::max(cx - 1, 0);
        const int xb = std::min(cx + 1, nx - 1);
        // The rest of the own cell and the +x cell: one contiguous range.
        test_range(a, sa, P, S, pu + 1, start[cell(xb, cy, cz) + 1], group, out);
        if (cy + 1 < ny) {
          test_range(a, sa, P, S, start[cell(xa, cy + 1, cz)], start[cell(xb, cy + 1, cz) + 1],
                     group, out);
        }
        if (cz + 1 < nz) {
          for (int y = std::max(cy - 1, 0); y <= std::min(cy + 1, ny - 1); ++y) {
            test_range(a, sa, P, S, start[cell(xa, y, cz + 1)], start[cell(xb, y, cz + 1) + 1],
                       group, out);
          }
        }
      } else {
        const std::size_t own = level.cell_offset + cell_of[sa];
        test_range(a, sa, P, S, pu + 1, start[own + 1], group, out);
        for (int dz = 0; dz <= 1; ++dz) {
          for (int dy = (dz == 0 ? 0 : -1); dy <= 1; ++dy) {
            for (int dx = (dz == 0 && dy == 0 ? 1 : -1); dx <= 1; ++dx) {
              const int x = cx + dx;
              const int y = cy + dy;
              const int z = cz + dz;
              if (x < 0 || y < 0 || x >= level.dims[0] || y >= level.dims[1] || z >= level.dims[2] ||
                  !block_occupied(level, x, y, z)) {
                continue;
              }
              const std::int64_t c = find_cell(level, x, y, z);
              if (c < 0) continue;
              const std::size_t at = level.cell_offset + static_cast<std::size_t>(c);
              test_range(a, sa, P, S, start[at], start[at + 1], group, out);
            }
          }
        }
      }

      // 2. Pairs with the coarser levels: the cells the sphere's reach box overlaps.
      for (int m = l + 1; m < n_levels; ++m) {
        const Level& coarse = levels[static_cast<std::size_t>(m)];
        const double reach = (a.r + coarse.max_reach) * (1 + kSafety);
        std::array<int, 3> c0{};
        std::array<int, 3> c1{};
        const std::array<double, 3> centre{a.x, a.y, a.z};
        bool outside = false;
        for (std::size_t ax = 0; ax < 3; ++ax) {
          const double t0 = (centre[ax] - reach - coarse.lo[ax]) * coarse.inv_cell;
          const double t1 = (centre[ax] + reach - coarse.lo[ax]) * coarse.inv_cell;
          if (t1 < 0 || t0 >= coarse.dims[ax]) {
            outside = true;
            break;
          }
          c0[ax] = t0 <= 0 ? 0 : static_cast<int>(t0);
          c1[ax] = t1 >= coarse.dims[ax] - 1 ? coarse.dims[ax] - 1 : static_cast<int>(t1);
        }
        if (outside || (!coarse.dense && !any_block_occupied(coarse, c0, c1))) continue;
        const std::size_t off = coarse.cell_offset;
        for (int z = c0[2]; z <= c1[2]; ++z) {
          for (int y = c0[1]; y <= c1[1]; ++y) {
            if (coarse.dense) {
              const std::size_t row =
                  off + (static_cast<std::size_t>(z) * coarse.dims[1] + y) * coarse.dims[0];
              test_range(a, sa, P, S, start[row + c0[0]], start[row + c1[0] + 1], group, out);
            } else {
              for (int x = c0[0]; x <= c1[0]; ++x) {
                if (!block_occupied(coarse, x, y, z)) continue;
                const std::int64_t c = find_cell(coarse, x, y, z);
                if (c < 0) continue;
                const std::size_t at = off + static_cast<std::size_t>(c);
                test_range(a, sa, P, S, start[at], start[at + 1], group, out);
              }
            }
          }
        }
      }
    }
  }
}

void BroadPhase::Impl::sort_pairs(std::size_t count) {
  // Two-pass LSD counting sort, by j then (stably) by i: sorted by (i, j)
  // whatever order the threads found the pairs in, with no comparisons.
  std::size_t total = 0;
  for (const PairBuffer& buffer : thread_pairs) total += buffer.used;
  row_start.assign(count + 1, 0);
  cursor.assign(count + 1, 0);  // counts by j
  for (const PairBuffer& buffer : thread_pairs) {
    for (std::size_t k = 0; k < buffer.used; ++k) {
      const std::uint64_t key = buffer.data[k];
      ++row_start[(key >> 32) + 1];
      ++cursor[(key & 0xFFFFFFFFU) + 1];
    }
  }
  for (std::size_t i = 0; i < count; ++i) {
    row_start[i + 1] += row_start[i];
    cursor[i + 1] += cursor[i];
  }
  by_j.resize(total);
  for (const PairBuffer& buffer : thread_pairs) {
    for (std::size_t k = 0; k < buffer.used; ++k) {
      const std::uint64_t key = buffer.data[k];
      by_j[cursor[key & 0xFFFFFFFFU]++] = key;
    }
  }
  pairs.resize(total);
  for (const std::uint64_t key : by_j) {
    const auto i = static_cast<std::uint32_t>(key >> 32);
    pairs[row_start[i]++] = {i, static_cast<std::uint32_t>(key)};
  }
}

void BroadPhase::Impl::build(const SphereView& s) {
  assert(s.count < std::numeric_limits<std::uint32_t>::max());
  assert(settings.skin >= 0);
  ++builds;
  const std::size_t n = s.count;
  x0.assign(s.x, s.x + n);
  y0.assign(s.y, s.y + n);
  z0.assign(s.z, s.z + n);
  r0.assign(s.radius, s.radius + n);
  if (s.half_skin != nullptr) {
    h0.assign(s.half_skin, s.half_skin + n);
  } else {
    h0.clear();
  }
  if (n == 0) {
    pairs.clear();
    levels.clear();
    hashed_levels = 0;
    return;
  }
  build_grid(s);
  const int threads = settings.threads > 0 ? settings.threads : omp_get_max_threads();
  find_pairs(std::max(1, threads), s.group);
  sort_pairs(n);
}

BroadPhase::BroadPhase(const BroadPhaseSettings& settings) : impl_(new Impl) {
  impl_->settings = settings;
}
BroadPhase::~BroadPhase() { delete impl_; }
BroadPhase::BroadPhase(BroadPhase&& other) noexcept : impl_(std::exchange(other.impl_, nullptr)) {}
BroadPhase& BroadPhase::operator=(BroadPhase&& other) noexcept {
  std::swap(impl_, other.impl_);
  return *this;
}

void BroadPhase::build(const SphereView& spheres) { impl_->build(spheres); }

bool BroadPhase::needs_rebuild(const SphereView& s) const {
  const Impl& m = *impl_;
  if (m.builds == 0 || s.count != m.x0.size() || (s.half_skin != nullptr) != !m.h0.empty()) {
    return true;
  }
  if (s.half_skin == nullptr && m.settings.skin <= 0) return true;
  const double uniform = 0.5 * m.settings.skin;
  for (std::size_t i = 0; i < s.count; ++i) {
    const double h = m.h0.empty() ? uniform : m.h0[i];  // this sphere's allowance: its half skin
    if (!(h > 0)) return true;
    const double dx = s.x[i] - m.x0[i];
    const double dy = s.y[i] - m.y0[i];
    const double dz = s.z[i] - m.z0[i];
    if (s.radius[i] != m.r0[i] || (!m.h0.empty() && s.half_skin[i] != m.h0[i]) ||
        dx * dx + dy * dy + dz * dz > h * h) {
      return true;
    }
  }
  return false;
}

const std::vector<CandidatePair>& BroadPhase::pairs() const { return impl_->pairs; }
std::size_t BroadPhase::builds() const { return impl_->builds; }
int BroadPhase::levels() const { return static_cast<int>(impl_->levels.size()); }
int BroadPhase::hashed_levels() const { return impl_->hashed_levels; }

std::vector<CandidatePair> brute_force_pairs(const SphereView& s, double skin) {
  std::vector<CandidatePair> out;
  const double half_skin = 0.5 * skin;
  for (std::size_t i = 0; i < s.count; ++i) {
    for (std::size_t j = i + 1; j < s.count; ++j) {
      const bool same_group = s.group != nullptr && s.group[i] != SphereView::no_group &&
                              s.group[i] == s.group[j];
      if (!same_group && within_reach(s.x[i] - s.x[j], s.y[i] - s.y[j], s.z[i] - s.z[j],
                                      reach_of(s, i, half_skin), reach_of(s, j, half_skin))) {
        out.push_back({static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j)});
      }
    }
  }
  return out;
}

}  // namespace crushdem::contact
