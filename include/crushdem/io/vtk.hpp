#pragma once
// VTK XML PolyData (.vtp) output for ParaView: one point per sphere with
// point-data arrays (radius, id, ...). Data are written in the "appended, raw"
// binary encoding (little-endian, UInt64 headers), which ParaView and VTK read
// natively and which keeps a 500,000-sphere file near 20 MB. Apply ParaView's
// Glyph filter (glyph type Sphere, scale by "diameter", factor 1) to see spheres.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace crushdem::io {

struct PointArray {
  std::string name;
  std::vector<double> float64;       // exactly one of the two is filled
  std::vector<std::int64_t> int64;
};

// Writes `path` atomically. x, y, z have one entry per point; every array must
// have as many entries.
void write_point_cloud_vtp(const std::filesystem::path& path, const std::vector<double>& x,
                           const std::vector<double>& y, const std::vector<double>& z,
                           const std::vector<PointArray>& arrays);

}  // namespace crushdem::io
