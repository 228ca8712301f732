// MapOptions <-> JSON. One table of keys: each entry knows its field, its range and how to read it,
// so parsing, validation messages and serialization cannot disagree.
#include <cmath>
#include <functional>
#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/mapping/map_builder.h"

namespace okrobot::mapping {

namespace {

using nlohmann::json;

[[noreturn]] void bad(const std::string& key, const std::string& why) {
  throw Error(Code::invalid_argument, "options." + key + ": " + why, "options." + key);
}

double number(const json& v, const std::string& key, double lo, double hi) {
  if (!v.is_number()) bad(key, "expected a number");
  const double x = v.get<double>();
  if (!std::isfinite(x) || x < lo || x > hi)
    bad(key, "value " + dumpJson(v) + " is outside " + dumpJson(lo) + ".." + dumpJson(hi));
  return x;
}

int integer(const json& v, const std::string& key, int lo, int hi) {
  if (!v.is_number_integer()) bad(key, "expected an integer");
  const auto x = v.get<long long>();
  if (x < lo || x > hi) bad(key, "value " + std::to_string(x) + " is outside " + std::to_string(lo) + ".." + std::to_string(hi));
  return static_cast<int>(x);
}

const char* confidenceName(ConfidenceFilter c) {
  switch (c) {
    case ConfidenceFilter::high: return "high";
    case ConfidenceFilter::medium: return "medium";
    case ConfidenceFilter::low: return "low";
  }
  return "high";
}

struct Key {
  const char* name;
  std::function<void(MapOptions&, const json&, const std::string&)> read;
  std::function<json(const MapOptions&)> write;
};

template <class T>
Key numberKey(const char* name, T MapOptions::*field, double lo, double hi) {
  return {name,
          [=](MapOptions& o, const json& v, const std::string& k) {
            if constexpr (std::is_integral_v<T>) {
              o.*field = static_cast<T>(integer(v, k, static_cast<int>(lo), static_cast<int>(hi)));
            } else {
              o.*field = number(v, k, lo, hi);
            }
          },
          [=](const MapOptions& o) { return json(o.*field); }};
}

Key boolKey(const char* name, bool MapOptions::*field) {
  return {name,
          [=](MapOptions& o, const json& v, const std::string& k) {
            if (!v.is_boolean()) bad(k, "expected true or false");
            o.*field = v.get<bool>();
          },
          [=](const MapOptions& o) { return json(o.*field); }};
}

Key confidenceKey(const char* name, ConfidenceFilter MapOptions::*field) {
  return {name,
          [=](MapOptions& o, const json& v, const std::string& k) {
            if (!v.is_string()) bad(k, "expected one of high|medium|low");
            const auto s = v.get<std::string>();
            if (s == "high") o.*field = ConfidenceFilter::high;
            else if (s == "medium") o.*field = ConfidenceFilter::medium;
            else if (s == "low") o.*field = ConfidenceFilter::low;
            else bad(k, "value " + quoteInput(s) + " is not one of high|medium|low");
          },
          [=](const MapOptions& o) { return json(confidenceName(o.*field)); }};
}

const std::vector<Key>& keys() {
  static const std::vector<Key> table = {
      numberKey("stride", &MapOptions::stride, 1, 1000),
      numberKey("max_frames", &MapOptions::max_frames, 0, 1000000),
      numberKey("max_speed_mps", &MapOptions::max_speed_mps, 0.01, 100),
      numberKey("max_turn_dps", &MapOptions::max_turn_dps, 1, 10000),
      boolKey("refine_poses", &MapOptions::refine_poses),
      numberKey("refine_interval_s", &MapOptions::refine_interval_s, 0.05, 10),
      confidenceKey("confidence", &MapOptions::confidence),
      confidenceKey("grid_confidence", &MapOptions::grid_confidence),
      numberKey("min_depth", &MapOptions::min_depth, 0.01, 20),
      numberKey("max_depth", &MapOptions::max_depth, 0.1, 20),
      numberKey("edge_threshold", &MapOptions::edge_threshold, 0.001, 1),
      numberKey("voxel_size", &MapOptions::voxel_size, 0.01, 0.5),
      boolKey("float16", &MapOptions::float16),
      numberKey("cell_size", &MapOptions::cell_size, 0.02, 1),
      numberKey("obstacle_min_z", &MapOptions::obstacle_min_z, 0.0, 3),
      numberKey("obstacle_max_z", &MapOptions::obstacle_max_z, 0.05, 5),
      numberKey("inflation_radius", &MapOptions::inflation_radius, 0, 2),
      numberKey("min_obstacle_points", &MapOptions::min_obstacle_points, 0, 1000000),
      {"floor_plane",
       [](MapOptions& o, const json& v, const std::string& k) {
         if (v.is_null()) {
           o.floor_plane.reset();
           return;
         }
         if (!v.is_array() || v.size() != 4) bad(k, "expected [nx, ny, nz, d] (the plane n.p + d = 0, n up)");
         Eigen::Vector4d p;
         for (int i = 0; i < 4; ++i) p[i] = number(v[i], k + "[" + std::to_string(i) + "]", -1e6, 1e6);
         const double norm = p.head<3>().norm();
         if (norm < 1e-6) bad(k, "the normal (nx, ny, nz) must not be zero");
         o.floor_plane = p / norm;
       },
       [](const MapOptions& o) {
         if (!o.floor_plane) return json(nullptr);
         const auto& p = *o.floor_plane;
         return json::array({p[0], p[1], p[2], p[3]});
       }},
      boolKey("align_walls", &MapOptions::align_walls),
      {"labels",
       [](MapOptions& o, const json& v, const std::string& k) {
         if (!v.is_array()) bad(k, "expected a list of strings");
         if (v.size() > 2000) bad(k, "at most 2000 labels");
         o.labels.clear();
         for (const auto& item : v) {
           if (!item.is_string() || item.get<std::string>().empty() || item.get<std::string>().size() > 200)
             bad(k, "every label must be a non-empty string of at most 200 bytes");
           o.labels.push_back(item.get<std::string>());
         }
       },
       [](const MapOptions& o) { return json(o.labels); }},
      {"seed",
       [](MapOptions& o, const json& v, const std::string& k) {
         if (!v.is_number_unsigned()) bad(k, "expected a non-negative integer");
         o.seed = v.get<std::uint64_t>();
       },
       [](const MapOptions& o) { return json(o.seed); }},
  };
  return table;
}

}  // namespace

MapOptions mapOptionsFromJson(const std::string& json_text) {
  MapOptions options;
  if (json_text.empty()) return options;
  const json doc = parseJsonBounded(json_text, "options", JsonLimits{1u << 20, 8},
                                    static_cast<int>(Code::invalid_argument));
  if (doc.is_null()) return options;
  if (!doc.is_object()) throw Error(Code::invalid_argument, "options must be a JSON object", "options");
  for (const auto& [name, value] : doc.items()) {
    const Key* key = nullptr;
    for (const Key& k : keys())
      if (name == k.name) key = &k;
    if (!key) {
      std::string known;
      for (const Key& k : keys()) known += (known.empty() ? "" : ", ") + std::string(k.name);
      throw Error(Code::invalid_argument, "unknown option " + quoteInput(name) + " (known: " + known + ")",
                  "options." + std::string(validUtf8(name) && name.size() <= 64 ? name : "?"));
    }
    key->read(options, value, name);
  }
  if (options.max_depth <= options.min_depth)
    bad("max_depth", "must be greater than min_depth (" + dumpJson(options.min_depth) + ")");
  if (options.obstacle_max_z <= options.obstacle_min_z)
    bad("obstacle_max_z", "must be greater than obstacle_min_z (" + dumpJson(options.obstacle_min_z) + ")");
  return options;
}

std::string toJson(const MapOptions& options) {
  json out = json::object();
  for (const Key& k : keys()) out[k.name] = k.write(options);
  return dumpJson(out);
}

}  // namespace okrobot::mapping
