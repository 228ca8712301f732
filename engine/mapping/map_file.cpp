// map.okm: "OKROBMAP" magic, u32 version, u32 section count, then sections
// {char tag[4], u32 reserved (0), u64 length, u32 crc32 of the payload, u32 reserved (0), payload}.
// All integers little-endian. Sections, in this order: META (JSON text), VOXL (voxel records),
// EMBD (embeddings), GRID (observed cells), GINF (inflated cells). Layouts: README "Map files".
#include "engine/mapping/map_file.h"

#include <array>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/store/atomic_file.h"

namespace okrobot::mapping {

namespace {

using nlohmann::json;
constexpr char kMagic[8] = {'O', 'K', 'R', 'O', 'B', 'M', 'A', 'P'};
constexpr std::size_t kVoxelRecordBytes = 52;

std::uint32_t crc32(const std::uint8_t* data, std::size_t n) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xedb88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xffffffffu;
  for (std::size_t i = 0; i < n; ++i) c = table[(c ^ data[i]) & 0xff] ^ (c >> 8);
  return c ^ 0xffffffffu;
}

template <class T>
void put(std::string& out, T value) {
  static_assert(std::is_trivially_copyable_v<T>);
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));  // the project targets little-endian hosts (x86-64, arm64)
  out.append(bytes, sizeof(T));
}

template <class T>
T get(const std::uint8_t* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  return value;
}

json matrixJson(const Eigen::Matrix4d& m) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

json summary(const MapResult& m) {
  const auto [lo, hi] = m.voxels.bounds();
  std::size_t semantic = 0;
  for (const auto& v : m.voxels.voxels) semantic += v.embedding_row >= 0;
  const auto& g = m.grid;
  std::int64_t counts[3] = {0, 0, 0};
  for (auto c : g.cells) ++counts[static_cast<int>(c)];
  return json{
      {"perception", {{"backend", m.perception.backend}, {"model_id", m.perception.model_id},
                      {"embedding_dim", m.perception.embedding_dim}, {"semantic", m.perception.semantic}}},
      {"voxels", {{"count", m.voxels.voxels.size()}, {"semantic", semantic}, {"voxel_size", m.voxels.voxel_size},
                  {"embedding_dim", m.voxels.embedding_dim}, {"float16", m.voxels.float16},
                  {"memory_bytes", m.voxels.memoryBytes()}}},
      {"bounds", {{"min", {lo.x(), lo.y(), lo.z()}}, {"max", {hi.x(), hi.y(), hi.z()}}}},
      {"floor", {{"plane_scan", {m.floor.plane_scan[0], m.floor.plane_scan[1], m.floor.plane_scan[2], m.floor.plane_scan[3]}},
                 {"residual_m", m.floor.residual_m}, {"tilt_deg", m.floor.tilt_deg}, {"inliers", m.floor.inliers},
                 {"overridden", m.floor.overridden}, {"wall_yaw_deg", m.floor.wall_yaw_deg}}},
      {"pose_refinement", {{"enabled", m.pose_refinement.enabled}, {"keyframes", m.pose_refinement.keyframes},
                           {"accepted", m.pose_refinement.accepted},
                           {"max_correction_m", m.pose_refinement.max_correction_m},
                           {"max_correction_deg", m.pose_refinement.max_correction_deg},
                           {"time_s", m.pose_refinement.time_s}}},
      {"T_scan_map", matrixJson(m.T_scan_map.matrix())},
      {"grid", {{"resolution", g.resolution}, {"origin", {g.origin.x(), g.origin.y()}}, {"width", g.width},
                {"height", g.height}, {"inflation_radius", g.inflation_radius},
                {"free_cells", counts[0]}, {"obstacle_cells", counts[1]}, {"unexplored_cells", counts[2]},
                {"largest_free_region_cells", g.largest_free_region_cells},
                {"min_obstacle_points", m.min_obstacle_points}}},
      {"timing", {{"decode_s", m.timing.decode_s}, {"floor_s", m.timing.floor_s},
                  {"perception_s", m.timing.perception_s}, {"fusion_s", m.timing.fusion_s},
                  {"grid_s", m.timing.grid_s}, {"total_s", m.timing.total_s}}},
      {"frames", {{"total", m.frames_total}, {"used", m.frames_used}}},
      {"points_used", m.points_used},
      {"options", json::parse(toJson(m.options))},
  };
}

void addSection(std::string& out, const char tag[4], const std::string& payload) {
  out.append(tag, 4);
  put<std::uint32_t>(out, 0);
  put<std::uint64_t>(out, payload.size());
  put<std::uint32_t>(out, crc32(reinterpret_cast<const std::uint8_t*>(payload.data()), payload.size()));
  put<std::uint32_t>(out, 0);
  out += payload;
}

[[noreturn]] void corrupt(const std::string& section, const std::string& why) {
  throw Error(Code::corrupt_input, "map file: " + section + ": " + why, section);
}

Eigen::Matrix4d matrixFrom(const json& j) {
  Eigen::Matrix4d m;
  if (!j.is_array() || j.size() != 4) corrupt("META", "T_scan_map is not 4x4");
  for (int r = 0; r < 4; ++r) {
    if (!j[r].is_array() || j[r].size() != 4) corrupt("META", "T_scan_map is not 4x4");
    for (int c = 0; c < 4; ++c) m(r, c) = j[r][c].get<double>();
  }
  return m;
}

}  // namespace

std::string mapSummaryJson(const MapResult& map) { return dumpJson(summary(map)); }

void writeMapFile(const std::filesystem::path& dir, const MapResult& m) {
  std::string out(kMagic, 8);
  put<std::uint32_t>(out, kMapFileVersion);
  put<std::uint32_t>(out, 5);
  addSection(out, "META", dumpJson(summary(m)));
  std::string vox;
  vox.reserve(m.voxels.voxels.size() * kVoxelRecordBytes);
  for (const Voxel& v : m.voxels.voxels) {
    put(vox, v.position.x());
    put(vox, v.position.y());
    put(vox, v.position.z());
    vox.push_back(static_cast<char>(v.rgb[0]));
    vox.push_back(static_cast<char>(v.rgb[1]));
    vox.push_back(static_cast<char>(v.rgb[2]));
    vox.push_back(0);
    put(vox, v.points);
    put(vox, v.weight);
    put(vox, v.embedding_row);
    put(vox, v.best.frame);
    put(vox, v.best.score);
    for (float b : v.best.box) put(vox, b);
  }
  addSection(out, "VOXL", vox);
  const auto& vm = m.voxels;
  addSection(out, "EMBD",
             vm.float16 ? std::string(reinterpret_cast<const char*>(vm.embeddings_f16.data()), vm.embeddings_f16.size() * 2)
                        : std::string(reinterpret_cast<const char*>(vm.embeddings_f32.data()), vm.embeddings_f32.size() * 4));
  addSection(out, "GRID", std::string(reinterpret_cast<const char*>(m.grid.cells.data()), m.grid.cells.size()));
  addSection(out, "GINF", std::string(reinterpret_cast<const char*>(m.grid.inflated.data()), m.grid.inflated.size()));
  store::writeFileAtomically(dir / kMapFileName, out);
}

MapResult readMapFile(const std::filesystem::path& dir) {
  const auto path = dir / kMapFileName;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(Code::not_found, "map file " + path.string() + " does not exist", "map");
  std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (bytes.size() < 16 || std::memcmp(bytes.data(), kMagic, 8) != 0) corrupt("header", "not an okrobot map file (bad magic)");
  const auto version = get<std::uint32_t>(bytes.data() + 8);
  if (version != kMapFileVersion)
    corrupt("header", "version " + std::to_string(version) + " is not supported (this build reads version " +
                          std::to_string(kMapFileVersion) + ")");
  const auto count = get<std::uint32_t>(bytes.data() + 12);
  if (count != 5) corrupt("header", "expected 5 sections, found " + std::to_string(count));
  std::size_t pos = 16;
  std::vector<std::pair<std::string, std::span<const std::uint8_t>>> sections;
  const char* want[5] = {"META", "VOXL", "EMBD", "GRID", "GINF"};
  for (std::uint32_t s = 0; s < count; ++s) {
    if (bytes.size() - pos < 24) corrupt(want[s], "truncated section header");
    const std::string tag(reinterpret_cast<const char*>(bytes.data() + pos), 4);
    if (tag != want[s]) corrupt(want[s], "expected section " + std::string(want[s]) + ", found '" + quoteInput(tag) + "'");
    const auto length = get<std::uint64_t>(bytes.data() + pos + 8);
    const auto crc = get<std::uint32_t>(bytes.data() + pos + 16);
    pos += 24;
    if (length > bytes.size() - pos) corrupt(tag, "length " + std::to_string(length) + " runs past the end of the file");
    if (crc32(bytes.data() + pos, length) != crc) corrupt(tag, "checksum mismatch");
    sections.emplace_back(tag, std::span<const std::uint8_t>(bytes.data() + pos, length));
    pos += length;
  }
  if (pos != bytes.size()) corrupt("trailer", "unexpected bytes after the last section");

  MapResult m;
  json meta;
  try {
    const auto& text = sections[0].second;
    meta = json::parse(std::string(reinterpret_cast<const char*>(text.data()), text.size()));
    const auto& p = meta.at("perception");
    m.perception = {p.at("backend").get<std::string>(), p.at("model_id").get<std::string>(),
                    p.at("embedding_dim").get<int>(), p.at("semantic").get<bool>()};
    const auto& v = meta.at("voxels");
    m.voxels.voxel_size = v.at("voxel_size").get<double>();
    m.voxels.embedding_dim = v.at("embedding_dim").get<int>();
    m.voxels.float16 = v.at("float16").get<bool>();
    const auto& f = meta.at("floor");
    for (int i = 0; i < 4; ++i) m.floor.plane_scan[i] = f.at("plane_scan").at(i).get<double>();
    m.floor.residual_m = f.at("residual_m").get<double>();
    m.floor.tilt_deg = f.at("tilt_deg").get<double>();
    m.floor.inliers = f.at("inliers").get<std::int64_t>();
    m.floor.overridden = f.at("overridden").get<bool>();
    m.floor.wall_yaw_deg = f.at("wall_yaw_deg").get<double>();
    if (meta.contains("pose_refinement")) {
      const auto& r = meta.at("pose_refinement");
      m.pose_refinement = {r.at("enabled").get<bool>(),          r.at("keyframes").get<int>(),
                           r.at("accepted").get<int>(),          r.at("max_correction_m").get<double>(),
                           r.at("max_correction_deg").get<double>(), r.at("time_s").get<double>()};
    }
    m.T_scan_map.matrix() = matrixFrom(meta.at("T_scan_map"));
    const auto& g = meta.at("grid");
    m.grid.resolution = g.at("resolution").get<double>();
    m.grid.origin = Eigen::Vector2d(g.at("origin").at(0).get<double>(), g.at("origin").at(1).get<double>());
    m.grid.width = g.at("width").get<int>();
    m.grid.height = g.at("height").get<int>();
    m.grid.inflation_radius = g.at("inflation_radius").get<double>();
    m.grid.largest_free_region_cells = g.at("largest_free_region_cells").get<std::int64_t>();
    m.min_obstacle_points = g.at("min_obstacle_points").get<int>();
    const auto& t = meta.at("timing");
    m.timing = {t.at("decode_s").get<double>(), t.at("floor_s").get<double>(), t.at("perception_s").get<double>(),
                t.at("fusion_s").get<double>(),  t.at("grid_s").get<double>(),  t.at("total_s").get<double>()};
    m.frames_total = meta.at("frames").at("total").get<int>();
    m.frames_used = meta.at("frames").at("used").get<int>();
    m.points_used = meta.at("points_used").get<std::int64_t>();
    m.options = mapOptionsFromJson(meta.at("options").dump());
  } catch (const json::exception& e) {
    corrupt("META", std::string("bad metadata: ") + e.what());
  } catch (const Error& e) {
    corrupt("META", std::string("bad options: ") + e.what());
  }
  if (m.voxels.embedding_dim < 0 || m.voxels.embedding_dim > 8192) corrupt("META", "bad embedding_dim");
  if (m.grid.width < 0 || m.grid.height < 0 || static_cast<double>(m.grid.width) * m.grid.height > 16e6)
    corrupt("META", "bad grid size");

  const auto& vox = sections[1].second;
  if (vox.size() % kVoxelRecordBytes != 0) corrupt("VOXL", "size is not a multiple of the record size");
  const std::size_t nvox = vox.size() / kVoxelRecordBytes;
  const auto& emb = sections[2].second;
  const std::size_t elem = m.voxels.float16 ? 2 : 4;
  const std::size_t dim = static_cast<std::size_t>(m.voxels.embedding_dim);
  if (dim == 0 ? !emb.empty() : emb.size() % (dim * elem) != 0) corrupt("EMBD", "size does not match embedding_dim");
  const std::size_t rows = dim == 0 ? 0 : emb.size() / (dim * elem);
  m.voxels.voxels.resize(nvox);
  for (std::size_t i = 0; i < nvox; ++i) {
    const std::uint8_t* p = vox.data() + i * kVoxelRecordBytes;
    Voxel& v = m.voxels.voxels[i];
    v.position = Eigen::Vector3f(get<float>(p), get<float>(p + 4), get<float>(p + 8));
    v.rgb = {p[12], p[13], p[14]};
    v.points = get<std::uint32_t>(p + 16);
    v.weight = get<float>(p + 20);
    v.embedding_row = get<std::int32_t>(p + 24);
    v.best.frame = get<std::int32_t>(p + 28);
    v.best.score = get<float>(p + 32);
    for (int k = 0; k < 4; ++k) v.best.box[k] = get<float>(p + 36 + 4 * k);
    if (v.embedding_row < -1 || v.embedding_row >= static_cast<std::int64_t>(rows))
      corrupt("VOXL", "voxel " + std::to_string(i) + " refers to embedding row " + std::to_string(v.embedding_row) +
                          " of " + std::to_string(rows));
  }
  if (m.voxels.float16) {
    m.voxels.embeddings_f16.resize(emb.size() / 2);
    std::memcpy(m.voxels.embeddings_f16.data(), emb.data(), emb.size());
  } else {
    m.voxels.embeddings_f32.resize(emb.size() / 4);
    std::memcpy(m.voxels.embeddings_f32.data(), emb.data(), emb.size());
  }
  const std::size_t cells = static_cast<std::size_t>(m.grid.width) * m.grid.height;
  for (int s = 3; s <= 4; ++s) {
    const auto& data = sections[s].second;
    if (data.size() != cells) corrupt(sections[s].first, "expected " + std::to_string(cells) + " cells");
    for (std::uint8_t c : data)
      if (c > 2) corrupt(sections[s].first, "bad cell state " + std::to_string(c));
    auto& dst = s == 3 ? m.grid.cells : m.grid.inflated;
    dst.resize(cells);
    std::memcpy(dst.data(), data.data(), cells);
  }
  addCoarseRows(m.voxels);  // last: a corrupt file fails before this work
  return m;
}

}  // namespace okrobot::mapping
