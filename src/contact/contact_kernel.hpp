#pragma once
// The force kernel shared by all contact laws (private to src/contact/).
//
// A law is a small struct with
//     NormalResponse normal(const ContactState&) const;   // F_n >= 0 and k_t
//     double friction;                                    // mu
// and the kernel does the geometry, the tangential spring and the torques:
//
//   n      unit normal from sphere i to sphere j (wall: from the sphere into the wall)
//   delta  overlap r_i + r_j - |x_j - x_i|   (wall: r - distance to the plane)
//   v_c    relative velocity of i's contact point with respect to j's:
//          (v_i - v_j) + (r_i w_i + r_j w_j) x n   (LAMMPS/LIGGGHTS convention:
//          lever arms are the radii, not the radii less half the overlap)
//   v_n    approach speed v_c . n (> 0 closing);  v_t = v_c - v_n n
//   xi     tangential spring, first rotated into the current tangent plane
//          (projected, then rescaled to its old length: a rotation), then
//          xi += v_t dt;  F_t = -k_t xi;  if |F_t| > mu F_n: F_t scaled to
//          mu F_n and xi = -F_t / k_t (Coulomb slip).
//   force on i: F = -F_n n + F_t; on j: -F.
//   torques: tau_i = r_i n x F_t, tau_j = r_j n x F_t.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <span>
#include <string>
#include <type_traits>

#include "crushdem/contact/contact_law.hpp"
#include "crushdem/contact/contact_store.hpp"
#include "crushdem/core/vec3.hpp"
#include "crushdem/state/particle_store.hpp"

namespace crushdem::contact::detail {

struct ContactState {
  double overlap;         // [m] > 0
  double approach_speed;  // [m/s]
  double radius_i;        // [m]
  double radius_j;        // [m]; infinity for a wall
  double mass_i;          // [kg] real mass
  double mass_j;          // [kg]; infinity for a wall
};

struct NormalResponse {
  double normal_force;          // [N] >= 0
  double tangential_stiffness;  // [N/m]
};

// Tangential spring update and Coulomb limit; returns F_t on sphere i.
inline Vec3 tangential_force(double& sx, double& sy, double& sz, const Vec3& n, const Vec3& vt,
                             double kt, double max_force, double dt) {
  Vec3 xi{sx, sy, sz};
  const double old2 = dot(xi, xi);
  if (old2 > 0) {
    // Rotate into the new tangent plane: remove the normal part, restore the
    // length. The normal part is a rotation of the contact plane in one step
    // (angle theta ~ 1e-6), so sqrt(old2 / new2) = 1 + dn^2 / (2 old2) + O(theta^4).
    const double dn = dot(xi, n);
    xi -= dn * n;
    xi *= 1.0 + 0.5 * dn * dn / old2;
  }
  xi += vt * dt;
  const Vec3 ft = -kt * xi;
  const double ft2 = dot(ft, ft);
  // Coulomb slip without a branch (sticking and sliding contacts mix at random in
  // a dense bed, so a branch mispredicts): the limited force is computed always
  // and selected; the same operations as a branch, so the same bits.
  const bool slip = ft2 > max_force * max_force;
  const Vec3 limited = ft * (max_force / std::sqrt(ft2));
  const Vec3 limited_xi = limited * (-1.0 / kt);
  sx = slip ? limited_xi.x : xi.x;
  sy = slip ? limited_xi.y : xi.y;
  sz = slip ? limited_xi.z : xi.z;
  return {slip ? limited.x : ft.x, slip ? limited.y : ft.y, slip ? limited.z : ft.z};
}

// The law on one chunk of gathered contacts (pair_forces' pass 2, phase b): rows
// in[0..2] x_j - x_i, in[3..4] r_i, r_j, in[5..7] v_i - v_j, in[8..10]
// r_i w_i + r_j w_j, in[11] rest overlap, in[12..14] the spring (updated in place),
// in[15..16] m_i, m_j; out cf[0..2] the force on i, cf[3..5] and cf[6..8] the
// torques on i and j. Contiguous rows and no write to a sphere, so the loop
// vectorises (GCC, -march=native: 8 contacts a vector with AVX-512).
inline constexpr std::size_t kernel_chunk = 64;
template <class Law, bool WithRest>
void law_chunk(const Law& shared_law, std::size_t len, double (*__restrict in)[kernel_chunk],
               double (*__restrict cf)[kernel_chunk], double dt) {
  // A local copy: its parameters are then values the loop may read under a mask
  // (the vectoriser cannot mask-load a member through a reference).
  const Law law = shared_law;
  // vectorised loop: law_chunk (tools/check_vectorised.py, ctest build.vectorised)
  for (std::size_t q = 0; q < len; ++q) {
    const double dx = in[0][q];
    const double dy = in[1][q];
    const double dz = in[2][q];
    const double ra = in[3][q];
    const double rb = in[4][q];
    const double d2 = dx * dx + dy * dy + dz * dz;
    const double inv_d = 1.0 / std::sqrt(d2);
    const double d = d2 * inv_d;
    const Vec3 n{dx * inv_d, dy * inv_d, dz * inv_d};
    const Vec3 w_lever{in[8][q], in[9][q], in[10][q]};
    const Vec3 vc = Vec3{in[5][q], in[6][q], in[7][q]} + cross(w_lever, n);
    const double vn = dot(vc, n);
    const Vec3 vt = vc - vn * n;
    // Clamped: pass 1 compared squares, so rounding can put d a hair past
    // the sum (and a law's sqrt(delta) must never see a negative overlap).
    const double overlap = std::max(WithRest ? (ra + rb - in[11][q]) - d : ra + rb - d, 0.0);
    const NormalResponse r = law.normal(ContactState{overlap, vn, ra, rb, in[15][q], in[16][q]});
    double ssx = in[12][q];
    double ssy = in[13][q];
    double ssz = in[14][q];
    const Vec3 ft = tangential_force(ssx, ssy, ssz, n, vt, r.tangential_stiffness,
                                     law.friction * r.normal_force, dt);
    in[12][q] = ssx;
    in[13][q] = ssy;
    in[14][q] = ssz;
    const Vec3 f = ft - r.normal_force * n;
    const Vec3 c = cross(n, ft);
    cf[0][q] = f.x;
    cf[1][q] = f.y;
    cf[2][q] = f.z;
    cf[3][q] = ra * c.x;
    cf[4][q] = ra * c.y;
    cf[5][q] = ra * c.z;
    cf[6][q] = rb * c.x;
    cf[7][q] = rb * c.y;
    cf[8][q] = rb * c.z;
  }
}

// Pair forces, into the particles' force and torque arrays (zeroed by the
// caller). Thread t takes the t-th static block of the candidates, sorted by
// (i, j): its first sphere slot is S_t, and later threads only ever write slots
// >= S_{t+1} (their i, and j > i, start there). So thread t writes slots below
// S_{t+1} directly and slots from S_{t+1} on into pairs.per_thread[t]
// (its `slots` list each slot written, once); the caller adds those buffers in thread order.
// No two threads write the same memory and the summation order is fixed.
//
// Two passes per thread over each block of its static share of the candidates:
// pass 1 only reads positions and appends the overlapping candidates
// (branch-free); pass 2 evaluates the law on those. A pair's spring is valid only if the pair was
// in contact at the previous evaluation (its stamp), so a separation needs no write. WithRest:
// pairs.rest_overlap holds an offset per pair (fragments being released, docs/breakage.md): the
// overlap is r_i + r_j - |x_j - x_i| - rest.
template <class Law, bool WithRest>
void pair_forces(const Law& law, state::ParticleStore& p, PairContacts& pairs, double dt,
                 int threads) {
  const std::size_t n_particles = p.size();
  const auto n_pairs = static_cast<std::int64_t>(pairs.size());
  if (static_cast<int>(pairs.per_thread.size()) != threads) {
    pairs.per_thread.resize(static_cast<std::size_t>(threads));
    pairs.active.resize(static_cast<std::size_t>(threads));
  }
  pairs.slot_split.assign(static_cast<std::size_t>(threads) + 1, n_particles);
  const std::uint32_t previous = pairs.stamp;
  const std::uint32_t current = ++pairs.stamp;
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num();
    const int nt = omp_get_num_threads();
    ForceAccumulator& acc = pairs.per_thread[static_cast<std::size_t>(t)];
    const std::uint32_t* __restrict pi = pairs.i.data();
    const std::int64_t k_begin = n_pairs * t / nt;
    const std::int64_t k_end = n_pairs * (t + 1) / nt;
    const std::size_t own_end = k_end < n_pairs ? pi[k_end] : n_particles;
    pairs.slot_split[static_cast<std::size_t>(t)] =
        t == 0 ? 0 : (k_begin < n_pairs ? pi[k_begin] : n_particles);
    if (own_end < n_particles && acc.fx.size() != n_particles) {
      acc.resize_and_clear(n_particles);
    }
    // Raw pointers in locals, so that no store can make the compiler reload them.
    double* const direct[6] = {p.fx.data(), p.fy.data(), p.fz.data(),
                               p.tx.data(), p.ty.data(), p.tz.data()};
    double* const buffer[6] = {acc.fx.data(), acc.fy.data(), acc.fz.data(),
                               acc.tx.data(), acc.ty.data(), acc.tz.data()};
    const std::uint32_t* __restrict pj = pairs.j.data();
    const double* __restrict x = p.x.data();
    const double* __restrict y = p.y.data();
    const double* __restrict z = p.z.data();
    const double* __restrict vx = p.vx.data();
    const double* __restrict vy = p.vy.data();
    const double* __restrict vz = p.vz.data();
    const double* __restrict wx = p.wx.data();
    const double* __restrict wy = p.wy.data();
    const double* __restrict wz = p.wz.data();
    const double* __restrict rad = p.radius.data();
    const double* __restrict mass = p.mass.data();
    double* __restrict sx = pairs.sx.data();
    double* __restrict sy = pairs.sy.data();
    double* __restrict sz = pairs.sz.data();
    std::uint32_t* __restrict stamp = pairs.contact_stamp.data();
    const double* __restrict rest = WithRest ? pairs.rest_overlap.data() : nullptr;

    // The candidates go through both passes a block at a time, so pass 2 finds
    // in cache the spheres pass 1 has just read (the whole share at once left
    // them evicted by the time pass 2 came to them).
    constexpr std::int64_t block = 4096;
    std::vector<std::uint32_t>& active_list = pairs.active[static_cast<std::size_t>(t)];
    if (active_list.size() < static_cast<std::size_t>(block)) {
      active_list.resize(static_cast<std::size_t>(block));
    }
    std::uint32_t* __restrict active = active_list.data();
    // Pass 1 on candidates [k0, k1): the overlapping ones into `active`, their count returned.
    auto overlapping = [&](std::int64_t k0, std::int64_t k1) {
      std::size_t count = 0;
      for (std::int64_t k = k0; k < k1; ++k) {
        const std::uint32_t a = pi[k];
        const std::uint32_t b = pj[k];
        const double dx = x[b] - x[a];
        const double dy = y[b] - y[a];
        const double dz = z[b] - z[a];
        double rsum = rad[a] + rad[b];
        if constexpr (WithRest) {
          rsum = std::max(rsum - rest[k], 0.0);
        }
        active[count] = static_cast<std::uint32_t>(k);
        count += dx * dx + dy * dy + dz * dz < rsum * rsum ? 1 : 0;
      }
      return count;
    };
    std::uint8_t* const touched = acc.touched.data();
    std::vector<std::uint32_t>& touched_slots = acc.slots;
    // Where a force on slot s goes: its own slots directly, later threads' into the buffer
    // (each such slot listed once, for the caller's sum).
    auto destination = [&](std::uint32_t s, auto buffered) -> double* const* {
      if constexpr (decltype(buffered)::value) {
        if (s >= own_end) {
          if (touched[s] == 0) {
            touched[s] = 1;
            touched_slots.push_back(s);
          }
          return buffer;
        }
      }
      return direct;
    };
    // Pass 2 in chunks of `kernel_chunk` overlapping candidates, three phases each:
    //   a. gather: the pair's relative position and velocity, radii, lever-arm spin,
    //      spring (zero for a new contact) and masses, into contiguous rows;
    //   b. law_chunk: the law and the spring on those rows (vectorised: no gathers,
    //      no write to a sphere);
    //   c. scatter: springs back by pair, forces and torques onto both spheres in
    //      the candidates' order (so the sums' order is the one-contact-at-a-time
    //      loop's). The last thread (and a single one) writes only its own slots:
    //      a loop without the destination choice.
    constexpr std::size_t chunk = kernel_chunk;
    alignas(64) double in[17][chunk];
    alignas(64) double cf[9][chunk];
    // A law that ignores the masses reads ones (defined values, never gathered).
    const bool with_mass = law.uses_mass();
    if (!with_mass) {
      std::fill_n(in[15], chunk, 1.0);
      std::fill_n(in[16], chunk, 1.0);
    }
    auto evaluate = [&](auto buffered) {
      for (std::int64_t k0 = k_begin; k0 < k_end; k0 += block) {
        const std::size_t active_count = overlapping(k0, std::min(k0 + block, k_end));
        for (std::size_t m0 = 0; m0 < active_count; m0 += chunk) {
          const std::size_t len = std::min(chunk, active_count - m0);
          for (std::size_t q = 0; q < len; ++q) {
            const std::uint32_t k = active[m0 + q];
            const std::uint32_t a = pi[k];
            const std::uint32_t b = pj[k];
            const double ra = rad[a];
            const double rb = rad[b];
            in[0][q] = x[b] - x[a];
            in[1][q] = y[b] - y[a];
            in[2][q] = z[b] - z[a];
            in[3][q] = ra;
            in[4][q] = rb;
            in[5][q] = vx[a] - vx[b];
            in[6][q] = vy[a] - vy[b];
            in[7][q] = vz[a] - vz[b];
            in[8][q] = ra * wx[a] + rb * wx[b];
            in[9][q] = ra * wy[a] + rb * wy[b];
            in[10][q] = ra * wz[a] + rb * wz[b];
            in[11][q] = WithRest ? rest[k] : 0.0;
            const bool fresh = stamp[k] != previous;
            stamp[k] = current;
            in[12][q] = fresh ? 0.0 : sx[k];
            in[13][q] = fresh ? 0.0 : sy[k];
            in[14][q] = fresh ? 0.0 : sz[k];
            if (with_mass) {
              in[15][q] = mass[a];
              in[16][q] = mass[b];
            }
          }
          law_chunk<Law, WithRest>(law, len, in, cf, dt);
          for (std::size_t q = 0; q < len; ++q) {
            const std::uint32_t k = active[m0 + q];
            const std::uint32_t a = pi[k];
            const std::uint32_t b = pj[k];
            sx[k] = in[12][q];
            sy[k] = in[13][q];
            sz[k] = in[14][q];
            double* const* to_a = destination(a, buffered);
            double* const* to_b = destination(b, buffered);
            to_a[0][a] += cf[0][q];
            to_a[1][a] += cf[1][q];
            to_a[2][a] += cf[2][q];
            to_a[3][a] += cf[3][q];
            to_a[4][a] += cf[4][q];
            to_a[5][a] += cf[5][q];
            to_b[0][b] -= cf[0][q];
            to_b[1][b] -= cf[1][q];
            to_b[2][b] -= cf[2][q];
            to_b[3][b] += cf[6][q];
            to_b[4][b] += cf[7][q];
            to_b[5][b] += cf[8][q];
          }
        }
      }
    };
    if (own_end < n_particles) {
      evaluate(std::true_type{});
    } else {
      evaluate(std::false_type{});
    }
  }
}

template <class Law>
inline void wall_contact(const Law& law, state::ParticleStore& p, WallContacts& w, std::size_t e,
                         double dt) {
  const std::uint32_t s = w.slot[e];
  const auto& wall = w.walls[w.wall[e]];
  const double r = p.radius[s];
  const Vec3 x{p.x[s], p.y[s], p.z[s]};
  const double distance = dot(x - wall.point, wall.normal);
  if (distance >= r) {
    if (w.touching[e] != 0) {
      w.touching[e] = 0;
      w.sx[e] = w.sy[e] = w.sz[e] = 0;
      w.fx[e] = w.fy[e] = w.fz[e] = 0;
    }
    return;
  }
  const Vec3 normal = -wall.normal;  // from the sphere into the wall
  const Vec3 vc = Vec3{p.vx[s], p.vy[s], p.vz[s]} - wall.velocity +
                  cross(Vec3{r * p.wx[s], r * p.wy[s], r * p.wz[s]}, normal);
  const double vn = dot(vc, normal);
  const Vec3 vt = vc - vn * normal;
  const NormalResponse resp =
      law.normal(ContactState{r - distance, vn, r, HUGE_VAL, p.mass[s], HUGE_VAL});
  w.touching[e] = 1;
  const Vec3 ft = tangential_force(w.sx[e], w.sy[e], w.sz[e], normal, vt, resp.tangential_stiffness,
                                   law.friction * resp.normal_force, dt);
  const Vec3 f = ft - resp.normal_force * normal;
  const Vec3 c = cross(normal, ft);
  p.fx[s] += f.x;
  p.fy[s] += f.y;
  p.fz[s] += f.z;
  p.tx[s] += r * c.x;
  p.ty[s] += r * c.y;
  p.tz[s] += r * c.z;
  w.fx[e] = -f.x;
  w.fy[e] = -f.y;
  w.fz[e] = -f.z;
}

// Walls: entries are sorted by slot, and a sphere can touch two walls in a
// corner, so each thread takes a contiguous block of entries that starts and
// ends on a slot boundary (no two threads write the same sphere).
template <class Law>
void wall_forces(const Law& law, state::ParticleStore& p, WallContacts& w, double dt, int threads) {
  const std::size_t entries = w.size();
#pragma omp parallel num_threads(threads)
  {
    const auto t = static_cast<std::size_t>(omp_get_thread_num());
    const auto nt = static_cast<std::size_t>(omp_get_num_threads());
    auto boundary = [&](std::size_t k) {
      std::size_t e = entries * k / nt;
      while (e > 0 && e < entries && w.slot[e] == w.slot[e - 1]) {
        ++e;
      }
      return e;
    };
    const std::size_t begin = boundary(t);
    const std::size_t end = boundary(t + 1);
    for (std::size_t e = begin; e < end; ++e) {
      wall_contact(law, p, w, e, dt);
    }
  }
}

template <class Law>
class KernelFor final : public ContactKernel {
 public:
  explicit KernelFor(const ContactLawSettings& settings) : settings_(settings), law_(settings) {}
  void pair_forces(state::ParticleStore& particles, PairContacts& pairs, double dt,
                   int threads) const override {
    if (pairs.rest_overlap.empty()) {
      detail::pair_forces<Law, false>(law_, particles, pairs, dt, threads);
    } else {
      detail::pair_forces<Law, true>(law_, particles, pairs, dt, threads);
    }
  }
  void wall_forces(state::ParticleStore& particles, WallContacts& walls, double dt,
                   int threads) const override {
    detail::wall_forces(law_, particles, walls, dt, threads);
  }
  void surface_forces(std::span<SurfaceContact> contacts) const override {
    for (auto& c : contacts) {
      const NormalResponse r =
          law_.normal(ContactState{c.overlap, c.approach_speed, c.radius, HUGE_VAL, c.mass, HUGE_VAL});
      // The servo's stiffness: 1.5 F_el / delta bounds dF/d(delta) for the
      // linear (F / delta) and Hertz (1.5 F / delta) laws alike.
      const NormalResponse elastic =
          law_.normal(ContactState{c.overlap, 0.0, c.radius, HUGE_VAL, c.mass, HUGE_VAL});
      // The dashpot: F(delta, 1 m/s) - F(delta, 0) = c_n for a closing contact.
      const NormalResponse closing =
          law_.normal(ContactState{c.overlap, 1.0, c.radius, HUGE_VAL, c.mass, HUGE_VAL});
      c.normal_force = r.normal_force;
      c.stiffness = 1.5 * elastic.normal_force / c.overlap;
      if (c.dt > 0) {
        c.stiffness += (closing.normal_force - elastic.normal_force) / c.dt;
      }
    }
  }
  double normal_energy(double overlap, double radius_i, double radius_j, double mass_i,
                       double mass_j) const override {
    // Gauss-Legendre, 8 points on [0, overlap]: exact for the linear law,
    // 1e-6 relative for Hertz's delta^(3/2).
    static constexpr double node[4] = {0.1834346424956498, 0.5255324099163290,
                                       0.7966664774136267, 0.9602898564975363};
    static constexpr double weight[4] = {0.3626837833783620, 0.3137066458778873,
                                         0.2223810344533745, 0.1012285362903763};
    double sum = 0;
    for (int k = 0; k < 4; ++k) {
      for (const double sign : {-1.0, 1.0}) {
        const double s = 0.5 * overlap * (1 + sign * node[k]);
        sum += weight[k] *
               law_.normal(ContactState{s, 0.0, radius_i, radius_j, mass_i, mass_j}).normal_force;
      }
    }
    return 0.5 * overlap * sum;
  }
  double overlap_at_force(double force, double radius_i, double radius_j, double mass_i,
                          double mass_j) const override {
    // Bisection on the law's elastic normal force, monotone in the overlap.
    auto at = [&](double s) {
      return law_.normal(ContactState{s, 0.0, radius_i, radius_j, mass_i, mass_j}).normal_force;
    };
    double hi = 1e-9 * std::min(radius_i, radius_j);
    while (at(hi) < force && hi < 1e3 * std::min(radius_i, radius_j)) {
      hi *= 2;
    }
    double lo = 0;
    for (int k = 0; k < 80 && hi - lo > 1e-15 * hi; ++k) {
      const double mid = 0.5 * (lo + hi);
      (at(mid) < force ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  }
  [[nodiscard]] double max_stiffness(double radius, double mass) const override {
    return law_.max_stiffness(radius, mass);
  }
  [[nodiscard]] double critical_timestep(double radius, double mass,
                                         double density) const override {
    return law_.critical_timestep(radius, mass, density);
  }
  [[nodiscard]] const ContactLawSettings& settings() const override { return settings_; }

 private:
  ContactLawSettings settings_;
  Law law_;
};

}  // namespace crushdem::contact::detail
