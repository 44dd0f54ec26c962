#include "crushdem/io/vtu.hpp"

#include <fmt/format.h>

#include <bit>
#include <cstring>
#include <ostream>
#include <stdexcept>
#include <utility>

#include "crushdem/io/atomic_file.hpp"

namespace crushdem::io {

static_assert(std::endian::native == std::endian::little,
              "the raw VTK encoding below writes host bytes and declares LittleEndian");

namespace {

struct Block {
  std::string xml_open;  // the <DataArray ...> tag up to offset="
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

std::string xml_escaped(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

}  // namespace

namespace {

// The blocks of the point or cell arrays (`what` = "points" or "cells", of
// which there are `count`), in the order given.
std::vector<Block> data_blocks(const char* writer, const std::vector<VtuArray>& arrays,
                               std::size_t count, const char* what) {
  std::vector<Block> blocks;
  for (const auto& a : arrays) {
    const bool is_float = !a.float64.empty() || a.int64.empty();
    const std::size_t values = is_float ? a.float64.size() : a.int64.size();
    if (a.components < 1 || values != count * static_cast<std::size_t>(a.components)) {
      throw std::invalid_argument(
          fmt::format("{}: array '{}' has {} values for {} {} of {} components", writer, a.name,
                      values, count, what, a.components));
    }
    blocks.push_back(
        {fmt::format("<DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\" "
                     "format=\"appended\" offset=\"",
                     is_float ? "Float64" : "Int64", xml_escaped(a.name), a.components),
         is_float ? raw(a.float64) : raw(a.int64)});
  }
  return blocks;
}

// What goes into one VTK XML file besides the points.
struct Topology {
  const char* section = "";   // "Verts" (PolyData) or "Cells" (UnstructuredGrid)
  std::vector<Block> blocks;  // its arrays (connectivity, offsets[, types])
  std::size_t cells = 0;      // number of cells, for the cell data
  const std::vector<VtuArray>* cell_data = nullptr;  // none: no <CellData> section
};

// One VTK XML file in the appended raw encoding: the point data, the cell
// data (only where there is some, so files without it keep their bytes), the
// points, and the topology section. The appended blocks follow the tags' order.
void write_appended(const std::filesystem::path& path, const char* writer, const char* file_type,
                    const std::string& piece_attributes, const std::vector<double>& x,
                    const std::vector<double>& y, const std::vector<double>& z,
                    const std::vector<VtuArray>& point_data, const Topology& topology) {
  const std::size_t n = x.size();
  if (y.size() != n || z.size() != n) {
    throw std::invalid_argument(std::string(writer) + ": coordinate arrays differ in length");
  }
  std::vector<double> points(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    points[3 * i] = x[i];
    points[3 * i + 1] = y[i];
    points[3 * i + 2] = z[i];
  }
  const std::vector<Block> data = data_blocks(writer, point_data, n, "points");
  const bool has_cell_data = topology.cell_data != nullptr && !topology.cell_data->empty();
  const std::vector<Block> cell_data =
      has_cell_data ? data_blocks(writer, *topology.cell_data, topology.cells, "cells")
                    : std::vector<Block>{};
  const Block point_block{
      "<DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" "
      "format=\"appended\" offset=\"",
      raw(points)};

  write_file_atomically(path, [&](std::ostream& out) {
    std::size_t offset = 0;
    auto tag = [&](const Block& b) {
      out << "        " << b.xml_open << offset << "\"/>\n";
      offset += b.bytes.size();
    };
    auto bytes = [&](const Block& b) {
      out.write(b.bytes.data(), static_cast<std::streamsize>(b.bytes.size()));
    };
    out << "<?xml version=\"1.0\"?>\n"
        << "<VTKFile type=\"" << file_type << "\" version=\"1.0\" byte_order=\"LittleEndian\" "
        << "header_type=\"UInt64\">\n"
        << "  <" << file_type << ">\n"
        << "    <Piece " << piece_attributes << ">\n"
        << "      <PointData>\n";
    for (const auto& b : data) {
      tag(b);
    }
    out << "      </PointData>\n";
    if (has_cell_data) {
      out << "      <CellData>\n";
      for (const auto& b : cell_data) {
        tag(b);
      }
      out << "      </CellData>\n";
    }
    out << "      <Points>\n";
    tag(point_block);
    out << "      </Points>\n      <" << topology.section << ">\n";
    for (const auto& b : topology.blocks) {
      tag(b);
    }
    out << "      </" << topology.section << ">\n    </Piece>\n  </" << file_type << ">\n"
        << "  <AppendedData encoding=\"raw\">\n   _";
    for (const auto& b : data) {
      bytes(b);
    }
    for (const auto& b : cell_data) {
      bytes(b);
    }
    bytes(point_block);
    for (const auto& b : topology.blocks) {
      bytes(b);
    }
    out << "\n  </AppendedData>\n</VTKFile>\n";
  });
}

// One vertex per point: connectivity i and offsets i + 1.
std::vector<Block> vertex_blocks(std::size_t n) {
  std::vector<std::int64_t> connectivity(n);
  std::vector<std::int64_t> offsets(n);
  for (std::size_t i = 0; i < n; ++i) {
    connectivity[i] = static_cast<std::int64_t>(i);
    offsets[i] = static_cast<std::int64_t>(i + 1);
  }
  return {{"<DataArray type=\"Int64\" Name=\"connectivity\" format=\"appended\" offset=\"",
           raw(connectivity)},
          {"<DataArray type=\"Int64\" Name=\"offsets\" format=\"appended\" offset=\"",
           raw(offsets)}};
}

}  // namespace

void write_vertex_vtu(const std::filesystem::path& path, const std::vector<double>& x,
                      const std::vector<double>& y, const std::vector<double>& z,
                      const std::vector<VtuArray>& point_data) {
  const std::size_t n = x.size();
  std::vector<Block> cells = vertex_blocks(n);
  cells.push_back({"<DataArray type=\"UInt8\" Name=\"types\" format=\"appended\" offset=\"",
                   raw(std::vector<std::uint8_t>(n, 1))});  // VTK_VERTEX
  write_appended(path, "write_vertex_vtu", "UnstructuredGrid",
                 fmt::format("NumberOfPoints=\"{}\" NumberOfCells=\"{}\"", n, n), x, y, z,
                 point_data, {"Cells", std::move(cells), n, nullptr});
}

void write_triangle_vtu(const std::filesystem::path& path, const std::vector<double>& x,
                        const std::vector<double>& y, const std::vector<double>& z,
                        const std::vector<VtuTriangle>& triangles,
                        const std::vector<VtuArray>& point_data,
                        const std::vector<VtuArray>& cell_data) {
  const std::size_t n = x.size();
  const std::size_t cells = triangles.size();
  std::vector<std::int64_t> connectivity(3 * cells);
  std::vector<std::int64_t> offsets(cells);
  for (std::size_t t = 0; t < cells; ++t) {
    for (std::size_t k = 0; k < 3; ++k) {
      if (triangles[t][k] >= n) {
        throw std::invalid_argument(fmt::format(
            "write_triangle_vtu: triangle {} names point {} of {}", t, triangles[t][k], n));
      }
      connectivity[3 * t + k] = static_cast<std::int64_t>(triangles[t][k]);
    }
    offsets[t] = static_cast<std::int64_t>(3 * (t + 1));
  }
  std::vector<Block> blocks = {
      {"<DataArray type=\"Int64\" Name=\"connectivity\" format=\"appended\" offset=\"",
       raw(connectivity)},
      {"<DataArray type=\"Int64\" Name=\"offsets\" format=\"appended\" offset=\"", raw(offsets)},
      {"<DataArray type=\"UInt8\" Name=\"types\" format=\"appended\" offset=\"",
       raw(std::vector<std::uint8_t>(cells, 5))}};  // VTK_TRIANGLE
  write_appended(path, "write_triangle_vtu", "UnstructuredGrid",
                 fmt::format("NumberOfPoints=\"{}\" NumberOfCells=\"{}\"", n, cells), x, y, z,
                 point_data, {"Cells", std::move(blocks), cells, &cell_data});
}

void write_point_cloud_vtp(const std::filesystem::path& path, const std::vector<double>& x,
                           const std::vector<double>& y, const std::vector<double>& z,
                           const std::vector<VtuArray>& point_data) {
  const std::size_t n = x.size();
  write_appended(path, "write_point_cloud_vtp", "PolyData",
                 fmt::format("NumberOfPoints=\"{}\" NumberOfVerts=\"{}\" NumberOfLines=\"0\" "
                             "NumberOfStrips=\"0\" NumberOfPolys=\"0\"",
                             n, n),
                 x, y, z, point_data, {"Verts", vertex_blocks(n), n, nullptr});
}

void write_pvd(const std::filesystem::path& path, const std::vector<PvdEntry>& entries) {
  write_file_atomically(path, [&](std::ostream& out) {
    out << "<?xml version=\"1.0\"?>\n"
           "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
           "  <Collection>\n";
    for (const auto& e : entries) {
      out << fmt::format("    <DataSet timestep=\"{:.17g}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
                         e.time, xml_escaped(e.file));
    }
    out << "  </Collection>\n</VTKFile>\n";
  });
}

}  // namespace crushdem::io
