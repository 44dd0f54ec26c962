#include "crushdem/breakage/strength.hpp"

#include <cassert>
#include <cmath>
#include <sstream>

#include "crushdem/core/error.hpp"

namespace crushdem::breakage {

namespace {

std::string show(double value) {
  std::ostringstream out;
  out.precision(17);
  out << value;
  return out.str();
}

// The splitmix64 output function (Steele, Lea & Flood 2014; Vigna's reference
// code): a bijective mixer of 64-bit words with full avalanche.
constexpr std::uint64_t splitmix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

}  // namespace

void validate(const WeibullSettings& settings, const std::string& source) {
  auto require_positive = [&source](double value, const char* key, const char* allowed) {
    if (!(std::isfinite(value) && value > 0)) {
      throw InputError(source, key, show(value), allowed);
    }
  };
  require_positive(settings.modulus, "breakage.weibull_modulus", "a finite number > 0 [-]");
  require_positive(settings.q0_ref, "breakage.q0", "a finite stress > 0 [Pa]");
  require_positive(settings.d_ref, "breakage.d_ref", "a finite length > 0 [m]");
}

double characteristic_strength(const WeibullSettings& settings, double diameter) {
  assert(diameter > 0);
  return settings.q0_ref * std::pow(diameter / settings.d_ref, -3.0 / settings.modulus);
}

double survival_probability(const WeibullSettings& settings, double q, double diameter) {
  assert(q >= 0);
  return std::exp(-std::pow(q / characteristic_strength(settings, diameter), settings.modulus));
}

double strength_uniform(std::uint64_t seed, std::uint64_t particle_id) {
  // Two rounds, so that (seed, id) and (seed', id') with seed ^ id = seed' ^ id'
  // do not collide.
  const std::uint64_t h = splitmix64(splitmix64(seed) ^ particle_id);
  // (k + 1) 2^-53 for k in [0, 2^53): exactly representable, in (0, 1].
  return static_cast<double>((h >> 11) + 1) * 0x1.0p-53;
}

double strength_of(const WeibullSettings& settings, std::uint64_t seed, std::uint64_t particle_id,
                   double diameter) {
  const double u = strength_uniform(seed, particle_id);
  return characteristic_strength(settings, diameter) *
         std::pow(-std::log(u), 1.0 / settings.modulus);
}

}  // namespace crushdem::breakage
