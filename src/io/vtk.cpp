#include "crushdem/io/vtk.hpp"

#include <cstring>
#include <ostream>
#include <stdexcept>

#include "crushdem/io/atomic_file.hpp"

namespace crushdem::io {

namespace {

struct Block {
  std::string xml_open;  // the <DataArray ...> tag, offset filled in
  std::vector<char> bytes;
};

template <class T>
std::vector<char> raw(const std::vector<T>& values) {
  std::vector<char> bytes(sizeof(std::uint64_t) + values.size() * sizeof(T));
  const std::uint64_t size = values.size() * sizeof(T);
  std::memcpy(bytes.data(), &size, sizeof(size));
  if (!values.empty()) {
    std::memcpy(bytes.data() + sizeof(size), values.data(), size);
  }
  return bytes;
}

}  // namespace

void write_point_cloud_vtp(const std::filesystem::path& path, const std::vector<double>& x,
                           const std::vector<double>& y, const std::vector<double>& z,
                           const std::vector<PointArray>& arrays) {
  const std::size_t n = x.size();
  if (y.size() != n || z.size() != n) {
    throw std::invalid_argument("write_point_cloud_vtp: coordinate arrays differ in length");
  }
  std::vector<double> points(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    points[3 * i] = x[i];
    points[3 * i + 1] = y[i];
    points[3 * i + 2] = z[i];
  }
  std::vector<std::int64_t> connectivity(n);
  std::vector<std::int64_t> offsets(n);
  for (std::size_t i = 0; i < n; ++i) {
    connectivity[i] = static_cast<std::int64_t>(i);
    offsets[i] = static_cast<std::int64_t>(i + 1);
  }
  std::vector<Block> point_data;
  for (const auto& a : arrays) {
    const bool is_float = !a.float64.empty() || a.int64.empty();
    const std::size_t count = is_float ? a.float64.size() : a.int64.size();
    if (count != n) {
      throw std::invalid_argument("write_point_cloud_vtp: array '" + a.name + "' has " +
                                  std::to_string(count) + " values for " + std::to_string(n) +
                                  " points");
    }
    point_data.push_back({"<DataArray type=\"" + std::string(is_float ? "Float64" : "Int64") +
                              "\" Name=\"" + a.name + "\" format=\"appended\" offset=\"",
                          is_float ? raw(a.float64) : raw(a.int64)});
  }
  Block point_block{"<DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" "
                    "format=\"appended\" offset=\"",
                    raw(points)};
  Block conn_block{"<DataArray type=\"Int64\" Name=\"connectivity\" format=\"appended\" offset=\"",
                   raw(connectivity)};
  Block off_block{"<DataArray type=\"Int64\" Name=\"offsets\" format=\"appended\" offset=\"",
                  raw(offsets)};

  write_file_atomically(path, [&](std::ostream& out) {
    std::size_t offset = 0;
    auto tag = [&](const Block& b) {
      out << "        " << b.xml_open << offset << "\"/>\n";
      offset += b.bytes.size();
    };
    out << "<?xml version=\"1.0\"?>\n"
           "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
           "header_type=\"UInt64\">\n"
           "  <PolyData>\n"
        << "    <Piece NumberOfPoints=\"" << n << "\" NumberOfVerts=\"" << n
        << "\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n"
        << "      <PointData>\n";
    for (const auto& b : point_data) {
      tag(b);
    }
    out << "      </PointData>\n      <Points>\n";
    tag(point_block);
    out << "      </Points>\n      <Verts>\n";
    tag(conn_block);
    tag(off_block);
    out << "      </Verts>\n    </Piece>\n  </PolyData>\n  <AppendedData encoding=\"raw\">\n   _";
    for (const auto& b : point_data) {
      out.write(b.bytes.data(), static_cast<std::streamsize>(b.bytes.size()));
    }
    for (const Block* b : {&point_block, &conn_block, &off_block}) {
      out.write(b->bytes.data(), static_cast<std::streamsize>(b->bytes.size()));
    }
    out << "\n  </AppendedData>\n</VTKFile>\n";
  });
}

}  // namespace crushdem::io
