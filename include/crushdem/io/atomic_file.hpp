#pragma once
// Output files are written whole or not at all: content goes to "<name>.tmp"
// beside the target and is renamed over it only after a successful flush, so an
// interrupted or failed run never leaves a half-written file behind.
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <string>

namespace crushdem::io {

// Writes the file through `writer`; throws RuntimeFault on an I/O failure and
// removes the temporary file.
void write_file_atomically(const std::filesystem::path& path,
                           const std::function<void(std::ostream&)>& writer);

// Creates `dir` (and parents) if needed and checks that a file can be created
// in it. Throws InputError naming `option` and the directory otherwise. Called
// before any work starts.
void ensure_writable_directory(const std::filesystem::path& dir, const std::string& option);

}  // namespace crushdem::io
