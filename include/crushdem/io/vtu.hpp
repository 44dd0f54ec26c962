#pragma once
// VTK XML output of spheres as point clouds, in the "appended, raw" encoding
// (little endian, UInt64 headers), which ParaView and VTK read natively and
// which keeps a 500,000-sphere file near 40 MB:
//  - UnstructuredGrid (.vtu) snapshots, one VTK_VERTEX cell per sphere, and the
//    ParaView collection (.pvd) that makes a time series of them. In ParaView:
//    open the .pvd, apply Glyph (Sphere, scale by "radius", scale factor 2).
//  - PolyData (.vtp) point clouds, one vertex per sphere (the Apollonian
//    packing): Glyph (Sphere, scale by "diameter", factor 1).
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace crushdem::io {

struct VtuArray {
  std::string name;
  int components = 1;               // 1 (scalar) or 3 (vector), interleaved
  std::vector<double> float64;      // exactly one of the two is filled,
  std::vector<std::int64_t> int64;  // with components * points entries
};

// Writes `path` atomically.
void write_vertex_vtu(const std::filesystem::path& path, const std::vector<double>& x,
                      const std::vector<double>& y, const std::vector<double>& z,
                      const std::vector<VtuArray>& point_data);

// Writes `path` atomically (a PolyData file with one vertex per point).
void write_point_cloud_vtp(const std::filesystem::path& path, const std::vector<double>& x,
                           const std::vector<double>& y, const std::vector<double>& z,
                           const std::vector<VtuArray>& point_data);

struct PvdEntry {
  double time = 0;   // [s]
  std::string file;  // relative to the .pvd file
};

// Writes the collection atomically.
void write_pvd(const std::filesystem::path& path, const std::vector<PvdEntry>& entries);

}  // namespace crushdem::io
