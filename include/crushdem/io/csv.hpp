#pragma once
// Numeric CSV tables (particle and contact lists).
//
// Format read: one header line of column names, then one row per line, fields
// separated by commas. Blank lines and lines starting with '#' are skipped
// anywhere; spaces and tabs around fields and a trailing '\r' (Windows line
// ends) are ignored; quoting is not supported (every field read is a number).
// Columns are found by name, in any order; columns not asked for are kept
// unparsed and may hold anything, but every row must have as many fields as
// the header.
//
// Every problem is an InputError naming the file and the 1-based line, e.g.
//   "spheres.csv:17: column r = 'abc' is not allowed (allowed: a finite number)".
#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

namespace crushdem::io {

// What a column's values must be.
enum class CsvValue {
  finite,                // any finite number (no NaN, no inf)
  positive,              // finite and > 0 (radii, volumes)
  non_negative_integer,  // 0, 1, 2, ... written without a fraction (ids), below 2^53
};

struct CsvColumnSpec {
  std::string name;
  CsvValue value = CsvValue::finite;
  bool required = true;  // a missing required column is an error naming the header line
};

struct CsvTable {
  std::filesystem::path source;    // the file as given
  std::vector<std::string> names;  // the requested columns present in the file (spec order)
  std::vector<std::vector<double>> columns;  // columns[c][row], parallel to names
  std::vector<std::size_t> line;             // file line (1-based) of each row, for later messages

  [[nodiscard]] std::size_t rows() const { return line.size(); }
  [[nodiscard]] bool has(const std::string& name) const;
  // The named column; throws std::out_of_range if it was not read.
  [[nodiscard]] const std::vector<double>& column(const std::string& name) const;
  // "file:line" of a row, for error messages about its content.
  [[nodiscard]] std::string where(std::size_t row) const;
};

// Reads `path`, parsing the columns in `spec` (other columns are skipped).
// Throws InputError for an unreadable file, a missing header, a missing
// required column, a duplicate column name, a row with the wrong number of
// fields, or a field that is not a number of the required kind.
CsvTable read_csv(const std::filesystem::path& path, const std::vector<CsvColumnSpec>& spec);

}  // namespace crushdem::io
