// 3D Apollonian sphere packing with a geometric contact graph.
//
// Why the contact graph must be geometric. In 2D every circle of an Apollonian
// packing is born in exactly one branch of the reflection tree and touches only
// the three circles of its gap. In 3D the reflections satisfy (S_i S_j)^3 = 1:
// the six spheres tangent to three mutually tangent spheres close into a Soddy
// hexlet, whose members are born in different branches. So a new sphere can be
// tangent to spheres outside the void it fills, those tangencies form new
// 4-cliques (new voids) early, and the same sphere can be the filling of two
// different voids. We therefore
//   1. compute every candidate from its void, s = a + b + c + d - e,
//   2. merge candidates that are the same sphere (a hash of the centre),
//   3. find every tangency of each new sphere with a search tree over all
//      spheres (relative tolerance on the gap), not only the 4 of its void,
//   4. open the voids of the new 4-cliques that contain a new sphere.
// A 4-clique bounds two spheres tangent to all four; if exactly one exists the
// other is the filling of a void. (Four mutually tangent spheres do not enclose
// a closed cavity in 3D - their faces have windows - which is exactly why
// branches meet.)
#include "crushdem/packing/apollonian.hpp"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <unordered_set>

#include "crushdem/core/error.hpp"
#include "crushdem/core/morton.hpp"

namespace crushdem::packing {

namespace {

constexpr std::uint32_t enclosing_id = 0;

using Clique = std::array<std::uint32_t, 4>;  // sorted sphere ids

struct Void {
  Clique clique;
  std::uint32_t other;  // the existing sphere tangent to all four
};

// ---------------------------------------------------------------------------
// Static bounding-volume tree over the particles (not the enclosing sphere),
// rebuilt once per generation. Leaves hold up to 4 spheres in Morton order; a
// node box bounds its spheres' extents. A query returns every sphere whose
// extent box lies within `reach` of a point: a sphere t tangent to a query
// sphere s of radius r_s has a surface point within r_s of s's centre, so
// reach = r_s (plus tolerance) finds all of them. The cost per query does not
// grow with the size ratio of the packing, which spans 1000x after 9 iterations.
class SphereTree {
public:
  void build(const ApollonianPacking& packing) {
    const std::size_t n = packing.radius.size();
    const double half = packing.enclosing_radius();
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed;
    keyed.reserve(n - 1);
    for (std::uint32_t id = 1; id < n; ++id) {
      keyed.emplace_back(morton(packing.x[id], packing.y[id], packing.z[id], half), id);
    }
    std::sort(keyed.begin(), keyed.end());
    order_.resize(keyed.size());
    for (std::size_t i = 0; i < keyed.size(); ++i) {
      order_[i] = keyed[i].second;
    }
    nodes_.clear();
    nodes_.reserve(order_.size() / 2 + 16);
    if (!order_.empty()) {
      build_node(packing, 0, static_cast<std::uint32_t>(order_.size()));
    }
  }

  template <class Visit>
  void for_each_near(double cx, double cy, double cz, double reach, Visit&& visit) const {
    if (nodes_.empty()) {
      return;
    }
    std::array<std::uint32_t, 128> stack{};
    int top = 0;
    stack[top++] = 0;
    const double reach2 = reach * reach;
    while (top > 0) {
      const std::uint32_t index = stack[--top];
      const Node& node = nodes_[index];
      if (distance2_to_box(node, cx, cy, cz) > reach2) {
        continue;
      }
      if (node.count > 0) {
        for (std::uint32_t i = 0; i < node.count; ++i) {
          visit(order_[node.first + i]);
        }
      } else {
        stack[top++] = index + 1;
        stack[top++] = node.first;
      }
    }
  }

private:
  struct Node {
    double lo[3];
    double hi[3];
    std::uint32_t first;  // leaf: first index into order_; inner: index of the right child
    std::uint32_t count;  // leaf: number of spheres (> 0); inner: 0
  };

  static std::uint64_t morton(double x, double y, double z, double half) {
    const double box = 2 * half;
    return morton_key((x + half) / box, (y + half) / box, (z + half) / box);
  }
  static double distance2_to_box(const Node& node, double cx, double cy, double cz) {
    const double c[3] = {cx, cy, cz};
    double d2 = 0;
    for (int a = 0; a < 3; ++a) {
      const double below = node.lo[a] - c[a];
      const double above = c[a] - node.hi[a];
      const double gap = std::max({below, above, 0.0});
      d2 += gap * gap;
    }
    return d2;
  }

  std::uint32_t build_node(const ApollonianPacking& p, std::uint32_t lo, std::uint32_t hi) {
    const auto index = static_cast<std::uint32_t>(nodes_.size());
    nodes_.push_back({});
    if (hi - lo <= 4) {
      Node& node = nodes_[index];
      node.first = lo;
      node.count = hi - lo;
      for (int a = 0; a < 3; ++a) {
        node.lo[a] = HUGE_VAL;
        node.hi[a] = -HUGE_VAL;
      }
      for (std::uint32_t i = lo; i < hi; ++i) {
        const std::uint32_t id = order_[i];
        const double c[3] = {p.x[id], p.y[id], p.z[id]};
        for (int a = 0; a < 3; ++a) {
          node.lo[a] = std::min(node.lo[a], c[a] - p.radius[id]);
          node.hi[a] = std::max(node.hi[a], c[a] + p.radius[id]);
        }
      }
      return index;
    }
    // Pre-order layout: the left child follows its parent, `first` holds the right child.
    const std::uint32_t mid = lo + (hi - lo) / 2;
    const std::uint32_t left = build_node(p, lo, mid);
    const std::uint32_t right = build_node(p, mid, hi);
    Node& node = nodes_[index];
    node.first = right;
    node.count = 0;
    for (int a = 0; a < 3; ++a) {
      node.lo[a] = std::min(nodes_[left].lo[a], nodes_[right].lo[a]);
      node.hi[a] = std::max(nodes_[left].hi[a], nodes_[right].hi[a]);
    }
    return index;
  }

  std::vector<std::uint32_t> order_;
  std::vector<Node> nodes_;
};

// ---------------------------------------------------------------------------
// Hash of sphere centres, to recognise a candidate that is an existing sphere.
// Distinct spheres never overlap, so their centres are at least the smaller
// radius apart; the cell is far smaller than any radius we can generate.
class CentreIndex {
public:
  explicit CentreIndex(double cell) : cell_(cell) {}

  // Returns the id of an indexed sphere whose centre and radius match within
  // the tolerance, or 0 (the enclosing sphere is never indexed).
  [[nodiscard]] std::uint32_t find(const ApollonianPacking& p, double x, double y, double z,
                                   double r, double tolerance) const {
    const double c[3] = {x, y, z};
    std::int64_t base[3];
    int lo[3];
    int hi[3];
    for (int a = 0; a < 3; ++a) {
      const double scaled = c[a] / cell_;
      base[a] = static_cast<std::int64_t>(std::floor(scaled));
      const double frac = scaled - static_cast<double>(base[a]);
      lo[a] = frac < 0.01 ? -1 : 0;  // near a cell face: look next door too
      hi[a] = frac > 0.99 ? 1 : 0;
    }
    for (int i = lo[0]; i <= hi[0]; ++i) {
      for (int j = lo[1]; j <= hi[1]; ++j) {
        for (int k = lo[2]; k <= hi[2]; ++k) {
          const auto it = cells_.find(Key{base[0] + i, base[1] + j, base[2] + k});
          if (it == cells_.end()) {
            continue;
          }
          const std::uint32_t id = it->second;
          const double dx = p.x[id] - x;
          const double dy = p.y[id] - y;
          const double dz = p.z[id] - z;
          const double scale = tolerance * std::min(r, p.radius[id]);
          if (std::sqrt(dx * dx + dy * dy + dz * dz) <= scale && std::abs(p.radius[id] - r) <= scale) {
            return id;
          }
        }
      }
    }
    return 0;
  }

  // One sphere per cell: distinct spheres' centres are at least the smaller
  // radius apart, far more than a cell.
  void insert(double x, double y, double z, std::uint32_t id) {
    cells_.emplace(Key{static_cast<std::int64_t>(std::floor(x / cell_)),
                       static_cast<std::int64_t>(std::floor(y / cell_)),
                       static_cast<std::int64_t>(std::floor(z / cell_))},
                   id);
  }
  void reserve(std::size_t n) { cells_.reserve(n); }

private:
  struct Key {
    std::int64_t i, j, k;
    bool operator==(const Key&) const = default;
  };
  struct KeyHash {
    std::size_t operator()(const Key& key) const {
      std::uint64_t h = static_cast<std::uint64_t>(key.i) * 0x9E3779B97F4A7C15ULL;
      h ^= static_cast<std::uint64_t>(key.j) * 0xC2B2AE3D27D4EB4FULL + (h << 6) + (h >> 2);
      h ^= static_cast<std::uint64_t>(key.k) * 0x165667B19E3779F9ULL + (h << 6) + (h >> 2);
      return static_cast<std::size_t>(h);
    }
  };
  double cell_;
  std::unordered_map<Key, std::uint32_t, KeyHash> cells_;
};

bool adjacent(const ApollonianPacking& p, std::uint32_t a, std::uint32_t b) {
  const auto& na = p.neighbours[a];
  const auto& nb = p.neighbours[b];
  const auto& shorter = na.size() <= nb.size() ? na : nb;
  const std::uint32_t target = na.size() <= nb.size() ? b : a;
  return std::binary_search(shorter.begin(), shorter.end(), target);
}

void add_sphere(ApollonianPacking& p, const DescartesSphere& s, int generation) {
  p.descartes.push_back(s);
  p.x.push_back(s.x());
  p.y.push_back(s.y());
  p.z.push_back(s.z());
  p.radius.push_back(s.radius());
  p.generation.push_back(generation);
  p.neighbours.emplace_back();
}

DescartesSphere filling(const ApollonianPacking& p, const Void& v) {
  const auto& d = p.descartes;
  return reflect(d[v.clique[0]], d[v.clique[1]], d[v.clique[2]], d[v.clique[3]], d[v.other]);
}

Clique sorted_clique(std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d) {
  Clique q{a, b, c, d};
  std::sort(q.begin(), q.end());
  return q;
}

class Generator {
public:
  explicit Generator(const ApollonianSettings& settings)
      : settings_(settings), centres_(1e-7) {
    const auto start = initial_configuration();
    for (const auto& s : start) {
      add_sphere(packing_, s, 0);
    }
    for (std::uint32_t a = 0; a < 5; ++a) {
      for (std::uint32_t b = 0; b < 5; ++b) {
        if (a != b) {
          packing_.neighbours[a].push_back(b);
        }
      }
    }
    for (std::uint32_t id = 1; id < 5; ++id) {
      centres_.insert(packing_.x[id], packing_.y[id], packing_.z[id], id);
    }
    for (std::uint32_t out = 0; out < 5; ++out) {
      Clique q{};
      int n = 0;
      for (std::uint32_t id = 0; id < 5; ++id) {
        if (id != out) {
          q[n++] = id;
        }
      }
      open_voids_.push_back({q, out});
    }
    configurations_.push_back({{0, 1, 2, 3, 4}});
    seen_configurations_.insert(config_key({0, 1, 2, 3, 4}));
  }

  ApollonianPacking run(const GenerationObserver& observer) {
    GenerationReport report;
    report.open_voids = open_voids_.size();
    if (observer) {
      observer(packing_, report);
    }
    for (int generation = 1;; ++generation) {
      if (settings_.schedule != ApollonianSchedule::min_radius &&
          generation > settings_.generations) {
        packing_.stopped_by = settings_.schedule == ApollonianSchedule::word_length
                                  ? "word_length"
                                  : "iterations";
        break;
      }
      const auto started = std::chrono::steady_clock::now();
      report = GenerationReport{};
      report.generation = generation;
      const bool grew = settings_.schedule == ApollonianSchedule::word_length
                            ? word_generation(generation, report)
                            : void_generation(generation, report);
      if (!grew) {
        packing_.stopped_by = report.stopped_by.empty() ? "min_radius" : report.stopped_by;
        break;
      }
      report.open_voids = settings_.schedule == ApollonianSchedule::word_length
                              ? configurations_.size()
                              : open_voids_.size();
      report.wall_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
      if (observer) {
        observer(packing_, report);
      }
    }
    packing_.complete_above_radius = completeness_radius();
    return std::move(packing_);
  }

  // Every sphere missing from the packing lies in an open void, and nothing in a
  // void is bigger than its filling; so the packing holds every sphere larger
  // than the largest filling still open.
  [[nodiscard]] double completeness_radius() const {
    if (settings_.schedule == ApollonianSchedule::min_radius) {
      return settings_.min_radius;
    }
    double largest = 0;
    if (settings_.schedule == ApollonianSchedule::word_length) {
      for (const ConfigKey& config : configurations_) {
        for (int slot = 0; slot < 5; ++slot) {
          const DescartesSphere s = reflected(config, slot);
          if (s.k > 0 && centres_.find(packing_, s.x(), s.y(), s.z(), s.radius(), 1e-6) == 0) {
            largest = std::max(largest, s.radius());
          }
        }
      }
      return largest;
    }
    for (const Void& v : open_voids_) {
      largest = std::max(largest, filling(packing_, v).radius());
    }
    return largest;
  }

private:
  using ConfigKey = std::array<std::uint32_t, 5>;
  struct ConfigHash {
    std::size_t operator()(const ConfigKey& k) const {
      std::uint64_t h = 1469598103934665603ULL;
      for (std::uint32_t v : k) {
        h = (h ^ v) * 1099511628211ULL;
      }
      return static_cast<std::size_t>(h);
    }
  };
  struct CliqueHash {
    std::size_t operator()(const Clique& k) const {
      std::uint64_t h = 1469598103934665603ULL;
      for (std::uint32_t v : k) {
        h = (h ^ v) * 1099511628211ULL;
      }
      return static_cast<std::size_t>(h);
    }
  };
  // The sphere that replaces slot `slot` of a configuration: the other sphere
  // tangent to the remaining four.
  [[nodiscard]] DescartesSphere reflected(const ConfigKey& config, int slot) const {
    const auto& d = packing_.descartes;
    std::array<std::uint32_t, 4> rest{};
    int n = 0;
    for (int other = 0; other < 5; ++other) {
      if (other != slot) {
        rest[n++] = config[other];
      }
    }
    return reflect(d[rest[0]], d[rest[1]], d[rest[2]], d[rest[3]], d[config[slot]]);
  }

  static ConfigKey config_key(ConfigKey c) {
    std::sort(c.begin(), c.end());
    return c;
  }

  // Adds `s` unless it already exists; returns its id and whether it is new.
  std::pair<std::uint32_t, bool> add_or_find(const DescartesSphere& s, int generation) {
    const double x = s.x();
    const double y = s.y();
    const double z = s.z();
    const double r = s.radius();
    const std::uint32_t existing = centres_.find(packing_, x, y, z, r, 1e-6);
    if (existing != 0) {
      return {existing, false};
    }
    const auto id = static_cast<std::uint32_t>(packing_.radius.size());
    add_sphere(packing_, s, generation);
    centres_.insert(x, y, z, id);
    return {id, true};
  }

  void reserve_spheres(std::size_t n) {
    for (auto* v : {&packing_.x, &packing_.y, &packing_.z, &packing_.radius}) {
      v->reserve(n);
    }
    packing_.descartes.reserve(n);
    packing_.generation.reserve(n);
    packing_.neighbours.reserve(n);
  }

  bool over_cap(std::size_t more) const {
    return settings_.max_spheres > 0 &&
           packing_.particle_count() + more > settings_.max_spheres;
  }

  // One generation of the iterations / min_radius schedules.
  bool void_generation(int generation, GenerationReport& report) {
    std::vector<Void> voids;
    voids.reserve(open_voids_.size());
    for (const Void& v : open_voids_) {
      if (settings_.schedule == ApollonianSchedule::min_radius &&
          filling(packing_, v).radius() < settings_.min_radius) {
        continue;  // everything inside this void is smaller still
      }
      voids.push_back(v);
    }
    if (voids.empty()) {
      open_voids_.clear();
      return false;
    }
    if (over_cap(voids.size())) {
      report.stopped_by = "max_spheres";
      return false;
    }
    const auto first_new = static_cast<std::uint32_t>(packing_.radius.size());
    centres_.reserve(packing_.radius.size() + voids.size());
    reserve_spheres(packing_.radius.size() + voids.size());
    for (const Void& v : voids) {
      const auto [id, is_new] = add_or_find(filling(packing_, v), generation);
      if (!is_new) {
        ++report.duplicate_candidates;
      }
    }
    report.voids = voids.size();
    report.new_spheres = packing_.radius.size() - first_new;
    connect_new_spheres(first_new, report);
    open_voids_ = find_new_voids(first_new);
    return report.new_spheres > 0;
  }

  // One generation of the word-length schedule: reflect every configuration of
  // the last generation once in each slot; configurations reached before are
  // not reflected again.
  bool word_generation(int generation, GenerationReport& report) {
    const auto first_new = static_cast<std::uint32_t>(packing_.radius.size());
    if (over_cap(configurations_.size() * 4)) {
      report.stopped_by = "max_spheres";
      return false;
    }
    std::vector<ConfigKey> next;
    for (const ConfigKey& config : configurations_) {
      for (int slot = 0; slot < 5; ++slot) {
        const DescartesSphere s = reflected(config, slot);
        ConfigKey candidate = config;
        // The enclosing sphere (k < 0) is not in the centre index: it is id 0.
        const bool enclosing = s.k < 0;
        const std::uint32_t probe =
            enclosing ? enclosing_id
                      : centres_.find(packing_, s.x(), s.y(), s.z(), s.radius(), 1e-6);
        if (enclosing || probe != 0) {
          candidate[slot] = probe;
          if (seen_configurations_.count(config_key(candidate)) > 0) {
            continue;  // the configuration we came from, or one reached by another word
          }
        }
        ++report.voids;
        const auto [id, is_new] = add_or_find(s, generation);
        if (!is_new) {
          ++report.duplicate_candidates;
        }
        candidate[slot] = id;
        if (seen_configurations_.insert(config_key(candidate)).second) {
          next.push_back(candidate);
        }
      }
    }
    configurations_ = std::move(next);
    report.new_spheres = packing_.radius.size() - first_new;
    connect_new_spheres(first_new, report);
    return report.new_spheres > 0;
  }

  // Finds every tangency of the spheres [first_new, end) with all spheres.
  void connect_new_spheres(std::uint32_t first_new, GenerationReport& report) {
    tree_.build(packing_);
    const auto end = static_cast<std::uint32_t>(packing_.radius.size());
    const double tolerance = settings_.tangency_tolerance;
    const double enclosing = packing_.enclosing_radius();
    std::vector<std::vector<std::uint32_t>> found(end - first_new);
    std::vector<std::string> faults(end - first_new);
#pragma omp parallel for schedule(dynamic, 256)
    for (std::int64_t n = 0; n < static_cast<std::int64_t>(end - first_new); ++n) {
      const auto s = static_cast<std::uint32_t>(first_new + n);
      const double sx = packing_.x[s];
      const double sy = packing_.y[s];
      const double sz = packing_.z[s];
      const double rs = packing_.radius[s];
      auto& mine = found[n];
      const double wall_gap = enclosing - std::sqrt(sx * sx + sy * sy + sz * sz) - rs;
      if (std::abs(wall_gap) <= tolerance * rs) {
        mine.push_back(enclosing_id);
      } else if (wall_gap < 0) {
        faults[n] = "sphere " + std::to_string(s) + " leaves the enclosing sphere";
      }
      tree_.for_each_near(sx, sy, sz, rs * (1 + 4 * tolerance), [&](std::uint32_t t) {
        if (t == s) {
          return;
        }
        const double dx = packing_.x[t] - sx;
        const double dy = packing_.y[t] - sy;
        const double dz = packing_.z[t] - sz;
        const double rt = packing_.radius[t];
        const double gap = std::sqrt(dx * dx + dy * dy + dz * dz) - rs - rt;
        const double allowed = tolerance * std::min(rs, rt);
        if (std::abs(gap) <= allowed) {
          mine.push_back(t);
        } else if (gap < -allowed) {
          faults[n] = "spheres " + std::to_string(s) + " and " + std::to_string(t) + " overlap";
        }
      });
      std::sort(mine.begin(), mine.end());
    }
    for (const auto& fault : faults) {
      if (!fault.empty()) {
        throw RuntimeFault("Apollonian generator: " + fault +
                           " (numerical breakdown; lower --tangency-tolerance?)");
      }
    }
    // Older spheres' lists stay sorted without a sort: their old entries are all
    // below first_new, and new spheres are appended in increasing id order.
    for (std::uint32_t s = first_new; s < end; ++s) {
      auto& list = found[s - first_new];
      report.cross_branch_contacts += list.size() >= 4 ? list.size() - 4 : 0;
      for (std::uint32_t t : list) {
        if (t < first_new) {
          packing_.neighbours[t].push_back(s);
        }
      }
      packing_.neighbours[s] = std::move(list);
    }
  }

  // Voids of the 4-cliques that contain a new sphere. Each clique is reported by
  // its largest member (a new sphere), so it is found exactly once.
  std::vector<Void> find_new_voids(std::uint32_t first_new) {
    const auto end = static_cast<std::uint32_t>(packing_.radius.size());
    std::vector<std::vector<Void>> found(end - first_new);
#pragma omp parallel for schedule(dynamic, 256)
    for (std::int64_t n = 0; n < static_cast<std::int64_t>(end - first_new); ++n) {
      const auto s = static_cast<std::uint32_t>(first_new + n);
      const auto& nb = packing_.neighbours[s];
      const std::size_t below = static_cast<std::size_t>(
          std::lower_bound(nb.begin(), nb.end(), s) - nb.begin());
      for (std::size_t i = 0; i < below; ++i) {
        for (std::size_t j = i + 1; j < below; ++j) {
          if (!adjacent(packing_, nb[i], nb[j])) {
            continue;
          }
          for (std::size_t k = j + 1; k < below; ++k) {
            if (!adjacent(packing_, nb[i], nb[k]) || !adjacent(packing_, nb[j], nb[k])) {
              continue;
            }
            // Common neighbours of the clique: the spheres tangent to all four.
            std::uint32_t other = 0;
            int common = 0;
            for (std::uint32_t t : nb) {
              if (t == nb[i] || t == nb[j] || t == nb[k]) {
                continue;
              }
              if (adjacent(packing_, t, nb[i]) && adjacent(packing_, t, nb[j]) &&
                  adjacent(packing_, t, nb[k])) {
                other = t;
                ++common;
              }
            }
            if (common == 1) {
              found[n].push_back({sorted_clique(s, nb[i], nb[j], nb[k]), other});
            } else if (common == 0) {
#pragma omp critical(apollonian_orphans)
              ++orphan_cliques_;
            }
          }
        }
      }
    }
    std::vector<Void> voids;
    for (auto& list : found) {
      voids.insert(voids.end(), list.begin(), list.end());
    }
    if (orphan_cliques_ > 0) {
      throw RuntimeFault("Apollonian generator: " + std::to_string(orphan_cliques_) +
                         " 4-cliques with no sphere tangent to all four (contact graph broken)");
    }
    return voids;
  }

  ApollonianSettings settings_;
  ApollonianPacking packing_;
  CentreIndex centres_;
  SphereTree tree_;
  std::vector<Void> open_voids_;
  std::vector<ConfigKey> configurations_;
  std::unordered_set<ConfigKey, ConfigHash> seen_configurations_;
  std::size_t orphan_cliques_ = 0;
};

}  // namespace

std::vector<std::pair<std::uint32_t, std::uint32_t>> ApollonianPacking::particle_contacts() const {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> contacts;
  contacts.reserve(particle_contact_count());
  for (std::uint32_t i = 1; i < neighbours.size(); ++i) {
    for (std::uint32_t j : neighbours[i]) {
      if (j > i) {
        contacts.emplace_back(i - 1, j - 1);
      }
    }
  }
  return contacts;
}

std::size_t ApollonianPacking::particle_contact_count() const {
  std::size_t ends = 0;
  for (std::size_t i = 1; i < neighbours.size(); ++i) {
    for (std::uint32_t j : neighbours[i]) {
      ends += j != enclosing_id ? 1 : 0;
    }
  }
  return ends / 2;
}

std::size_t ApollonianPacking::memory_bytes() const {
  std::size_t bytes = descartes.capacity() * sizeof(DescartesSphere) +
                      (x.capacity() + y.capacity() + z.capacity() + radius.capacity()) *
                          sizeof(double) +
                      generation.capacity() * sizeof(int);
  for (const auto& list : neighbours) {
    bytes += sizeof(list) + list.capacity() * sizeof(std::uint32_t);
  }
  return bytes;
}

ApollonianPacking generate_apollonian(const ApollonianSettings& settings,
                                      const GenerationObserver& on_generation) {
  if (settings.threads > 0) {
    omp_set_num_threads(settings.threads);
  }
  Generator generator(settings);
  return generator.run(on_generation);
}

double estimated_particle_count(const ApollonianSettings& settings) {
  switch (settings.schedule) {
    case ApollonianSchedule::iterations:
    case ApollonianSchedule::word_length: {
      // Measured: 473,039 after 9 iterations; each iteration multiplies by ~4.1.
      return 473039.0 * std::pow(4.1, settings.generations - 9);
    }
    case ApollonianSchedule::min_radius: {
      // N(r >= r_min) ~ A r_min^-D with D = 2.474 (fit in docs/apollonian.md).
      return 1.7 * std::pow(settings.min_radius, -2.4739465) + 5.0;
    }
  }
  return 0;
}

double estimated_bytes_per_particle() { return 400.0; }

}  // namespace crushdem::packing
