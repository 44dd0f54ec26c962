#include "crushdem/state/particle_store.hpp"

#include <algorithm>
#include <cassert>
#include <numbers>

namespace crushdem::state {

namespace {
template <class... Vectors>
void move_last_into(std::uint32_t slot, Vectors&... vectors) {
  ((vectors[slot] = vectors.back(), vectors.pop_back()), ...);
}
}  // namespace

ParticleHandle ParticleStore::new_handle(std::uint32_t slot) {
  ParticleHandle h;
  if (!ids_.free_indices.empty()) {
    h.index = ids_.free_indices.back();
    ids_.free_indices.pop_back();
    h.generation = ++ids_.generation_of_index[h.index];
    ids_.slot_of_index[h.index] = slot;
  } else {
    h.index = static_cast<std::uint32_t>(ids_.slot_of_index.size());
    h.generation = 0;
    ids_.slot_of_index.push_back(slot);
    ids_.generation_of_index.push_back(0);
  }
  return h;
}

ParticleHandle ParticleStore::add(const SphereInit& p) {
  assert(p.radius > 0 && p.density > 0);
  const auto slot = static_cast<std::uint32_t>(size());
  const ParticleHandle h = new_handle(slot);
  const double r = p.radius;
  const double m = p.density * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  const double i = 0.4 * m * r * r;
  x.push_back(p.x);
  y.push_back(p.y);
  z.push_back(p.z);
  vx.push_back(p.vx);
  vy.push_back(p.vy);
  vz.push_back(p.vz);
  wx.push_back(p.wx);
  wy.push_back(p.wy);
  wz.push_back(p.wz);
  fx.push_back(0);
  fy.push_back(0);
  fz.push_back(0);
  tx.push_back(0);
  ty.push_back(0);
  tz.push_back(0);
  radius.push_back(r);
  mass.push_back(m);
  moment.push_back(i);
  inv_inertial_mass.push_back(1.0 / m);
  inv_inertial_moment.push_back(1.0 / i);
  handle.push_back(h);
  clump.push_back(no_clump);
  parent.push_back(p.parent);
  splits.push_back(p.splits);
  return h;
}

ParticleHandle ParticleStore::replace(std::uint32_t slot, const SphereInit& p) {
  assert(slot < size() && p.radius > 0 && p.density > 0);
  const ParticleHandle old = handle[slot];
  ids_.slot_of_index[old.index] = ParticleHandle::invalid_index;
  ids_.free_indices.push_back(old.index);
  const ParticleHandle h = new_handle(slot);
  const double r = p.radius;
  const double m = p.density * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  const double i = 0.4 * m * r * r;
  x[slot] = p.x;
  y[slot] = p.y;
  z[slot] = p.z;
  vx[slot] = p.vx;
  vy[slot] = p.vy;
  vz[slot] = p.vz;
  wx[slot] = p.wx;
  wy[slot] = p.wy;
  wz[slot] = p.wz;
  fx[slot] = fy[slot] = fz[slot] = 0;
  tx[slot] = ty[slot] = tz[slot] = 0;
  radius[slot] = r;
  mass[slot] = m;
  moment[slot] = i;
  inv_inertial_mass[slot] = 1.0 / m;
  inv_inertial_moment[slot] = 1.0 / i;
  handle[slot] = h;
  clump[slot] = no_clump;
  parent[slot] = p.parent;
  splits[slot] = p.splits;
  return h;
}

std::optional<std::uint32_t> ParticleStore::remove(ParticleHandle h) {
  const auto slot = slot_of(h);
  assert(slot.has_value());
  const auto last = static_cast<std::uint32_t>(size() - 1);
  ids_.slot_of_index[h.index] = ParticleHandle::invalid_index;
  ids_.free_indices.push_back(h.index);
  if (*slot != last) {
    ids_.slot_of_index[handle[last].index] = *slot;
  }
  move_last_into(*slot, x, y, z, vx, vy, vz, wx, wy, wz, fx, fy, fz, tx, ty, tz, radius, mass,
                 moment, inv_inertial_mass, inv_inertial_moment, handle, clump, parent, splits);
  if (*slot != last) {
    return last;
  }
  return std::nullopt;
}

bool ParticleStore::alive(ParticleHandle h) const { return slot_of(h).has_value(); }

std::optional<std::uint32_t> ParticleStore::slot_of(ParticleHandle h) const {
  if (!h.valid() || h.index >= ids_.slot_of_index.size() ||
      ids_.generation_of_index[h.index] != h.generation ||
      ids_.slot_of_index[h.index] == ParticleHandle::invalid_index) {
    return std::nullopt;
  }
  return ids_.slot_of_index[h.index];
}

void ParticleStore::permute(const std::vector<std::uint32_t>& order) {
  assert(order.size() == size());
  std::vector<double> scratch(size());
  for (auto* v : {&x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz, &fx, &fy, &fz, &tx, &ty, &tz, &radius,
                  &mass, &moment, &inv_inertial_mass, &inv_inertial_moment}) {
    for (std::size_t s = 0; s < order.size(); ++s) {
      scratch[s] = (*v)[order[s]];
    }
    v->swap(scratch);
  }
  std::vector<ParticleHandle> handles(size());
  for (std::size_t s = 0; s < order.size(); ++s) {
    handles[s] = handle[order[s]];
    ids_.slot_of_index[handles[s].index] = static_cast<std::uint32_t>(s);
  }
  handle.swap(handles);
  std::vector<std::uint32_t> owners(size());
  for (std::size_t s = 0; s < order.size(); ++s) {
    owners[s] = clump[order[s]];
  }
  clump.swap(owners);
  std::vector<std::uint64_t> parents(size());
  std::vector<std::uint16_t> split_counts(size());
  for (std::size_t s = 0; s < order.size(); ++s) {
    parents[s] = parent[order[s]];
    split_counts[s] = splits[order[s]];
  }
  parent.swap(parents);
  splits.swap(split_counts);
}

void ParticleStore::clear_forces() {
  std::fill(fx.begin(), fx.end(), 0.0);
  std::fill(fy.begin(), fy.end(), 0.0);
  std::fill(fz.begin(), fz.end(), 0.0);
  std::fill(tx.begin(), tx.end(), 0.0);
  std::fill(ty.begin(), ty.end(), 0.0);
  std::fill(tz.begin(), tz.end(), 0.0);
}

}  // namespace crushdem::state
