// Shape files (format: docs/shapes.md). A TOML file with an array of
// [[sphere]] tables (x, y, z, r in any length unit) and, for a shape of a
// breakage cycle, `next`, `split_axis` and `box`. The template is normalised to
// d_e = 1 after loading, so only the proportions in the file matter.
#include <fmt/format.h>

#include <toml++/toml.h>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <numeric>
#include <sstream>

#include "crushdem/core/error.hpp"
#include "crushdem/geometry/shape_template.hpp"

namespace crushdem::geometry {

namespace {

std::string shown(const toml::node& n) {
  if (n.is_table()) {
    return "(a table)";
  }
  std::ostringstream out;
  n.visit([&](const auto& v) { out << v; });
  std::string s = out.str();
  if (s.size() > 80) {
    s = s.substr(0, 77) + "...";
  }
  return s;
}

std::string at(const std::string& file, const toml::node& n) {
  return fmt::format("{}:{}", file, n.source().begin.line);
}

void refuse_unknown_keys(const toml::table& table, const std::string& file,
                         const std::string& prefix, const std::vector<std::string>& allowed) {
  for (const auto& [key, node] : table) {
    const std::string k(key.str());
    if (std::find(allowed.begin(), allowed.end(), k) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) {
        list += (list.empty() ? "" : ", ") + a;
      }
      throw InputError(at(file, node), prefix + k, shown(node), "the keys " + list);
    }
  }
}

double number(const toml::table& table, const std::string& key, const std::string& file,
              const std::string& prefix, const std::string& source_if_missing, bool positive) {
  const toml::node* n = table.get(key);
  const std::string allowed = positive ? "a finite number > 0" : "a finite number";
  if (n == nullptr) {
    throw InputError(source_if_missing, prefix + key, "(missing)", allowed);
  }
  const std::optional<double> v = n->value<double>();
  if (!v || !std::isfinite(*v) || (positive && *v <= 0)) {
    throw InputError(at(file, *n), prefix + key, shown(*n), allowed);
  }
  return *v;
}

std::string sphere_text(const SubSphere& s) {
  return fmt::format("x = {}, y = {}, z = {}, r = {}", s.centre.x, s.centre.y, s.centre.z,
                     s.radius);
}

std::optional<CycleRule> read_cycle(const toml::table& root, const std::string& file) {
  const toml::node* next = root.get("next");
  const toml::node* axis = root.get("split_axis");
  const toml::node* box = root.get("box");
  if (next == nullptr && axis == nullptr && box == nullptr) {
    return std::nullopt;
  }
  const std::string together = "next, split_axis and box, given together (or none of them)";
  if (next == nullptr || axis == nullptr || box == nullptr) {
    const char* missing = next == nullptr ? "next" : (axis == nullptr ? "split_axis" : "box");
    throw InputError(file, missing, "(missing)", together);
  }
  CycleRule rule;
  const std::optional<std::string> name = next->value<std::string>();
  if (!name || name->empty()) {
    throw InputError(at(file, *next), "next", shown(*next),
                     "the name of a shape (a non-empty string)");
  }
  rule.next = *name;
  const std::optional<std::string> a = axis->value<std::string>();
  if (!a || (*a != "x" && *a != "y" && *a != "z")) {
    throw InputError(at(file, *axis), "split_axis", shown(*axis), "\"x\", \"y\" or \"z\"");
  }
  rule.split_axis = (*a)[0] - 'x';
  const toml::array* dims = box->as_array();
  std::array<double, 3> d = {};
  bool good = dims != nullptr && dims->size() == 3;
  for (std::size_t k = 0; good && k < 3; ++k) {
    const std::optional<double> v = dims->get(k)->value<double>();
    good = v && std::isfinite(*v) && *v > 0;
    d[k] = good ? *v : 0.0;
  }
  if (!good) {
    throw InputError(at(file, *box), "box", shown(*box), "three finite lengths > 0 [x, y, z]");
  }
  rule.box = {d[0], d[1], d[2]};
  return rule;
}

}  // namespace

ShapeTemplate load_shape_template(const std::filesystem::path& path) {
  const std::string file = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw InputError(file, "(file)", file, "a readable shape file (TOML, docs/shapes.md)");
  }
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  toml::table root;
  try {
    root = toml::parse(text, file);
  } catch (const toml::parse_error& e) {
    throw InputError(fmt::format("{}:{}:{}: not valid TOML: {}", file, e.source().begin.line,
                                 e.source().begin.column, e.description()));
  }
  refuse_unknown_keys(root, file, "",
                      {"name", "description", "sphere", "next", "split_axis", "box"});

  std::string name = path.stem().string();
  if (const toml::node* n = root.get("name")) {
    const std::optional<std::string> v = n->value<std::string>();
    if (!v || v->empty()) {
      throw InputError(at(file, *n), "name", shown(*n), "a non-empty string");
    }
    name = *v;
  }
  if (const toml::node* n = root.get("description"); n != nullptr && !n->is_string()) {
    throw InputError(at(file, *n), "description", shown(*n), "a string");
  }

  const std::string sphere_allowed = "one or more [[sphere]] tables, each with x, y, z, r";
  const toml::node* list_node = root.get("sphere");
  if (list_node == nullptr) {
    throw InputError(file, "sphere", "(none)", sphere_allowed);
  }
  const toml::array* list = list_node->as_array();
  if (list == nullptr || list->empty() || !list->is_array_of_tables()) {
    throw InputError(at(file, *list_node), "sphere", shown(*list_node), sphere_allowed);
  }
  std::vector<SubSphere> spheres;
  std::vector<std::string> where;  // file:line of each [[sphere]]
  for (std::size_t i = 0; i < list->size(); ++i) {
    const toml::table& t = *list->get(i)->as_table();
    const std::string prefix = fmt::format("sphere[{}].", i + 1);
    where.push_back(at(file, t));
    refuse_unknown_keys(t, file, prefix, {"x", "y", "z", "r"});
    SubSphere s;
    s.centre.x = number(t, "x", file, prefix, where.back(), false);
    s.centre.y = number(t, "y", file, prefix, where.back(), false);
    s.centre.z = number(t, "z", file, prefix, where.back(), false);
    s.radius = number(t, "r", file, prefix, where.back(), true);
    spheres.push_back(s);
  }

  // A sub-sphere wholly inside another adds nothing (and would make the
  // contact detection do work for nothing): refuse it.
  for (std::size_t i = 0; i < spheres.size(); ++i) {
    for (std::size_t j = 0; j < spheres.size(); ++j) {
      if (i == j) {
        continue;
      }
      const double d = norm(spheres[i].centre - spheres[j].centre);
      const bool inside = d + spheres[i].radius <= spheres[j].radius;
      const bool identical = d == 0 && spheres[i].radius == spheres[j].radius;
      if (inside && (!identical || j < i)) {
        throw InputError(
            where[i], fmt::format("sphere[{}]", i + 1), sphere_text(spheres[i]),
            fmt::format("no sub-sphere wholly inside another: it lies inside sphere[{}] ({}, {}) "
                        "and adds nothing to the shape",
                        j + 1, where[j], sphere_text(spheres[j])));
      }
    }
  }

  // The overlap graph must be connected (one rigid body, not several).
  std::vector<std::size_t> parent(spheres.size());
  std::iota(parent.begin(), parent.end(), std::size_t{0});
  auto root_of = [&](std::size_t i) {
    while (parent[i] != i) {
      i = parent[i] = parent[parent[i]];
    }
    return i;
  };
  for (std::size_t i = 0; i < spheres.size(); ++i) {
    for (std::size_t j = i + 1; j < spheres.size(); ++j) {
      if (norm(spheres[i].centre - spheres[j].centre) < spheres[i].radius + spheres[j].radius) {
        parent[root_of(j)] = root_of(i);
      }
    }
  }
  for (std::size_t i = 1; i < spheres.size(); ++i) {
    if (root_of(i) != root_of(0)) {
      throw InputError(
          where[i], fmt::format("sphere[{}]", i + 1), sphere_text(spheres[i]),
          "sub-spheres that form one connected body: this one is not connected to sphere[1] "
          "through overlapping sub-spheres (two overlap when their centres are closer than "
          "the sum of their radii)");
    }
  }

  std::optional<CycleRule> cycle = read_cycle(root, file);
  const ShapeTemplate raw(name, std::move(spheres), std::move(cycle));
  return raw.with_equivalent_diameter(1.0);
}

std::vector<ShapeTemplate> load_shape_cycle(const std::filesystem::path& path) {
  constexpr std::size_t kMaxCycle = 16;
  std::vector<ShapeTemplate> shapes;
  std::vector<std::filesystem::path> files;
  shapes.push_back(load_shape_template(path));
  files.push_back(path);
  while (true) {
    const ShapeTemplate& parent = shapes.back();
    const std::string source = files.back().string();
    if (!parent.cycle()) {
      throw InputError(source, "next", "(missing)",
                       "next, split_axis and box for a shape of a breakage cycle");
    }
    const CycleRule& rule = *parent.cycle();
    const ShapeTemplate* next = nullptr;
    std::optional<ShapeTemplate> loaded;
    if (rule.next == shapes.front().name()) {
      next = &shapes.front();
    } else {
      if (shapes.size() >= kMaxCycle) {
        throw InputError(source, "next", rule.next,
                         fmt::format("a cycle that returns to {} within {} shapes",
                                     shapes.front().name(), kMaxCycle));
      }
      const std::filesystem::path next_file = path.parent_path() / (rule.next + ".toml");
      if (!std::filesystem::exists(next_file)) {
        throw InputError(
            source, "next", rule.next,
            fmt::format("the name of a shape whose file {} exists", next_file.string()));
      }
      loaded = load_shape_template(next_file);
      if (loaded->name() != rule.next) {
        throw InputError(next_file.string(), "name", loaded->name(),
                         fmt::format("\"{}\" (the name {} gives as next)", rule.next, source));
      }
      next = &*loaded;
    }
    // Each fragment (next scaled to half the parent's volume) must be the half box.
    const CycleSplit split = cycle_split(parent, *next);
    if (!next->cycle()) {
      throw InputError((path.parent_path() / (rule.next + ".toml")).string(), "box", "(missing)",
                       "a box for a shape of a breakage cycle");
    }
    Vec3 half = rule.box;
    (rule.split_axis == 0 ? half.x : (rule.split_axis == 1 ? half.y : half.z)) *= 0.5;
    const Vec3 fragment_box = next->cycle()->box * split.scale;
    const double mismatch = norm(fragment_box - half) / norm(half);
    if (mismatch > 1e-3) {
      throw InputError(
          source, "box", fmt::format("[{}, {}, {}]", rule.box.x, rule.box.y, rule.box.z),
          fmt::format("a box whose half across split_axis is {}'s box [{:.6g}, {:.6g}, {:.6g}] "
                      "scaled to half the volume (within 0.1%; differs by {:.3g})",
                      rule.next, fragment_box.x, fragment_box.y, fragment_box.z, mismatch));
    }
    if (loaded) {
      shapes.push_back(std::move(*loaded));
      files.push_back(path.parent_path() / (rule.next + ".toml"));
    } else {
      return shapes;
    }
  }
}

}  // namespace crushdem::geometry
