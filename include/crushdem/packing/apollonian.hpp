#pragma once
// 3D Apollonian sphere packing inside the enclosing sphere of four unit spheres
// (the paper's Section 4.3, DESIGN.md section 5).
//
// A *void* is a set of four mutually tangent spheres (a 4-clique of the contact
// graph, the enclosing sphere included) of which exactly one of the two spheres
// tangent to all four exists; filling it adds the other one,
//     s = a + b + c + d - e      (see descartes.hpp).
// Schedules:
//  - iterations:  an iteration fills every void present at its start; voids are
//                 found from the geometric contact graph, so tangencies that close
//                 across branches (Soddy hexlets) open their voids as soon as they
//                 exist. This is the paper's procedure: 9 iterations give 473,039
//                 spheres.
//  - word_length: the stricter generation by reflection words: each Descartes
//                 configuration (5 mutually tangent spheres) is reflected once in
//                 each slot; generation g holds the configurations first reached
//                 by words of length g. Cross-branch tangencies are recorded but
//                 open no void of their own.
//  - min_radius:  every sphere with radius >= min_radius (voids are filled until
//                 none can hold such a sphere; a sphere inside a void is never
//                 larger than the one filling it, so pruning is exact).
// In every schedule the contact graph is maintained geometrically (tangency to a
// relative tolerance) and duplicate spheres are recognised and merged.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "crushdem/packing/descartes.hpp"

namespace crushdem::packing {

enum class ApollonianSchedule { iterations, word_length, min_radius };

struct ApollonianSettings {
  ApollonianSchedule schedule = ApollonianSchedule::iterations;
  int generations = 9;              // iterations or word length (schedules iterations, word_length)
  double min_radius = 0;            // [unit-sphere radii] schedule min_radius: keep r >= min_radius
  std::size_t max_spheres = 0;      // cap on particles; 0 = none. A generation that would pass it
                                    // is not started (generations are atomic).
  double tangency_tolerance = 1e-9;  // relative to the smaller radius of a pair
  int threads = 0;                   // OpenMP threads; 0 = library default
};

// The packing. Index 0 is the enclosing sphere (the container, not a particle);
// indices 1.. are the particles in order of creation.
struct ApollonianPacking {
  std::vector<DescartesSphere> descartes;
  std::vector<double> x, y, z, radius;   // [unit-sphere radii]
  std::vector<int> generation;           // 0 for the initial spheres
  std::vector<std::vector<std::uint32_t>> neighbours;  // sorted tangencies, enclosing sphere included
  // The packing holds every sphere of the infinite packing with a radius above
  // this (the largest filling of a void still open) [unit-sphere radii].
  double complete_above_radius = 0;
  std::string stopped_by;  // "iterations", "word_length", "min_radius" (no void left) or "max_spheres"

  [[nodiscard]] std::size_t particle_count() const { return radius.size() - 1; }
  [[nodiscard]] double enclosing_radius() const { return radius[0]; }
  // Particle-particle contacts as 0-based particle indices (sphere id - 1), i < j,
  // sorted; the enclosing sphere's contacts are excluded.
  [[nodiscard]] std::vector<std::pair<std::uint32_t, std::uint32_t>> particle_contacts() const;
  [[nodiscard]] std::size_t particle_contact_count() const;
  [[nodiscard]] std::size_t memory_bytes() const;
};

struct GenerationReport {
  int generation = 0;
  std::size_t voids = 0;                  // voids filled in this generation
  std::size_t new_spheres = 0;            // distinct spheres added
  std::size_t duplicate_candidates = 0;   // void fillings that were an already-made sphere
  std::size_t cross_branch_contacts = 0;  // tangencies beyond the 4 of the filled void
  std::size_t open_voids = 0;  // voids (word_length: configurations) left for the next generation
  double wall_s = 0;
  std::string stopped_by;  // set internally when a generation is refused (see packing.stopped_by)
};

// Generates the packing; calls `on_generation` after generation 0 (the initial
// configuration) and after each later generation.
using GenerationObserver = std::function<void(const ApollonianPacking&, const GenerationReport&)>;
ApollonianPacking generate_apollonian(const ApollonianSettings& settings,
                                      const GenerationObserver& on_generation = {});

// Rough particle count of a schedule, for refusing runs that would not fit in
// memory before they start (calibrated on this generator; see docs/apollonian.md).
double estimated_particle_count(const ApollonianSettings& settings);
// Bytes per particle of the generator (spheres, contacts, search tree, outputs).
double estimated_bytes_per_particle();

}  // namespace crushdem::packing
