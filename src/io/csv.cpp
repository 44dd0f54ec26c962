// Numeric CSV reader. The files are big (an Apollonian packing: 473,039 sphere
// rows and about 2.5 million contact rows), so the whole file is read at once
// and fields are parsed in place with std::from_chars: no per-field strings,
// no locale (a decimal point is always '.').
#include "crushdem/io/csv.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string_view>
#include <system_error>

#include "crushdem/core/error.hpp"

namespace crushdem::io {

namespace {

// Ids are stored as doubles; integers are exact up to 2^53.
constexpr double largest_exact_integer = 9007199254740992.0;

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) {
    s.remove_prefix(1);
  }
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

bool skipped(std::string_view line) {
  const std::string_view t = trim(line);
  return t.empty() || t.front() == '#';
}

std::string at_line(const std::filesystem::path& path, std::size_t line) {
  return path.string() + ":" + std::to_string(line);
}

const char* allowed_text(CsvValue value) {
  switch (value) {
    case CsvValue::finite:
      return "a finite number";
    case CsvValue::positive:
      return "a finite number > 0";
    case CsvValue::non_negative_integer:
      return "a non-negative integer below 2^53";
  }
  return "";
}

// Parses one field; returns false if it is not a number of the wanted kind.
bool parse_field(std::string_view field, CsvValue kind, double& value) {
  if (!field.empty() && field.front() == '+') {
    field.remove_prefix(1);  // from_chars rejects a leading '+', people write it
  }
  if (field.empty()) {
    return false;
  }
  const char* end = field.data() + field.size();
  const auto [ptr, ec] = std::from_chars(field.data(), end, value);
  if (ec != std::errc() || ptr != end || !std::isfinite(value)) {
    return false;
  }
  switch (kind) {
    case CsvValue::finite:
      return true;
    case CsvValue::positive:
      return value > 0;
    case CsvValue::non_negative_integer:
      return value >= 0 && value < largest_exact_integer && std::floor(value) == value;
  }
  return false;
}

}  // namespace

bool CsvTable::has(const std::string& name) const {
  for (const auto& n : names) {
    if (n == name) {
      return true;
    }
  }
  return false;
}

const std::vector<double>& CsvTable::column(const std::string& name) const {
  for (std::size_t c = 0; c < names.size(); ++c) {
    if (names[c] == name) {
      return columns[c];
    }
  }
  throw std::out_of_range("CsvTable: column '" + name + "' was not read from " + source.string());
}

std::string CsvTable::where(std::size_t row) const { return at_line(source, line.at(row)); }

CsvTable read_csv(const std::filesystem::path& path, const std::vector<CsvColumnSpec>& spec) {
  std::string text;
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) {
      throw InputError(path.string(), "file", path.string(), "an existing, readable file");
    }
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (in.bad()) {
      throw InputError(path.string(), "file", path.string(), "a readable file (read failed)");
    }
  }

  CsvTable table;
  table.source = path;
  const std::string_view all(text);
  std::size_t pos = 0;
  std::size_t line_number = 0;
  auto next_line = [&](std::string_view& line) {
    if (pos >= all.size()) {
      return false;
    }
    const std::size_t eol = all.find('\n', pos);
    const std::size_t stop = eol == std::string_view::npos ? all.size() : eol;
    line = all.substr(pos, stop - pos);
    pos = stop + 1;
    ++line_number;
    return true;
  };

  // Header: the first line that is not blank or a comment.
  std::string_view line;
  bool have_header = false;
  while (next_line(line)) {
    if (!skipped(line)) {
      have_header = true;
      break;
    }
  }
  std::string expected;
  for (const auto& column : spec) {
    expected += (expected.empty() ? "" : ",") + column.name;
  }
  if (!have_header) {
    throw InputError(path.string(), "header", "",
                     "a first line naming the columns, e.g. " + expected);
  }
  const std::size_t header_line = line_number;
  const std::string header_text(trim(line));

  std::vector<std::string> header_names;
  for (std::size_t start = 0;;) {
    const std::size_t comma = line.find(',', start);
    const std::string_view raw = line.substr(
        start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    header_names.emplace_back(trim(raw));
    if (comma == std::string_view::npos) {
      break;
    }
    start = comma + 1;
  }
  for (std::size_t f = 0; f < header_names.size(); ++f) {
    if (header_names[f].empty()) {
      throw InputError(at_line(path, header_line), "header", header_text,
                       "comma-separated column names, none empty");
    }
    for (std::size_t g = 0; g < f; ++g) {
      if (header_names[g] == header_names[f]) {
        throw InputError(at_line(path, header_line), "header", header_text,
                         "each column name once ('" + header_names[f] + "' repeats)");
      }
    }
  }
  // Per header field: which table column it fills (-1: a column we skip) and
  // what its values must be.
  std::vector<CsvValue> kind_of_field(header_names.size(), CsvValue::finite);
  std::vector<int> column_of_field(header_names.size(), -1);
  for (std::size_t s = 0; s < spec.size(); ++s) {
    bool found = false;
    for (std::size_t f = 0; f < header_names.size(); ++f) {
      if (header_names[f] == spec[s].name) {
        found = true;
        column_of_field[f] = static_cast<int>(table.names.size());
        kind_of_field[f] = spec[s].value;
        table.names.push_back(spec[s].name);
      }
    }
    if (!found && spec[s].required) {
      throw InputError(
          at_line(path, header_line), "header", header_text,
          "a header with the columns " + expected + " (missing: " + spec[s].name + ")");
    }
  }
  table.columns.resize(table.names.size());

  // Rows.
  const std::size_t field_count = header_names.size();
  while (next_line(line)) {
    if (skipped(line)) {
      continue;
    }
    std::size_t field = 0;
    std::size_t start = 0;
    for (;;) {
      const std::size_t comma = line.find(',', start);
      const std::size_t stop = comma == std::string_view::npos ? line.size() : comma;
      if (field < field_count && column_of_field[field] >= 0) {
        const std::string_view value_text = trim(line.substr(start, stop - start));
        double value = 0;
        if (!parse_field(value_text, kind_of_field[field], value)) {
          throw InputError(at_line(path, line_number), "column " + header_names[field],
                           std::string(value_text), allowed_text(kind_of_field[field]));
        }
        table.columns[static_cast<std::size_t>(column_of_field[field])].push_back(value);
      }
      ++field;
      if (comma == std::string_view::npos) {
        break;
      }
      start = comma + 1;
    }
    if (field != field_count) {
      throw InputError(at_line(path, line_number), "field count", std::to_string(field),
                       std::to_string(field_count) + " fields, as in the header (line " +
                           std::to_string(header_line) + ": " + header_text + ")");
    }
    table.line.push_back(line_number);
  }
  return table;
}

}  // namespace crushdem::io
