// Binary checkpoints (layout in checkpoint.hpp and docs/checkpoints.md).
#include "crushdem/io/checkpoint.hpp"

#include <fmt/format.h>

#include <bit>
#include <cstring>
#include <fstream>
#include <iterator>

#include "crushdem/core/error.hpp"
#include "crushdem/engine/simulation.hpp"
#include "crushdem/io/atomic_file.hpp"

namespace crushdem::io {

namespace {

constexpr char magic[12] = {'C', 'R', 'U', 'S', 'H', 'D', 'E', 'M', 'C', 'K', 'P', 'T'};

std::uint64_t fnv1a(const char* data, std::size_t n) {
  std::uint64_t h = 14695981039346656037ull;
  for (std::size_t k = 0; k < n; ++k) {
    h ^= static_cast<unsigned char>(data[k]);
    h *= 1099511628211ull;
  }
  return h;
}

// Little-endian writer into a byte string.
class Writer {
 public:
  void u8(std::uint8_t v) { bytes_.push_back(static_cast<char>(v)); }
  void u32(std::uint32_t v) {
    for (int b = 0; b < 4; ++b) {
      u8(static_cast<std::uint8_t>(v >> (8 * b)));
    }
  }
  void u64(std::uint64_t v) {
    for (int b = 0; b < 8; ++b) {
      u8(static_cast<std::uint8_t>(v >> (8 * b)));
    }
  }
  void f64(double v) { u64(std::bit_cast<std::uint64_t>(v)); }
  void vec3(const Vec3& v) {
    f64(v.x);
    f64(v.y);
    f64(v.z);
  }
  void text(const std::string& s) {
    u64(s.size());
    bytes_ += s;
  }
  void raw(const char* data, std::size_t n) { bytes_.append(data, n); }
  template <class T>
  void array(const std::vector<T>& values) {
    u64(values.size());
    for (const T& v : values) {
      if constexpr (std::is_same_v<T, double>) {
        f64(v);
      } else if constexpr (sizeof(T) == 8) {
        u64(v);
      } else if constexpr (sizeof(T) == 4) {
        u32(v);
      } else if constexpr (sizeof(T) == 2) {
        u8(static_cast<std::uint8_t>(v));
        u8(static_cast<std::uint8_t>(v >> 8));
      } else {
        u8(v);
      }
    }
  }
  std::string& bytes() { return bytes_; }

 private:
  std::string bytes_;
};

class Reader {
 public:
  Reader(const std::string& bytes, std::string source)
      : bytes_(bytes), source_(std::move(source)) {}

  [[noreturn]] void corrupt(const std::string& what) const {
    throw InputError(fmt::format("{}: not a usable crushdem checkpoint ({})", source_, what));
  }
  void need(std::size_t n) const {
    if (bytes_.size() - pos_ < n) {
      corrupt("truncated");
    }
  }
  std::uint8_t u8() {
    need(1);
    return static_cast<std::uint8_t>(bytes_[pos_++]);
  }
  std::uint32_t u32() {
    need(4);
    std::uint32_t v = 0;
    for (int b = 0; b < 4; ++b) {
      v |= static_cast<std::uint32_t>(static_cast<unsigned char>(bytes_[pos_++])) << (8 * b);
    }
    return v;
  }
  std::uint64_t u64() {
    need(8);
    std::uint64_t v = 0;
    for (int b = 0; b < 8; ++b) {
      v |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes_[pos_++])) << (8 * b);
    }
    return v;
  }
  double f64() { return std::bit_cast<double>(u64()); }
  Vec3 vec3() {
    const double x = f64();
    const double y = f64();
    const double z = f64();
    return {x, y, z};
  }
  std::uint64_t count(std::size_t element_size) {
    const std::uint64_t n = u64();
    if (n > (bytes_.size() - pos_) / element_size) {
      corrupt("truncated");
    }
    return n;
  }
  std::string text() {
    const std::uint64_t n = count(1);
    std::string s = bytes_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  template <class T>
  std::vector<T> array() {
    const std::uint64_t n = count(std::max<std::size_t>(1, sizeof(T)));
    std::vector<T> values(n);
    for (auto& v : values) {
      if constexpr (std::is_same_v<T, double>) {
        v = f64();
      } else if constexpr (sizeof(T) == 8) {
        v = u64();
      } else if constexpr (sizeof(T) == 4) {
        v = u32();
      } else if constexpr (sizeof(T) == 2) {
        const std::uint16_t lo = u8();
        v = static_cast<T>(lo | static_cast<std::uint16_t>(u8()) << 8);
      } else {
        v = u8();
      }
    }
    return values;
  }
  [[nodiscard]] std::size_t position() const { return pos_; }

 private:
  const std::string& bytes_;
  std::string source_;
  std::size_t pos_ = 0;
};

// The particle arrays in their fixed order (the format: append, never reorder).
template <class Store, class F>
void for_each_particle_array(Store& p, F&& f) {
  for (auto* a : {&p.x,
                  &p.y,
                  &p.z,
                  &p.vx,
                  &p.vy,
                  &p.vz,
                  &p.wx,
                  &p.wy,
                  &p.wz,
                  &p.fx,
                  &p.fy,
                  &p.fz,
                  &p.tx,
                  &p.ty,
                  &p.tz,
                  &p.radius,
                  &p.mass,
                  &p.moment,
                  &p.inv_inertial_mass,
                  &p.inv_inertial_moment}) {
    f(*a);
  }
}

// The clump body arrays in their fixed order.
template <class Store, class F>
void for_each_clump_array(Store& c, F&& f) {
  for (auto* a : {&c.x,  &c.y,  &c.z,  &c.vx, &c.vy, &c.vz,   &c.qw,  &c.qx, &c.qy, &c.qz,
                  &c.lx, &c.ly, &c.lz, &c.wx, &c.wy, &c.wz,   &c.fx,  &c.fy, &c.fz, &c.tx,
                  &c.ty, &c.tz, &c.mass, &c.i1, &c.i2, &c.i3, &c.inv_inertial_mass, &c.ii1,
                  &c.ii2, &c.ii3, &c.diameter, &c.volume}) {
    f(*a);
  }
}

}  // namespace

Checkpoint capture_checkpoint(const engine::Simulation& sim, std::uint64_t config_hash) {
  Checkpoint c;
  c.config_hash = config_hash;
  c.time = sim.time();
  c.step = sim.step_count();
  c.timestep = sim.timestep();
  c.threads = static_cast<std::uint32_t>(sim.settings().threads);
  c.particles = sim.particles();
  c.clumps = sim.clumps();
  c.clumps.shapes.clear();
  // Only the pairs in contact at the last evaluation, in their order: the
  // others carry no history (a spring restarts from zero when its pair comes
  // into contact), and the restart's forced rebuild (align_with_restart) keeps
  // exactly the touching pairs, so leaving them out changes no bit. With
  // clumps most candidates are sub-sphere pairs that do not touch (the clump D
  // case at 40 MPa: 3.47M candidates for 102,502 contacts).
  const auto& pairs = sim.pair_contacts();
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (!pairs.touching(k)) {
      continue;
    }
    c.pairs.i.push_back(pairs.i[k]);
    c.pairs.j.push_back(pairs.j[k]);
    c.pairs.key_i.push_back(pairs.key_i[k]);
    c.pairs.key_j.push_back(pairs.key_j[k]);
    c.pairs.sx.push_back(pairs.sx[k]);
    c.pairs.sy.push_back(pairs.sy[k]);
    c.pairs.sz.push_back(pairs.sz[k]);
    c.pairs.contact_stamp.push_back(pairs.contact_stamp[k]);
  }
  c.pairs.stamp = pairs.stamp;
  c.walls = sim.wall_contacts();
  c.releases = sim.releases();
  if (const auto* membrane = sim.membrane()) {
    c.cell = CellCheckpoint{membrane->state(), sim.settings().cell->axial_stress};
  }
  return c;
}

void write_checkpoint(const std::filesystem::path& path, const Checkpoint& c) {
  Writer w;
  w.raw(magic, sizeof(magic));
  w.u32(checkpoint_version);
  w.u32(0);
  w.u64(c.config_hash);
  w.f64(c.time);
  w.u64(c.step);
  w.f64(c.timestep);
  w.u32(c.threads);

  const auto& p = c.particles;
  w.u64(p.size());
  for_each_particle_array(p, [&](const std::vector<double>& a) { w.array(a); });
  w.u64(p.handle.size());
  for (const auto& h : p.handle) {
    w.u32(h.index);
    w.u32(h.generation);
  }
  const auto& ids = p.id_map();
  w.array(ids.slot_of_index);
  w.array(ids.generation_of_index);
  w.array(ids.free_indices);
  w.array(p.clump);
  w.array(p.parent);
  w.array(p.splits);

  const auto& cl = c.clumps;
  w.u64(cl.size());
  for_each_clump_array(cl, [&](const std::vector<double>& a) { w.array(a); });
  w.array(cl.shape);
  w.array(cl.id);
  w.array(cl.parent);
  w.array(cl.splits);
  w.u64(cl.next_id);
  w.array(cl.member_begin);
  w.u64(cl.member_handle.size());
  for (const auto& h : cl.member_handle) {
    w.u32(h.index);
    w.u32(h.generation);
  }
  w.array(cl.member_slot);
  w.array(cl.bx);
  w.array(cl.by);
  w.array(cl.bz);

  const auto& pairs = c.pairs;
  w.array(pairs.i);
  w.array(pairs.j);
  w.array(pairs.key_i);
  w.array(pairs.key_j);
  w.array(pairs.sx);
  w.array(pairs.sy);
  w.array(pairs.sz);
  w.array(pairs.contact_stamp);
  w.u32(pairs.stamp);

  const auto& walls = c.walls;
  w.u64(walls.walls.size());
  for (const auto& wall : walls.walls) {
    w.text(wall.name);
    w.vec3(wall.point);
    w.vec3(wall.normal);
    w.vec3(wall.velocity);
  }
  w.array(walls.slot);
  w.array(walls.wall);
  w.array(walls.key);
  for (const auto* a : {&walls.sx, &walls.sy, &walls.sz, &walls.fx, &walls.fy, &walls.fz}) {
    w.array(*a);
  }
  w.array(walls.touching);

  w.u8(c.cell ? 1 : 0);
  if (c.cell) {
    const auto& m = c.cell->membrane;
    for (const auto* points : {&m.nodes, &m.velocities}) {
      w.u64(points->size());
      for (const Vec3& v : *points) {
        w.vec3(v);
      }
    }
    w.array(m.stiffness_memory);
    w.f64(m.z_lo);
    w.f64(m.z_hi);
    w.f64(m.confining_pressure);
    w.f64(c.cell->axial_stress);
  }

  w.u64(c.releases.size());
  for (const auto& rel : c.releases) {
    w.u64(rel.key_a);
    w.u64(rel.key_b);
    w.f64(rel.offset);
    w.f64(rel.birth_overlap);
    w.u64(rel.birth_step);
    w.u32(rel.steps);
    w.f64(rel.cap_overlap);
  }

  w.u64(c.attachments.size());
  for (const auto& [name, text] : c.attachments) {
    w.text(name);
    w.text(text);
  }
  const std::uint64_t hash = fnv1a(w.bytes().data(), w.bytes().size());
  w.u64(hash);
  write_file_atomically(path, [&](std::ostream& out) {
    out.write(w.bytes().data(), static_cast<std::streamsize>(w.bytes().size()));
  });
}

Checkpoint read_checkpoint(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw InputError("command line", "checkpoint", path.string(), "a readable checkpoint file");
  }
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  Reader r(bytes, path.string());
  if (bytes.size() < sizeof(magic) + 16 || std::memcmp(bytes.data(), magic, sizeof(magic)) != 0) {
    r.corrupt("no checkpoint header");
  }
  {
    const std::size_t body = bytes.size() - 8;
    std::uint64_t stored = 0;
    for (int b = 0; b < 8; ++b) {
      stored |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes[body + b])) << (8 * b);
    }
    if (stored != fnv1a(bytes.data(), body)) {
      r.corrupt("checksum mismatch: truncated or damaged");
    }
  }
  for (std::size_t k = 0; k < sizeof(magic); ++k) {
    r.u8();
  }
  const std::uint32_t version = r.u32();
  if (version != checkpoint_version) {
    r.corrupt(
        fmt::format("format version {}, this build reads version {}", version, checkpoint_version));
  }
  r.u32();
  Checkpoint c;
  c.config_hash = r.u64();
  c.time = r.f64();
  c.step = r.u64();
  c.timestep = r.f64();
  c.threads = r.u32();

  auto& p = c.particles;
  const std::uint64_t n = r.u64();
  for_each_particle_array(p, [&](std::vector<double>& a) {
    a = r.array<double>();
    if (a.size() != n) {
      r.corrupt("particle arrays of different lengths");
    }
  });
  if (r.u64() != n) {
    r.corrupt("particle handles");
  }
  p.handle.resize(n);
  for (auto& h : p.handle) {
    h.index = r.u32();
    h.generation = r.u32();
  }
  state::ParticleStore::IdMap ids;
  ids.slot_of_index = r.array<std::uint32_t>();
  ids.generation_of_index = r.array<std::uint32_t>();
  ids.free_indices = r.array<std::uint32_t>();
  p.restore_id_map(std::move(ids));
  p.clump = r.array<std::uint32_t>();
  if (p.clump.size() != n) {
    r.corrupt("particle clump array");
  }
  p.parent = r.array<std::uint64_t>();
  p.splits = r.array<std::uint16_t>();
  if (p.parent.size() != n || p.splits.size() != n) {
    r.corrupt("particle lineage arrays");
  }

  auto& cl = c.clumps;
  const std::uint64_t nc = r.u64();
  for_each_clump_array(cl, [&](std::vector<double>& a) {
    a = r.array<double>();
    if (a.size() != nc) {
      r.corrupt("clump arrays of different lengths");
    }
  });
  cl.shape = r.array<std::uint32_t>();
  cl.id = r.array<std::uint64_t>();
  cl.parent = r.array<std::uint64_t>();
  cl.splits = r.array<std::uint16_t>();
  if (cl.parent.size() != nc || cl.splits.size() != nc) {
    r.corrupt("clump lineage arrays");
  }
  cl.next_id = r.u64();
  cl.member_begin = r.array<std::uint32_t>();
  const std::uint64_t nm = r.u64();
  cl.member_handle.resize(nm);
  for (auto& h : cl.member_handle) {
    h.index = r.u32();
    h.generation = r.u32();
  }
  cl.member_slot = r.array<std::uint32_t>();
  cl.bx = r.array<double>();
  cl.by = r.array<double>();
  cl.bz = r.array<double>();
  if (cl.shape.size() != nc || cl.id.size() != nc || cl.member_begin.size() != nc + 1 ||
      cl.member_begin.back() != nm || cl.member_slot.size() != nm || cl.bx.size() != nm ||
      cl.by.size() != nm || cl.bz.size() != nm) {
    r.corrupt("clump members");
  }
  for (const auto slot : cl.member_slot) {
    if (slot >= n) {
      r.corrupt("clump member slot out of range");
    }
  }

  auto& pairs = c.pairs;
  pairs.i = r.array<std::uint32_t>();
  pairs.j = r.array<std::uint32_t>();
  pairs.key_i = r.array<std::uint64_t>();
  pairs.key_j = r.array<std::uint64_t>();
  pairs.sx = r.array<double>();
  pairs.sy = r.array<double>();
  pairs.sz = r.array<double>();
  pairs.contact_stamp = r.array<std::uint32_t>();
  pairs.stamp = r.u32();
  const std::size_t np = pairs.i.size();
  for (const std::size_t size :
       {pairs.j.size(), pairs.key_i.size(), pairs.key_j.size(), pairs.sx.size(), pairs.sy.size(),
        pairs.sz.size(), pairs.contact_stamp.size()}) {
    if (size != np) {
      r.corrupt("pair arrays of different lengths");
    }
  }
  for (std::size_t k = 0; k < np; ++k) {
    if (pairs.i[k] >= n || pairs.j[k] >= n) {
      r.corrupt("pair slot out of range");
    }
  }

  auto& walls = c.walls;
  const std::uint64_t nw = r.count(8);
  walls.walls.resize(nw);
  for (auto& wall : walls.walls) {
    wall.name = r.text();
    wall.point = r.vec3();
    wall.normal = r.vec3();
    wall.velocity = r.vec3();
  }
  walls.slot = r.array<std::uint32_t>();
  walls.wall = r.array<std::uint32_t>();
  walls.key = r.array<std::uint64_t>();
  for (auto* a : {&walls.sx, &walls.sy, &walls.sz, &walls.fx, &walls.fy, &walls.fz}) {
    *a = r.array<double>();
  }
  walls.touching = r.array<std::uint8_t>();
  const std::size_t ne = walls.slot.size();
  for (const std::size_t size :
       {walls.wall.size(), walls.key.size(), walls.sx.size(), walls.sy.size(), walls.sz.size(),
        walls.fx.size(), walls.fy.size(), walls.fz.size(), walls.touching.size()}) {
    if (size != ne) {
      r.corrupt("wall contact arrays of different lengths");
    }
  }
  for (std::size_t e = 0; e < ne; ++e) {
    if (walls.slot[e] >= n || walls.wall[e] >= nw) {
      r.corrupt("wall contact out of range");
    }
  }

  const std::uint8_t has_cell = r.u8();
  if (has_cell > 1) {
    r.corrupt("cell flag");
  }
  if (has_cell == 1) {
    CellCheckpoint cell;
    auto& m = cell.membrane;
    for (auto* points : {&m.nodes, &m.velocities}) {
      points->resize(r.count(24));
      for (Vec3& v : *points) {
        v = r.vec3();
      }
    }
    m.stiffness_memory = r.array<double>();
    m.z_lo = r.f64();
    m.z_hi = r.f64();
    m.confining_pressure = r.f64();
    cell.axial_stress = r.f64();
    if (m.velocities.size() != m.nodes.size() || m.stiffness_memory.size() != m.nodes.size()) {
      r.corrupt("membrane arrays of different lengths");
    }
    c.cell = std::move(cell);
  }

  c.releases.resize(r.count(52));
  for (auto& rel : c.releases) {
    rel.key_a = r.u64();
    rel.key_b = r.u64();
    rel.offset = r.f64();
    rel.birth_overlap = r.f64();
    rel.birth_step = r.u64();
    rel.steps = r.u32();
    rel.cap_overlap = r.f64();
  }

  const std::uint64_t na = r.count(16);
  for (std::uint64_t k = 0; k < na; ++k) {
    std::string name = r.text();
    c.attachments[name] = r.text();
  }
  if (r.position() != bytes.size() - 8) {
    r.corrupt("trailing data");
  }
  return c;
}

void restore_checkpoint(engine::Simulation& sim, Checkpoint c, const std::string& source) {
  if (c.walls.walls.size() != sim.wall_contacts().walls.size()) {
    throw InputError(source, "walls", std::to_string(c.walls.walls.size()),
                     fmt::format("{} walls (the config's)", sim.wall_contacts().walls.size()));
  }
  for (const auto shape : c.clumps.shape) {
    if (shape >= sim.clumps().shapes.size()) {
      throw InputError(
          source, "clumps.shape", std::to_string(shape),
          fmt::format("a shape index below {} (the config's shapes)", sim.clumps().shapes.size()));
    }
  }
  if (c.cell.has_value() != (sim.membrane() != nullptr)) {
    throw InputError(source, "cell", c.cell ? "a triaxial cell" : "no triaxial cell",
                     sim.membrane() != nullptr ? "a checkpoint of a triaxial run ([cell])"
                                               : "a checkpoint of a run without [cell]");
  }
  if (c.cell && c.cell->membrane.nodes.size() != sim.membrane()->nodes().size()) {
    throw InputError(
        source, "membrane nodes", std::to_string(c.cell->membrane.nodes.size()),
        fmt::format("{} nodes (the config's n_around x n_rings)", sim.membrane()->nodes().size()));
  }
  sim.particles() = std::move(c.particles);
  c.clumps.shapes = std::move(sim.clumps().shapes);
  sim.clumps() = std::move(c.clumps);
  sim.mutable_pair_contacts() = std::move(c.pairs);
  sim.mutable_wall_contacts() = std::move(c.walls);
  if (c.cell) {
    sim.membrane()->set_state(c.cell->membrane);  // also rebuilds the membrane's lookup
    sim.set_cell_targets(c.cell->axial_stress, c.cell->membrane.confining_pressure);
  }
  sim.restore_releases(std::move(c.releases));
  sim.restore_clock(c.time, c.step);
  sim.mark_forces_valid();
  sim.force_rebuild_next_step();
}

void align_with_restart(engine::Simulation& sim) {
  sim.force_rebuild_next_step();
  if (auto* membrane = sim.membrane()) {
    // set_state(state()) changes no value; it rebuilds the (theta, z) lookup,
    // whose rebuild schedule depends on the node positions at the last build.
    membrane->set_state(membrane->state());
  }
}

}  // namespace crushdem::io
