// Maps: POST a build of a ready scan (202 at once, progress on the hub), list/get/delete/cancel,
// and the map's read routes (occupancy PNG, grid JSON, points binary). The lifecycle lives in
// map_library.cpp; map files and images are read and rendered off the I/O threads.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <bit>
#include <cstring>
#include <set>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/mapping/occupancy_image.h"
#include "server/http/problem.h"
#include "server/map_library.h"
#include "server/routes_plan.h"
#include "server/routes_query.h"
#include "server/routes_common.h"
#include "server/server.h"

namespace okrobot::server {

namespace {

/// Layers `?overlay=` accepts, comma-separated; plus `plan:<plan_id>` (a stored plan preview).
const std::vector<std::string>& overlayNames() {
  static const std::vector<std::string> names = {"inflated", "voxels", "plan:<plan_id>"};
  return names;
}

std::string joined(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

/// The parsed `?overlay=`: the named layers and the plan ids, in the order given.
struct OverlayRequest {
  std::set<std::string> names;
  std::vector<std::string> plan_ids;
};

OverlayRequest parseOverlays(const std::string& text) {
  OverlayRequest out;
  std::size_t start = 0;
  while (start <= text.size() && !text.empty()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    const std::string name = text.substr(start, comma - start);
    if (name.rfind("plan:", 0) == 0 && name.size() > 5 && name.size() <= 5 + 64) {
      out.plan_ids.push_back(name.substr(5));
    } else if (name == "inflated" || name == "voxels") {
      out.names.insert(name);
    } else {
      throw Error(Code::invalid_argument,
                  "unknown overlay " + quoteInput(name) + "; valid overlays: " + joined(overlayNames()), "overlay");
    }
    start = comma + 1;
  }
  if (out.plan_ids.size() > 8) throw Error(Code::invalid_argument, "at most 8 plan overlays at once", "overlay");
  return out;
}

/// Voxel colours seen from above (the highest voxel of each pixel wins).
mapping::OccupancyOverlay voxelOverlay(std::shared_ptr<const mapping::MapResult> map) {
  return [map](mapping::RgbImage& image, const mapping::ImageFrame& frame) {
    std::vector<std::size_t> order(map->voxels.voxels.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return map->voxels.voxels[a].position.z() < map->voxels.voxels[b].position.z();
    });
    const int side = std::max(1, static_cast<int>(map->voxels.voxel_size * frame.pixels_per_metre));
    for (const std::size_t i : order) {
      const auto& v = map->voxels.voxels[i];
      const Eigen::Vector2d px = frame.toPixel({v.position.x(), v.position.y()});
      const int x0 = static_cast<int>(std::floor(px.x() - side / 2.0));
      const int y0 = static_cast<int>(std::floor(px.y() - side / 2.0));
      for (int y = y0; y < y0 + side; ++y)
        for (int x = x0; x < x0 + side; ++x) image.blend(x, y, v.rgb, 0.85);
    }
  };
}

std::string base64(const std::vector<mapping::CellState>& cells) {
  static constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((cells.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < cells.size(); i += 3) {
    const std::size_t left = cells.size() - i;
    const std::uint32_t b0 = static_cast<std::uint8_t>(cells[i]);
    const std::uint32_t b1 = left > 1 ? static_cast<std::uint8_t>(cells[i + 1]) : 0;
    const std::uint32_t b2 = left > 2 ? static_cast<std::uint8_t>(cells[i + 2]) : 0;
    const std::uint32_t triple = (b0 << 16) | (b1 << 8) | b2;
    out.push_back(kAlphabet[(triple >> 18) & 63]);
    out.push_back(kAlphabet[(triple >> 12) & 63]);
    out.push_back(left > 1 ? kAlphabet[(triple >> 6) & 63] : '=');
    out.push_back(left > 2 ? kAlphabet[triple & 63] : '=');
  }
  return out;
}

void putU32(std::string& out, std::size_t at, std::uint32_t value) {
  for (int k = 0; k < 4; ++k) out[at + k] = static_cast<char>((value >> (8 * k)) & 0xFF);
}

/// The points layout documented in api/openapi.yaml (MapPoints): a 32-byte little-endian header,
/// then N x (x, y, z) float32, then N x (r, g, b) uint8.
std::string pointsBody(const mapping::MapResult& map, std::uint64_t max_points) {
  const auto& voxels = map.voxels.voxels;
  const std::size_t total = voxels.size();
  const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(total, max_points));
  constexpr std::size_t kHeader = 32;
  std::string out(kHeader + n * 15, '\0');
  std::memcpy(out.data(), "OKPT", 4);
  putU32(out, 4, 1);
  putU32(out, 8, static_cast<std::uint32_t>(n));
  putU32(out, 12, static_cast<std::uint32_t>(total));
  putU32(out, 16, std::bit_cast<std::uint32_t>(static_cast<float>(map.voxels.voxel_size)));
  putU32(out, 20, static_cast<std::uint32_t>(kHeader));
  putU32(out, 24, static_cast<std::uint32_t>(kHeader + n * 12));
  putU32(out, 28, 0);
  for (std::size_t k = 0; k < n; ++k) {
    // Evenly spread over the sorted voxels (deterministic; keeps the whole extent).
    const auto& v = voxels[n == total ? k : static_cast<std::size_t>((static_cast<unsigned __int128>(k) * total) / n)];
    for (int c = 0; c < 3; ++c) putU32(out, kHeader + k * 12 + c * 4, std::bit_cast<std::uint32_t>(v.position[c]));
    std::memcpy(&out[kHeader + n * 12 + k * 3], v.rgb.data(), 3);
  }
  return out;
}

nlohmann::json gridJson(const mapping::ObstacleGrid& grid) {
  return {{"frame", "map"},
          {"resolution", grid.resolution},
          {"origin", {grid.origin.x(), grid.origin.y()}},
          {"width", grid.width},
          {"height", grid.height},
          {"encoding", "base64"},
          {"states", {{"free", 0}, {"obstacle", 1}, {"unexplored", 2}}},
          {"layout", "row-major, index j * width + i, row j = y (north), cell (i, j) spans origin + resolution * [i, i+1) x [j, j+1)"},
          {"cells", base64(grid.cells)},
          {"inflated", base64(grid.inflated)},
          {"inflation_radius", grid.inflation_radius},
          {"largest_free_region_cells", grid.largest_free_region_cells}};
}

store::MapRow mapRow(Services& services, const std::string& id) {
  auto row = services.store.map(id);
  if (!row) throw Error(Code::not_found, "no map " + quoteInput(id), "id");
  return *row;
}

}  // namespace

void addMapRoutes(Services& services) {
  // The Server's library (the job runner loads maps from it too).
  auto library = services.maps ? services.maps : std::make_shared<MapLibrary>(services, services.perception);
  auto& router = services.router;
  const auto backend = services.perception.info();

  router.add({.method = "POST", .pattern = "/api/v1/maps", .handler = [library, backend](Request& request, Reply reply) {
                const nlohmann::json body = request.json();
                for (const auto& [key, value] : body.items())
                  if (key != "scan_id" && key != "options")
                    throw Error(Code::invalid_argument, "unknown field " + quoteInput(key) + " (fields: scan_id, options)", key);
                if (!body.contains("scan_id") || !body["scan_id"].is_string())
                  throw Error(Code::invalid_argument, "scan_id must be a string naming a ready scan", "scan_id");
                nlohmann::json options_json = body.value("options", nlohmann::json::object());
                if (!options_json.is_object()) throw Error(Code::invalid_argument, "options must be an object", "options");
                // Throws invalid_argument naming "options.<key>" for unknown keys and bad values.
                const mapping::MapOptions options = mapping::mapOptionsFromJson(dumpJson(options_json));
                store::MapRow row;
                try {
                  row = library->create(body["scan_id"].get<std::string>(), options);
                } catch (const Error& e) {
                  if (e.code() != Code::overloaded) throw;
                  Response busy = problemResponse(e, request.path, request.request_id);
                  busy.header("Retry-After", "1");
                  reply(std::move(busy));
                  return;
                }
                Response response = Response::json(mapJson(row, library->progress(row.id), backend), 202);
                response.header("Location", "/api/v1/maps/" + row.id);
                reply(std::move(response));
              },
              .max_body_bytes = 256 * 1024});

  router.add({.method = "GET", .pattern = "/api/v1/maps", .handler = [&services, library, backend](Request& request, Reply reply) {
                const std::string state = request.queryOr("state", "");
                if (!state.empty() && !parseMapState(state))
                  throw Error(Code::invalid_argument,
                              "state must be one of building, ready, failed, canceled, invalid; got " + quoteInput(state),
                              "state");
                nlohmann::json maps = nlohmann::json::array();
                for (const auto& row : services.store.maps())
                  if (state.empty() || row.state == state) maps.push_back(mapJson(row, library->progress(row.id), backend));
                reply(Response::json({{"maps", maps}}));
              }});

  router.add({.method = "GET", .pattern = "/api/v1/maps/{id}", .handler = [&services, library, backend](Request& request, Reply reply) {
                const auto row = mapRow(services, request.params.at("id"));
                reply(Response::json(mapJson(row, library->progress(row.id), backend)));
              }});

  router.add({.method = "DELETE", .pattern = "/api/v1/maps/{id}", .handler = [&services, library](Request& request, Reply reply) {
                // Removing the folder is file I/O: off the I/O thread.
                offload(services.files, request, reply, [library, id = request.params.at("id")] {
                  if (!library->remove(id)) throw Error(Code::not_found, "no map " + quoteInput(id), "id");
                  return Response::empty(204);
                });
              }});

  router.add({.method = "POST", .pattern = "/api/v1/maps/{id}/cancel", .handler = [library, backend](Request& request, Reply reply) {
                const auto row = library->cancel(request.params.at("id"));
                reply(Response::json(mapJson(row, std::nullopt, backend)));
              }});

  auto previews = std::make_shared<PlanPreviews>(static_cast<std::size_t>(services.config.planning.previews_kept));
  router.add({.method = "GET", .pattern = "/api/v1/maps/{id}/occupancy.png", .handler = [&services, library, previews](Request& request, Reply reply) {
                mapping::OccupancyImageOptions options;
                options.pixels_per_cell = static_cast<int>(parseIntField(request.queryOr("scale", "4"), "scale", 1, 32));
                const auto overlays = parseOverlays(request.queryOr("overlay", ""));
                options.inflated = overlays.names.count("inflated") > 0;
                const std::string id = request.params.at("id");
                std::vector<std::shared_ptr<const StoredPlan>> plans;
                for (const auto& plan_id : overlays.plan_ids) {
                  auto plan = previews->find(plan_id, id);
                  if (!plan)
                    throw Error(Code::not_found,
                                "no plan " + quoteInput(plan_id) + " of map " + quoteInput(id) +
                                    " (plans are kept in memory, the last " + std::to_string(previews->capacity()) + ")",
                                "overlay");
                  plans.push_back(std::move(plan));
                }
                offload(services.pool, request, reply, [library, options, overlays, plans, id] {
                  auto map = library->loaded(id);
                  std::vector<mapping::OccupancyOverlay> layers;
                  if (overlays.names.count("voxels")) layers.push_back(voxelOverlay(map));
                  for (const auto& plan : plans) layers.push_back(planOverlay(plan));
                  mapping::RgbImage image;
                  try {
                    image = mapping::renderOccupancy(map->grid, options, layers);
                  } catch (const Error& e) {
                    if (e.field() != "pixels_per_cell") throw;
                    throw Error(e.code(), e.what(), "scale");
                  }
                  const auto png = mapping::encodePng(image);
                  Response response;
                  response.content_type = "image/png";
                  response.body.assign(png.begin(), png.end());
                  response.header("Cache-Control", "private, max-age=3600");
                  return response;
                });
              }});

  router.add({.method = "GET", .pattern = "/api/v1/maps/{id}/grid", .handler = [&services, library](Request& request, Reply reply) {
                offload(services.files, request, reply, [library, id = request.params.at("id")] {
                  auto map = library->loaded(id);
                  nlohmann::json out = gridJson(map->grid);
                  out["map_id"] = id;
                  return Response::json(out);
                });
              }});

  router.add({.method = "GET", .pattern = "/api/v1/maps/{id}/points", .handler = [&services, library](Request& request, Reply reply) {
                const auto max_points = static_cast<std::uint64_t>(
                    parseIntField(request.queryOr("max_points", "200000"), "max_points", 1, 20'000'000));
                offload(services.files, request, reply, [library, max_points, id = request.params.at("id")] {
                  auto map = library->loaded(id);
                  Response response;
                  response.content_type = "application/octet-stream";
                  response.body = pointsBody(*map, max_points);
                  response.header("Cache-Control", "private, max-age=3600");
                  return response;
                });
              }});

  services.metrics.addGauge("okrobot_maps_loaded_bytes", "Bytes of ready maps kept in memory.", [library] {
    return std::vector<std::pair<std::string, double>>{{"", double(library->loadedBytes())}};
  });
  services.metrics.addGauge("okrobot_map_builds", "Map builds queued or running.", [library] {
    return std::vector<std::pair<std::string, double>>{{"", double(library->runningBuilds())}};
  });

  addQueryRoutes(services, library);
  addPlanRoutes(services, library, previews);

  // Builds stop before the engine pool is shut down (their rows say why).
  services.on_shutdown([library] { library->shutdown(); });
  // Maps left `building` by a process that died, and ready maps whose file is gone.
  library->recoverAtStart();
}

}  // namespace okrobot::server
