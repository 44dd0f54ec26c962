#pragma once
// VTK XML output of spheres as point clouds, in the "appended, raw" encoding
// (little endian, UInt64 headers), which ParaView and VTK read natively and
// which keeps a 500,000-sphere file near 40 MB:
//  - UnstructuredGrid (.vtu) snapshots, one VTK_VERTEX cell per sphere, and the
//    ParaView collection (.pvd) that makes a time series of them. In ParaView:
//    open the .pvd, apply Glyph (Sphere, scale by "radius", scale factor 2).
//  - PolyData (.vtp) point clouds, one vertex per sphere (the Apollonian
//    packing): Glyph (Sphere, scale by "diameter", factor 1).
//  - UnstructuredGrid (.vtu) triangle meshes, one VTK_TRIANGLE cell per
//    triangle (the triaxial cell's membrane): open it as it is (Surface, or
//    Surface With Edges for the mesh).
// Layout of every file (what tools/triaxial_report.py parses): the XML header
// names each DataArray with format="appended" and an offset; after the
// AppendedData tag's "_" come the blocks in the order of the tags (point data,
// cell data, Points, then the topology arrays), each a UInt64 byte count
// followed by that many bytes of little-endian values; an offset counts bytes
// from just after the "_".
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace crushdem::io {

struct VtuArray {
  std::string name;
  int components = 1;               // >= 1 (1 scalar, 3 vector, 4 quaternion), interleaved
  std::vector<double> float64;      // exactly one of the two is filled, with components *
  std::vector<std::int64_t> int64;  // points (point data) or cells (cell data) entries
};

// Writes `path` atomically.
void write_vertex_vtu(const std::filesystem::path& path, const std::vector<double>& x,
                      const std::vector<double>& y, const std::vector<double>& z,
                      const std::vector<VtuArray>& point_data);

// Writes `path` atomically (a PolyData file with one vertex per point).
void write_point_cloud_vtp(const std::filesystem::path& path, const std::vector<double>& x,
                           const std::vector<double>& y, const std::vector<double>& z,
                           const std::vector<VtuArray>& point_data);

using VtuTriangle = std::array<std::uint32_t, 3>;  // point indices, VTK winding

// Writes `path` atomically: an UnstructuredGrid of one VTK_TRIANGLE (type 5)
// cell per triangle, with per-point and per-triangle arrays. Throws
// std::invalid_argument if the coordinate arrays differ in length, an array
// has the wrong number of values, or a triangle names a point >= x.size().
void write_triangle_vtu(const std::filesystem::path& path, const std::vector<double>& x,
                        const std::vector<double>& y, const std::vector<double>& z,
                        const std::vector<VtuTriangle>& triangles,
                        const std::vector<VtuArray>& point_data,
                        const std::vector<VtuArray>& cell_data);

struct PvdEntry {
  double time = 0;   // [s]
  std::string file;  // relative to the .pvd file
};

// Writes the collection atomically.
void write_pvd(const std::filesystem::path& path, const std::vector<PvdEntry>& entries);

}  // namespace crushdem::io
