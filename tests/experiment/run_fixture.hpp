#pragma once
// Small inputs for the run-driver tests: a bed of spheres on a jittered
// lattice (no overlaps, random initial velocities so that contacts with
// friction and walls form within a few thousand steps) and its config.
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

namespace crushdem::test {

// n spheres of radius ~1 mm on a 6 x 6 lattice of spacing 2.8 mm, layers
// upwards from z = 0; box [0, 16.8 mm]^2.
inline void write_bed_csv(const std::filesystem::path& path, int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.15e-3, 0.15e-3);
  std::uniform_real_distribution<double> spread(-0.1, 0.1);
  std::uniform_real_distribution<double> speed(-0.5, 0.5);
  std::ofstream out(path);
  out << "x,y,z,r,vx,vy,vz\n";
  out.precision(17);
  const double a = 2.8e-3;
  for (int k = 0; k < n; ++k) {
    const int layer = k / 36;
    const int ix = k % 6;
    const int iy = (k % 36) / 6;
    out << (ix + 0.5) * a + jitter(rng) << ',' << (iy + 0.5) * a + jitter(rng) << ','
        << (layer + 0.5) * a + jitter(rng) << ',' << 1e-3 * (1 + spread(rng)) << ',' << speed(rng)
        << ',' << speed(rng) << ',' << speed(rng) - 1.0 << '\n';
  }
}

// A config for the bed: linear law with friction, 5 fixed walls and a lid
// moving down, fixed timestep 1e-6 s, `steps` steps, checkpoints every 5000.
inline std::string bed_config(int threads, int steps, const std::string& csv = "bed.csv") {
  return "[simulation]\n"
         "steps = " +
         std::to_string(steps) +
         "\n"
         "timestep = 1e-6\n"
         "gravity = [0, 0, -9.81]\n"
         "local_damping = 0.05\n"
         "threads = " +
         std::to_string(threads) +
         "\n"
         "seed = 7\n"
         "[particles]\n"
         "file = \"" +
         csv +
         "\"\n"
         "density = 2650\n"
         "[contact]\n"
         "law = \"linear\"\n"
         "effective_modulus = 5e7\n"
         "stiffness_ratio = 1.5\n"
         "restitution = 0.6\n"
         "friction = 0.5\n"
         "[[walls]]\nname = \"floor\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n"
         "[[walls]]\nname = \"x_lo\"\npoint = [0, 0, 0]\nnormal = [1, 0, 0]\n"
         "[[walls]]\nname = \"x_hi\"\npoint = [0.0168, 0, 0]\nnormal = [-1, 0, 0]\n"
         "[[walls]]\nname = \"y_lo\"\npoint = [0, 0, 0]\nnormal = [0, 1, 0]\n"
         "[[walls]]\nname = \"y_hi\"\npoint = [0, 0.0168, 0]\nnormal = [0, -1, 0]\n"
         "[[walls]]\nname = \"lid\"\npoint = [0, 0, 0.026]\nnormal = [0, 0, -1]\n"
         "velocity = [0, 0, -0.25]\n"
         "[output]\n"
         "state_interval = 1e-4\n"
         "snapshot_interval = 2.5e-3\n"
         "checkpoint_interval = 5e-3\n"
         "progress_interval = 0\n"
         "keep_checkpoints = 0\n";
}

inline void write_text(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

inline std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace crushdem::test
