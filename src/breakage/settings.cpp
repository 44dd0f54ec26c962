#include "crushdem/breakage/settings.hpp"

#include "crushdem/core/error.hpp"

namespace crushdem::breakage {

void validate(const CrushingSettings& settings, const std::string& source) {
  validate(settings.weibull, source);
  if (settings.check_interval < 1) {
    throw InputError(source, "breakage.check_interval", std::to_string(settings.check_interval),
                     "an interval >= 1 [steps]");
  }
}

const char* overlap_policy_name(FragmentOverlap overlap) {
  return overlap == FragmentOverlap::full ? "full" : "gradual";
}

}  // namespace crushdem::breakage
