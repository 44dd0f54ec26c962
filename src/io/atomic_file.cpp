#include "crushdem/io/atomic_file.hpp"

#include <fstream>
#include <system_error>

#include "crushdem/core/error.hpp"

namespace crushdem::io {

void write_file_atomically(const std::filesystem::path& path,
                           const std::function<void(std::ostream&)>& writer) {
  std::filesystem::path tmp = path;
  tmp += ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      throw RuntimeFault("cannot open '" + tmp.string() + "' for writing");
    }
    try {
      writer(out);
    } catch (...) {
      out.close();
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      throw;
    }
    out.flush();
    if (!out) {
      out.close();
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      throw RuntimeFault("write to '" + tmp.string() + "' failed (disk full?)");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw RuntimeFault("cannot rename '" + tmp.string() + "' to '" + path.string() + "'");
  }
}

void ensure_writable_directory(const std::filesystem::path& dir, const std::string& option) {
  std::error_code ec;
  if (std::filesystem::exists(dir, ec) && !std::filesystem::is_directory(dir, ec)) {
    throw InputError("command line", option, dir.string(), "a directory, not an existing file");
  }
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    throw InputError("command line", option, dir.string(),
                     "a directory that can be created (" + ec.message() + ")");
  }
  const std::filesystem::path probe = dir / ".crushdem-write-probe";
  {
    std::ofstream out(probe);
    if (!out) {
      throw InputError("command line", option, dir.string(), "a writable directory");
    }
  }
  std::filesystem::remove(probe, ec);
}

}  // namespace crushdem::io
