#pragma once
// The flexible membrane of a triaxial cell (DESIGN.md section 3 "Boundaries";
// the full derivation is in docs/membrane.md).
//
// Mesh. A closed-sided triangulated cylinder about the z axis: n_rings rings of
// n_around nodes, node (ring j, k) = index j * n_around + k, first placed at
// (R cos t_k, R sin t_k, z_j), t_k = 2 pi k / n_around, z_j evenly spaced from
// z_lo to z_hi. Quad (j, k) with corners a = (j, k), b = (j, k+1), c = (j+1, k+1),
// d = (j+1, k) is split along a-c into triangles 2 q = (a, b, c) and
// 2 q + 1 = (a, c, d), q = j * n_around + k; the winding a -> b -> c makes every
// normal point outwards (away from the axis) and every node has 6 triangles
// (3 on the end rings). Ring 0 lies on the bottom platen and ring
// n_rings - 1 on the top one: their z is the platen's, they move radially only.
//
// Volume. With o = (0, 0, z_lo), the divergence theorem over the closed surface
// (the triangles plus the two planar polygons that close the end rings):
//     V = sum_t (1/6) (a - o) . ((b - o) x (c - o)) + (1/3) (z_hi - z_lo) A_top,
// A_top the shoelace area of the top ring (the bottom cap adds 0: it lies in
// the plane through o). It is exact for any node positions with the end rings
// on the platens.
//
// Forces. The confining pressure p acts on facet t as -p S_t (S_t = A_t n_t the
// area vector), a third to each node: for an interior node this is exactly
// -p dV/dx (the pressure's virtual work). A particle's contact force F on facet
// t at barycentric weights w goes to the nodes as w_i F.
//
// Servo (the control law, its stability proof and parameters: docs/membrane.md).
// Node i moves along its servo direction d_i (the area-weighted normal; the
// horizontal radial direction on the end rings) with speed
//     v_i = clamp(alpha * N_i / (k_i dt), -v_max, v_max),
//     N_i = d_i . (pressure force + particle forces)   [N], > 0 pushes outward,
//     k_i = sum over the node's contacts of w_i k_c    [N/m],
// i.e. each step closes the fraction alpha of the node's force imbalance
// against the stiffness of its contacts (the PFC wall-servo rule per node). For
// a given set of contacts and 0 < alpha <= 1 the iteration is stable and
// monotone whatever the contact stiffnesses, provided k_c is not
// underestimated (k_i bounds the row sums of the nodes' stiffness matrix). A node that has never
// touched a particle (k_i = 0) moves inward at v_max until it meets one. A node
// that loses its contacts uses a remembered stiffness instead, halved each step
// without contact: it comes back to the particles in steps of the size that
// restores the target force, speeding up to v_max within some 10 steps, so a
// contact that opens does not make it plunge in by v_max dt (against a stiff
// contact that would be a force spike of hundreds of times the target).
//
// The interior rings follow the platens affinely in z (a uniform axial stretch
// of the membrane), so the mesh stays regular through large axial strains.
//
// Holding. A facet's contact is one-sided: a centre beyond its plane is pushed
// back in with overlap radius + distance. A sphere whose centre went through
// by more than its radius touches no facet; with hold_depth h > 0 the nearest
// facet whose plane it is beyond, if within radius + h, still pushes it back in
// the same way, provided the centre is outside the surface along its ray from
// the axis (surface_radius: a centre in a bulge, beyond a tilted neighbour's
// plane but inside the cell, gets no push). Only when no facet touches the
// sphere, so nothing changes for a sphere that does. It keeps fine fragments
// squeezed through the membrane by coarse grains in the cell
// (docs/membrane.md, "Holding fines").
//
// Leaks. A sphere has leaked when its centre is below/above the platens or
// farther from the axis than the membrane in its direction (the surface radius
// along the horizontal ray from the axis through the centre). A bin grid in
// (theta, z) makes this and the contact search O(1) per sphere; it is rebuilt
// only once a node has moved by more than a skin (a Verlet list for the nodes).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "crushdem/core/vec3.hpp"
#include "crushdem/geometry/triangle.hpp"

namespace crushdem::boundary {

struct MembraneSettings {
  double radius = 0;                         // [m] R of the undeformed cylinder, > 0
  double z_lo = 0;                           // [m] bottom platen (ring 0)
  double z_hi = 0;                           // [m] top platen (last ring), > z_lo
  int n_around = 32;                         // [-] nodes per ring, >= 8
  int n_rings = 17;                          // [-] rings, >= 2
  double confining_pressure = 0;             // [Pa] target cell pressure p, > 0
  double max_speed = 0;                      // [m/s] cap v_max on every node's speed, > 0
  double relaxation = 0.5;                   // [-] alpha: fraction of a node's force imbalance
                                             //     closed per step, in (0, 1]
  double hold_depth = 0;                     // [m] >= 0: how far beyond the surface, past its own
                                             //     radius, a sphere's centre is still pushed back
                                             //     in (see "Holding" above); 0: only while the
                                             //     sphere touches a facet
  std::string source = "membrane settings";  // [-] named by InputError (config file/section)
};

// Raises crushdem::InputError (naming settings.source, the key, the value and
// what is allowed) for the first invalid field.
void validate(const MembraneSettings& settings);

using TriangleNodes = std::array<std::uint32_t, 3>;  // node indices, outward winding

// The contact force one particle applies on one facet, as the engine computes it.
struct FacetLoad {
  std::uint32_t triangle = 0;          // [-] facet index
  std::array<double, 3> weights = {};  // [-] barycentric weights of the contact point
  Vec3 force;                          // [N] force ON the membrane (outward when pressed)
  double normal_stiffness = 0;         // [N/m] contact normal stiffness dF_n/d(overlap)
                                       //       (or an upper bound); 0 if unknown
};

// One sphere-membrane contact, after removing the duplicates that a sphere on a
// shared edge or vertex would otherwise get from every facet around it.
struct MembraneContact {
  std::uint32_t triangle = 0;  // [-] facet index
  geometry::TriangleFeature feature = geometry::TriangleFeature::face;
  std::array<double, 3> weights = {};  // [-] barycentric weights of `point`
  Vec3 point;                          // [m] closest point on the facet
  Vec3 normal;                         // [-] unit, from the membrane towards the
                                       //     sphere centre (the push on the sphere)
  double overlap = 0;                  // [m] > 0
  bool centre_outside = false;         // the centre is beyond the facet's plane: over the
                                       // face, normal = -n_facet; over an edge or a vertex,
                                       // from the centre towards the feature; overlap =
                                       // radius + distance, so the sphere is pushed back in,
                                       // never out
};

// Reusable buffers for Membrane::find_contacts (one per thread).
struct MembraneContactQuery {
  std::vector<MembraneContact> contacts;  // the result
  // Scratch: candidate facets, the facets' last-visit stamps, duplicate flags.
  std::vector<std::uint32_t> candidates;
  std::vector<std::uint32_t> visited;
  std::uint32_t stamp = 0;
  std::vector<std::uint8_t> keep;
};

enum class LeakKind : std::uint8_t {
  below_bottom_platen,
  above_top_platen,
  outside_membrane,
  unresolved,  // no facet found along the sphere's direction: the membrane folded
  not_finite,  // the centre has a NaN or infinite coordinate
};

struct Leak {
  std::size_t particle = 0;  // [-] index into the spans given to find_leaks
  LeakKind kind = LeakKind::outside_membrane;
  Vec3 centre;                 // [m]
  double radial_distance = 0;  // [m] of the centre from the axis
  double limit = 0;            // [m] outside_membrane: the surface's distance from the axis
                               //     in the centre's direction; platen kinds: the platen's z;
                               //     unresolved, not_finite: NaN
};

// "sphere 17 at (x, y, z) m is outside the membrane: ..." (for a RuntimeFault;
// the engine may prefix the particle's stable id).
[[nodiscard]] std::string leak_message(const Leak& leak);

struct MembraneState {
  std::vector<Vec3> nodes;               // [m]
  std::vector<Vec3> velocities;          // [m/s] of the last update (empty: zero)
  std::vector<double> stiffness_memory;  // [N/m] per node (empty: zero), see update()
  double z_lo = 0;                       // [m] bottom platen
  double z_hi = 0;                       // [m] top platen
  double confining_pressure = 0;         // [Pa]
};

struct ServoReport {
  double particle_stress = 0;  // [Pa] sum of particle normal forces / lateral area
  double relative_error = 0;   // [-] (particle_stress - p) / p
  double max_imbalance = 0;    // [-] max over nodes of |N_i| / (p A_i)
  double max_speed = 0;        // [m/s] fastest node this step
  std::size_t free_nodes = 0;  // [-] nodes with no contact this step
};

class Membrane {
 public:
  // Validates (InputError) and builds the undeformed mesh.
  explicit Membrane(const MembraneSettings& settings);

  // --- mesh ---------------------------------------------------------------
  [[nodiscard]] int n_around() const { return n_around_; }
  [[nodiscard]] int n_rings() const { return n_rings_; }
  [[nodiscard]] std::size_t node_index(int ring, int k) const;
  [[nodiscard]] int ring_of(std::size_t node) const;
  [[nodiscard]] bool is_end_node(std::size_t node) const;
  [[nodiscard]] std::span<const Vec3> nodes() const { return nodes_; }                 // [m]
  [[nodiscard]] std::span<const Vec3> node_velocities() const { return velocities_; }  // [m/s]
  [[nodiscard]] std::span<const TriangleNodes> triangles() const { return triangles_; }
  // Nodes joined to `node` by an edge, ascending.
  [[nodiscard]] std::span<const std::uint32_t> node_neighbours(std::size_t node) const;
  // Triangles that have `node` as a corner, ascending.
  [[nodiscard]] std::span<const std::uint32_t> node_triangles(std::size_t node) const;
  [[nodiscard]] double z_lo() const { return z_lo_; }                    // [m]
  [[nodiscard]] double z_hi() const { return z_hi_; }                    // [m]
  [[nodiscard]] double confining_pressure() const { return pressure_; }  // [Pa]
  [[nodiscard]] const MembraneSettings& settings() const { return settings_; }
  // How often the (theta, z) lookup was built: at construction, on set_state,
  // and after a node moved more than the skin (a fifth of the shorter side of
  // an undeformed facet) since the last build.
  [[nodiscard]] std::size_t lookup_rebuilds() const { return lookup_rebuilds_; }

  // --- geometry -----------------------------------------------------------
  [[nodiscard]] Vec3 facet_area_vector(std::size_t t) const;  // [m^2] A n, n outward
  [[nodiscard]] Vec3 facet_normal(std::size_t t) const;       // [-]
  [[nodiscard]] double lateral_area() const;                  // [m^2] sum of facet areas
  [[nodiscard]] double enclosed_volume() const;               // [m^3] V_T, membrane + platens
  // dV/dx_i [m^2]; end-ring nodes: the in-plane components only (z is the platen's).
  [[nodiscard]] std::vector<Vec3> volume_gradient() const;
  [[nodiscard]] double mean_radius() const;        // [m] mean distance of the nodes from the axis
  [[nodiscard]] double equivalent_radius() const;  // [m] sqrt(V / (pi H))
  [[nodiscard]] std::vector<double> nodal_areas() const;  // [m^2] a third of each facet
  [[nodiscard]] std::vector<Vec3> node_normals() const;   // [-] area-weighted, unit
  // The direction each node moves in: node_normals(), radial on the end rings.
  [[nodiscard]] std::vector<Vec3> servo_directions() const;
  // Distance from the axis of the surface along the horizontal ray at angle
  // theta [rad] and height z [m]; NaN where no facet is hit.
  [[nodiscard]] double surface_radius(double theta, double z) const;
  [[nodiscard]] double hold_depth() const { return settings_.hold_depth; }  // [m]

  // --- forces -------------------------------------------------------------
  // Confining pressure on the nodes [N]: -p S_t / 3 from each facet.
  [[nodiscard]] std::vector<Vec3> pressure_forces() const;
  // Particle forces on the nodes [N]: w_i F of each load.
  [[nodiscard]] std::vector<Vec3> particle_forces(std::span<const FacetLoad> loads) const;
  // The radial stress the particles apply on the membrane [Pa]:
  // sum over loads of F . n_facet, divided by the lateral area.
  [[nodiscard]] double particle_stress(std::span<const FacetLoad> loads) const;

  // --- contacts and leaks --------------------------------------------------
  // Facets that a sphere overlaps (duplicates on shared edges/vertices removed),
  // into query.contacts, in ascending facet order.
  void find_contacts(const Vec3& centre, double radius, MembraneContactQuery& query) const;
  // The two halves of find_contacts, for a Verlet list of facets per sphere:
  // candidate_facets appends to `out` every facet with a point nearer than
  // `radius` to the centre (with radius = the sphere's radius plus a margin,
  // a superset of the facets the sphere overlaps while neither moves more
  // than the margin), and with hold_depth h > 0 also every facet within
  // radius + h whose plane the centre is less than `margin` inside of (the
  // facets that may hold it; margin: the list's margin, radius minus the
  // sphere's radius; negative or above radius: radius, always safe);
  // contacts_among finds the contacts among the given facets only, with the
  // same results and order as find_contacts when they include every facet
  // the sphere overlaps.
  // With hold_out, the facets that may hold the sphere go there instead (also
  // those in `out`): a second list that the second contacts_among reads only
  // for a sphere that touches no facet, and that is empty for most spheres.
  void candidate_facets(const Vec3& centre, double radius, MembraneContactQuery& query,
                        std::vector<std::uint32_t>& out, double margin = -1,
                        std::vector<std::uint32_t>* hold_out = nullptr) const;
  void contacts_among(const Vec3& centre, double radius, std::span<const std::uint32_t> facets,
                      MembraneContactQuery& query) const;
  // The same with the facets that may hold the sphere listed apart.
  void contacts_among(const Vec3& centre, double radius, std::span<const std::uint32_t> facets,
                      std::span<const std::uint32_t> hold_facets,
                      MembraneContactQuery& query) const;
  // Velocity [m/s] of the membrane point at barycentric weights w on facet t.
  [[nodiscard]] Vec3 point_velocity(std::uint32_t t, const std::array<double, 3>& w) const;
  // Every sphere (centres given as SoA [m]) whose centre is outside the cell, ascending.
  [[nodiscard]] std::vector<Leak> find_leaks(std::span<const double> x, std::span<const double> y,
                                             std::span<const double> z) const;
  // The same, a sphere counted only when its centre is beyond the cell's
  // surface (membrane or platen) by more than its slack + hold_depth [m] (the
  // engine gives each sphere's radius: a centre that went through by less still
  // touches the membrane or the platen, or is held by the membrane, and the
  // one-sided contacts push it back in; a platen pushes at any depth).
  [[nodiscard]] std::vector<Leak> find_leaks(std::span<const double> x, std::span<const double> y,
                                             std::span<const double> z,
                                             std::span<const double> slack) const;

  // --- servo --------------------------------------------------------------
  // One step of the servo (see the top of this file): moves the nodes by
  // v_i dt along d_i from the loads of the current geometry, then puts the end
  // rings on the new platens z_lo, z_hi [m] and maps the interior rings
  // affinely. dt [s] > 0. Throws RuntimeFault if the platens cross or a node
  // becomes non-finite.
  ServoReport update(double dt, double z_lo, double z_hi, std::span<const FacetLoad> loads);
  // A new target pressure [Pa] (a new stress stage); InputError if <= 0.
  void set_confining_pressure(double pressure);
  // Velocity feed-forward beta in [0, 1) (docs/membrane.md, "Following a
  // moving sample"): each node's speed is beta x its speed along d_i of the last
  // step plus the proportional correction, so a node that must keep moving
  // (a sample dilating under shear) needs (1 - beta) of the force error a
  // purely proportional servo needs. 0 (the default): the proportional servo.
  // Not in MembraneState: the driver sets it per stage.
  void set_feed_forward(double beta);
  [[nodiscard]] double feed_forward() const { return feed_forward_; }
  // Everything update() carries from one step to the next, for checkpoints:
  // set_state(state()) continues bit for bit. set_state also serves to impose a
  // shape (tests): the end rings are put on the platens, empty velocities and
  // stiffness memories mean zero. InputError if a count is not
  // n_around * n_rings, z_hi <= z_lo or the pressure is not > 0.
  [[nodiscard]] MembraneState state() const;
  void set_state(const MembraneState& state);

 private:
  void build_mesh();
  void rebuild_lookup();
  void update_facet_bounds();
  [[nodiscard]] bool lookup_is_stale() const;
  [[nodiscard]] std::size_t bin_of(double theta, double z) const;
  [[nodiscard]] double ray_hit(std::size_t t, const Vec3& dir, double z) const;

  MembraneSettings settings_;
  int n_around_ = 0;
  int n_rings_ = 0;
  double z_lo_ = 0;                       // [m]
  double z_hi_ = 0;                       // [m]
  double pressure_ = 0;                   // [Pa]
  double feed_forward_ = 0;               // [-] beta of set_feed_forward
  std::vector<Vec3> nodes_;               // [m]
  std::vector<Vec3> velocities_;          // [m/s] of the last update
  std::vector<double> stiffness_memory_;  // [N/m] last contact stiffness, halved per
                                          //       step without contact
  std::vector<TriangleNodes> triangles_;
  std::vector<std::uint32_t> neighbour_offsets_;  // CSR over nodes
  std::vector<std::uint32_t> neighbours_;
  std::vector<std::uint32_t> node_triangle_offsets_;  // CSR over nodes
  std::vector<std::uint32_t> node_triangles_;
  // Lookup grid: n_around bins in theta times (n_rings - 1) bins in z; each bin
  // lists the facets whose (theta, z) bounding box touches it.
  int theta_bins_ = 0;
  int z_bins_ = 0;
  std::vector<std::uint32_t> bin_offsets_;
  std::vector<std::uint32_t> bin_triangles_;
  std::vector<double> bin_min_radius_;  // [m] lower bound on the axis distance of its facets
  void collect_candidates(const Vec3& centre, double radius, MembraneContactQuery& query) const;
  // contacts_among's halves: the contact of a sphere with facet t at its closest
  // point q (one-sided), and the removal of the duplicates on shared features.
  [[nodiscard]] MembraneContact facet_contact(std::uint32_t t,
                                              const geometry::TriangleClosestPoint& q,
                                              const Vec3& centre, double radius) const;
  void remove_duplicate_contacts(MembraneContactQuery& query) const;
  // The one contact by which the membrane holds a sphere that touches no facet
  // (see Holding above), from the facets that may hold it, if any.
  void hold_contact(const Vec3& centre, double radius, std::span<const std::uint32_t> facets,
                    MembraneContactQuery& query) const;
  double inner_radius_bound_ = 0;       // [m] min of bin_min_radius_: nearer spheres are inside
  std::vector<double> row_min_radius_;  // [m] the same per row of bins (z band)
  double lookup_z_lo_ = 0;              // [m] bottom of the bin grid (z_lo at the rebuild)
  double lookup_dz_ = 0;                // [m] bin height
  double lookup_skin_ = 0;              // [m] node displacement that forces a rebuild
  std::vector<Vec3> lookup_reference_;  // [m] node positions at the rebuild
  std::size_t lookup_rebuilds_ = 0;     // [-] count, for tests and profiles
  std::vector<Vec3> facet_centre_;      // [m] centroid of each facet (after every node change)
  std::vector<double> facet_radius_;    // [m] its largest corner distance
  // Each facet's least distance from the cell axis (its xy projection's distance
  // from the origin): a sphere whose farthest point from the axis is nearer cannot
  // touch it (contacts_among's first test).
  std::vector<double> facet_axis_distance_;  // [m]
  // update()'s per-step sums, kept so that a step allocates nothing.
  struct UpdateScratch {
    std::vector<Vec3> area_vector_sum;  // [m^2] a third of each touching facet's area vector
    std::vector<double> nodal_area;     // [m^2]
    std::vector<Vec3> particle;         // [N] particle loads per node
    std::vector<double> stiffness;      // [N/m] their contact stiffnesses per node
    std::vector<Vec3> facet_unit;       // [-] each facet's outward unit normal
  } scratch_;
};

}  // namespace crushdem::boundary
