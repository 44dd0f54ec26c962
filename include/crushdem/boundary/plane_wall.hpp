#pragma once
// Infinite planar walls (floors, box sides, later the triaxial platens). A wall
// is a plane through `point` with unit normal `normal` pointing into the
// domain; a sphere touches it when its centre is closer than its radius. Walls
// use the same contact law as particle pairs, with the wall as a body of
// infinite mass and radius.
#include <string>

#include "crushdem/core/vec3.hpp"

namespace crushdem::boundary {

struct PlaneWall {
  std::string name;  // for outputs ("floor", "x_lo", ...)
  Vec3 point;        // a point on the plane [m]
  Vec3 normal;       // unit normal into the domain [-]
  Vec3 velocity;     // translation velocity of the wall [m/s] (platens move; beds: zero)
};

}  // namespace crushdem::boundary
