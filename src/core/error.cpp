#include "crushdem/core/error.hpp"

#include <utility>

namespace crushdem {

namespace {
std::string compose(const std::string& source, const std::string& key, const std::string& value,
                    const std::string& allowed) {
  std::string message = source + ": " + key;
  message += " = '" + value + "' is not allowed";
  if (!allowed.empty()) {
    message += " (allowed: " + allowed + ")";
  }
  return message;
}
}  // namespace

InputError::InputError(std::string source, std::string key, std::string value, std::string allowed)
    : std::runtime_error(compose(source, key, value, allowed)),
      source_(std::move(source)),
      key_(std::move(key)) {}

}  // namespace crushdem
