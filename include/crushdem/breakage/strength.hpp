#pragma once
// Particle strength for crushing: a Weibull distribution with a size effect
// (McDowell & de Bono 2013; DESIGN.md section 3, docs/breakage.md).
//
// A particle of size d (equivalent diameter d_e) survives an octahedral shear
// stress q with probability
//   P_survive(q, d) = exp(-(q / q0(d))^m),   q0(d) = q0_ref (d / d_ref)^(-3/m),
// so the mean strength q0(d) Gamma(1 + 1/m) scales as d^(-3/m).
// Each particle gets one strength at creation, drawn by inverting the CDF:
//   strength = q0(d) (-ln U)^(1/m),   U uniform in (0, 1],
// with U a hash of (seed, particle id): a counter-based draw, so a particle's
// strength depends only on the run's seed and its own id, never on the number
// of threads or the order in which fragments are created (STYLE.md point 13).
#include <cstdint>
#include <string>

namespace crushdem::breakage {

struct WeibullSettings {
  double modulus = 3.3;    // Weibull modulus m [-], > 0 (config key breakage.weibull_modulus)
  double q0_ref = 37.5e6;  // [Pa] characteristic strength at d_ref, > 0 (breakage.q0)
  double d_ref = 2e-3;     // [m] reference size, > 0 (breakage.d_ref)
};

// InputError naming `source` and the key (breakage.weibull_modulus,
// breakage.q0, breakage.d_ref) for a non-finite or non-positive value.
void validate(const WeibullSettings& settings, const std::string& source);

// q0(d) = q0_ref (d / d_ref)^(-3/m) [Pa] for a particle of size d [m] > 0:
// the stress a particle of that size survives with probability 1/e.
[[nodiscard]] double characteristic_strength(const WeibullSettings& settings, double diameter);

// exp(-(q / q0(d))^m) [-] for an octahedral shear stress q [Pa] >= 0.
[[nodiscard]] double survival_probability(const WeibullSettings& settings, double q,
                                          double diameter);

// The uniform deviate U in (0, 1] of particle `particle_id` in a run seeded by
// `seed`: splitmix64 finalisers of (seed, id), top 53 bits. Pure function.
[[nodiscard]] double strength_uniform(std::uint64_t seed, std::uint64_t particle_id);

// The strength [Pa] of particle `particle_id`, of size `diameter` [m], in a
// run seeded by `seed`: q0(d) (-ln U)^(1/m) with U = strength_uniform(seed, id).
[[nodiscard]] double strength_of(const WeibullSettings& settings, std::uint64_t seed,
                                 std::uint64_t particle_id, double diameter);

}  // namespace crushdem::breakage
