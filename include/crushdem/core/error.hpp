#pragma once
// Errors by kind (STYLE.md point 11):
//  - programmer errors are assertions;
//  - user errors (bad option, bad file, bad config) are InputError, raised before
//    any work starts, naming the source (file or option), the key, the value and
//    what is allowed;
//  - runtime limits (NaN, lost particle, memory budget) are RuntimeFault.
#include <stdexcept>
#include <string>

namespace crushdem {

class InputError : public std::runtime_error {
public:
  // source: file path (with ":line" where it helps) or "command line";
  // key: option or field name; value: what was given; allowed: what would be accepted.
  InputError(std::string source, std::string key, std::string value, std::string allowed);
  explicit InputError(const std::string& message) : std::runtime_error(message) {}

  [[nodiscard]] const std::string& source() const { return source_; }
  [[nodiscard]] const std::string& key() const { return key_; }

private:
  std::string source_;
  std::string key_;
};

class RuntimeFault : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

}  // namespace crushdem
