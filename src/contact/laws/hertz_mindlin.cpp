// Simplified Hertz-Mindlin with no-slip tangential stiffness and the
// Tsuji-type viscous damping used by PFC and LIGGGHTS. See contact_law.hpp.
#include <cmath>
#include <numbers>

#include "../contact_kernel.hpp"
#include "laws.hpp"

namespace crushdem::contact::laws {

namespace {

struct HertzMindlinLaw {
  explicit HertzMindlinLaw(const ContactLawSettings& s)
      : friction(s.friction), shear_modulus(s.shear_modulus), poisson(s.poisson_ratio) {
    const double young = 2 * shear_modulus * (1 + poisson);
    effective_young = young / (2 * (1 - poisson * poisson));
    effective_shear = shear_modulus / (2 * (2 - poisson));
    if (s.restitution > 0 && s.restitution < 1) {
      const double l = std::log(s.restitution);
      beta = l / std::sqrt(l * l + std::numbers::pi * std::numbers::pi);  // < 0
    }
  }

  [[nodiscard]] detail::NormalResponse normal(const detail::ContactState& c) const {
    const bool wall = std::isinf(c.radius_j);
    const double r_eff = wall ? c.radius_i : c.radius_i * c.radius_j / (c.radius_i + c.radius_j);
    const double m_eff = wall ? c.mass_i : c.mass_i * c.mass_j / (c.mass_i + c.mass_j);
    const double root = std::sqrt(r_eff * c.overlap);
    const double sn = 2 * effective_young * root;
    const double elastic = 4.0 / 3.0 * effective_young * root * c.overlap;
    const double damping = -2 * std::sqrt(5.0 / 6.0) * beta * std::sqrt(sn * m_eff);
    const double fn = elastic + damping * c.approach_speed;
    return {fn > 0 ? fn : 0.0, 8 * effective_shear * root};
  }

  [[nodiscard]] static bool uses_mass() { return true; }

  [[nodiscard]] double max_stiffness(double radius, double /*mass*/) const {
    // Normal tangent stiffness dF/d(delta) = 2 E* sqrt(R* delta) with a wall at
    // an overlap of 1% of the radius (far beyond a quasi-static contact).
    return 2 * effective_young * std::sqrt(radius * 0.01 * radius);
  }
  [[nodiscard]] double critical_timestep(double radius, double /*mass*/, double density) const {
    // Rayleigh time step (as LIGGGHTS and YADE report it).
    return std::numbers::pi * radius * std::sqrt(density / shear_modulus) /
           (0.1631 * poisson + 0.8766);
  }

  double friction;
  double shear_modulus;
  double poisson;
  double effective_young = 0;
  double effective_shear = 0;
  double beta = 0;
};

}  // namespace

std::unique_ptr<ContactKernel> make_hertz_mindlin(const ContactLawSettings& settings) {
  return std::make_unique<detail::KernelFor<HertzMindlinLaw>>(settings);
}

}  // namespace crushdem::contact::laws
