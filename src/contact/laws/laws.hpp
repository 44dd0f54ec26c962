#pragma once
// Factories of the registered laws (one file each in this folder).
#include <memory>

#include "crushdem/contact/contact_law.hpp"

namespace crushdem::contact::laws {
std::unique_ptr<ContactKernel> make_linear(const ContactLawSettings& settings);
std::unique_ptr<ContactKernel> make_hertz_mindlin(const ContactLawSettings& settings);
}  // namespace crushdem::contact::laws
