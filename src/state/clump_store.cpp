#include "crushdem/state/clump_store.hpp"

#include <cassert>
#include <type_traits>

namespace crushdem::state {

namespace {

template <class... Vectors>
void move_last_into(std::uint32_t slot, Vectors&... vectors) {
  ((vectors[slot] = vectors.back(), vectors.pop_back()), ...);
}

}  // namespace

std::uint32_t ClumpStore::add(const ClumpInit& init, ParticleStore& elements) {
  assert(init.shape < shapes.size() && init.diameter > 0 && init.density > 0);
  const auto& shape_template = shapes[init.shape];
  const double scale = init.diameter / shape_template.equivalent_diameter();
  const double s2 = scale * scale;
  const double s5 = s2 * s2 * scale;
  const auto c = static_cast<std::uint32_t>(size());
  const Quaternion q = init.orientation.normalized();

  const double vol = shape_template.volume() * scale * scale * scale;
  const double m = init.density * vol;
  const auto& pm = shape_template.principal_moments();  // [m^5] per unit density
  x.push_back(init.position.x);
  y.push_back(init.position.y);
  z.push_back(init.position.z);
  vx.push_back(init.velocity.x);
  vy.push_back(init.velocity.y);
  vz.push_back(init.velocity.z);
  qw.push_back(q.w);
  qx.push_back(q.x);
  qy.push_back(q.y);
  qz.push_back(q.z);
  lx.push_back(0);
  ly.push_back(0);
  lz.push_back(0);
  wx.push_back(init.angular_velocity.x);
  wy.push_back(init.angular_velocity.y);
  wz.push_back(init.angular_velocity.z);
  for (auto* f : {&fx, &fy, &fz, &tx, &ty, &tz}) {
    f->push_back(0);
  }
  mass.push_back(m);
  i1.push_back(init.density * pm[0] * s5);
  i2.push_back(init.density * pm[1] * s5);
  i3.push_back(init.density * pm[2] * s5);
  inv_inertial_mass.push_back(1.0 / m);
  ii1.push_back(1.0 / i1.back());
  ii2.push_back(1.0 / i2.back());
  ii3.push_back(1.0 / i3.back());
  shape.push_back(init.shape);
  diameter.push_back(init.diameter);
  volume.push_back(vol);
  id.push_back(next_id++);
  parent.push_back(init.parent);
  splits.push_back(init.splits);
  update_angular_momentum(c);

  for (const auto& sub : shape_template.spheres()) {
    const Vec3 b = sub.centre * scale;
    SphereInit e;
    e.radius = sub.radius * scale;
    e.density = init.density;
    const auto h = elements.add(e);
    const auto slot = static_cast<std::uint32_t>(elements.size() - 1);
    // The contact laws see the body's mass (damping from restitution, Hertz);
    // the element is never integrated on its own.
    elements.mass[slot] = m;
    elements.moment[slot] = i1.back();
    elements.inv_inertial_mass[slot] = 0;
    elements.inv_inertial_moment[slot] = 0;
    elements.clump[slot] = c;
    member_handle.push_back(h);
    member_slot.push_back(slot);
    bx.push_back(b.x);
    by.push_back(b.y);
    bz.push_back(b.z);
  }
  member_begin.push_back(static_cast<std::uint32_t>(member_handle.size()));
  place_members(c, elements);
  return c;
}

void ClumpStore::remove(std::uint32_t c, ParticleStore& elements) {
  assert(c < size());
  for (std::size_t k = member_begin[c]; k < member_begin[c + 1]; ++k) {
    elements.remove(member_handle[k]);
  }
  // Swap-last for the bodies; the member ranges are rebuilt in the new clump
  // order (O(total members), documented in docs/clumps.md).
  const auto last = static_cast<std::uint32_t>(size() - 1);
  std::vector<std::uint32_t> order;  // old clump slot of each new slot
  order.reserve(last);
  for (std::uint32_t k = 0; k < last; ++k) {
    order.push_back(k == c ? last : k);
  }
  reorder_members(order);
  move_last_into(c, x, y, z, vx, vy, vz, qw, qx, qy, qz, lx, ly, lz, wx, wy, wz, fx, fy, fz, tx, ty,
                 tz, mass, i1, i2, i3, inv_inertial_mass, ii1, ii2, ii3, shape, diameter, volume, id,
                 parent, splits);
  relink(elements);
}

void ClumpStore::relink(ParticleStore& elements) {
  refresh_member_slots(elements);
  for (std::uint32_t k = 0; k < size(); ++k) {
    for (std::size_t m = member_begin[k]; m < member_begin[k + 1]; ++m) {
      elements.clump[member_slot[m]] = k;
    }
  }
}

void ClumpStore::permute(const std::vector<std::uint32_t>& order, ParticleStore& elements) {
  assert(order.size() == size());
  auto gather = [&order](auto& v) {
    std::remove_reference_t<decltype(v)> moved(v.size());
    for (std::size_t s = 0; s < order.size(); ++s) {
      moved[s] = v[order[s]];
    }
    v.swap(moved);
  };
  for (auto* v : {&x, &y, &z, &vx, &vy, &vz, &qw, &qx, &qy, &qz, &lx, &ly, &lz, &wx, &wy, &wz}) {
    gather(*v);
  }
  for (auto* v : {&fx, &fy, &fz, &tx, &ty, &tz, &mass, &i1, &i2, &i3, &inv_inertial_mass, &ii1,
                  &ii2, &ii3, &diameter, &volume}) {
    gather(*v);
  }
  gather(shape);
  gather(id);
  gather(parent);
  gather(splits);
  reorder_members(order);
  relink(elements);
}

void ClumpStore::reorder_members(const std::vector<std::uint32_t>& order) {
  std::vector<std::uint32_t> begins{0};
  std::vector<ParticleHandle> handles;
  std::vector<std::uint32_t> slots;
  std::vector<double> nbx, nby, nbz;
  handles.reserve(member_handle.size());
  for (const std::uint32_t old : order) {
    for (std::size_t k = member_begin[old]; k < member_begin[old + 1]; ++k) {
      handles.push_back(member_handle[k]);
      slots.push_back(member_slot[k]);
      nbx.push_back(bx[k]);
      nby.push_back(by[k]);
      nbz.push_back(bz[k]);
    }
    begins.push_back(static_cast<std::uint32_t>(handles.size()));
  }
  member_begin.swap(begins);
  member_handle.swap(handles);
  member_slot.swap(slots);
  bx.swap(nbx);
  by.swap(nby);
  bz.swap(nbz);
}

void ClumpStore::refresh_member_slots(const ParticleStore& elements) {
  for (std::size_t k = 0; k < member_handle.size(); ++k) {
    const auto slot = elements.slot_of(member_handle[k]);
    assert(slot.has_value());
    member_slot[k] = *slot;
  }
}

void ClumpStore::update_angular_momentum(std::size_t c) {
  const Quaternion q = orientation(c);
  const Vec3 wb = q.rotate_inverse({wx[c], wy[c], wz[c]});
  const Vec3 l = q.rotate({wb.x / ii1[c], wb.y / ii2[c], wb.z / ii3[c]});
  lx[c] = l.x;
  ly[c] = l.y;
  lz[c] = l.z;
}

void ClumpStore::place_members(std::size_t c, ParticleStore& elements) const {
  const Quaternion q = orientation(c);
  const Vec3 w{wx[c], wy[c], wz[c]};
  for (std::size_t k = member_begin[c]; k < member_begin[c + 1]; ++k) {
    const std::uint32_t e = member_slot[k];
    const Vec3 r = q.rotate({bx[k], by[k], bz[k]});
    const Vec3 v = Vec3{vx[c], vy[c], vz[c]} + cross(w, r);
    elements.x[e] = x[c] + r.x;
    elements.y[e] = y[c] + r.y;
    elements.z[e] = z[c] + r.z;
    elements.vx[e] = v.x;
    elements.vy[e] = v.y;
    elements.vz[e] = v.z;
    elements.wx[e] = w.x;
    elements.wy[e] = w.y;
    elements.wz[e] = w.z;
  }
}

BodyIndex body_index(const ParticleStore& elements, const ClumpStore& clumps) {
  BodyIndex out;
  out.body_of_element.resize(elements.size());
  std::uint32_t next = 0;
  for (std::size_t e = 0; e < elements.size(); ++e) {
    if (elements.clump[e] == ParticleStore::no_clump) {
      out.body_of_element[e] = next++;
    }
  }
  for (std::size_t e = 0; e < elements.size(); ++e) {
    if (elements.clump[e] != ParticleStore::no_clump) {
      out.body_of_element[e] = next + elements.clump[e];
    }
  }
  out.bodies = next + clumps.size();
  return out;
}

}  // namespace crushdem::state
