// POST /api/v1/maps/{id}/query and GET /api/v1/maps/{id}/candidates/{n}.jpg: text -> ranked
// candidates over a ready map (engine/query), each with a thumbnail cropped from the scan frame
// that saw it best. Queries run on the engine pool; the thumbnails of the last 256 queries are
// kept as (frame, box) in memory, so a thumbnail URL stays valid while a person looks at it.
#include <algorithm>
#include <list>
#include <mutex>
#include <turbojpeg.h>
#include <utility>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/query/query.h"
#include "engine/scan/scan.h"
#include "engine/store/store.h"
#include "server/map_library.h"
#include "server/routes_common.h"
#include "server/routes_query.h"

namespace okrobot::server {

namespace {

/// Recent answers: query id -> candidates' best views (bounded, oldest dropped).
class RecentQueries {
 public:
  void put(const std::string& id, std::string map_id, std::vector<mapping::BestView> views) {
    std::lock_guard lock(mutex_);
    entries_.push_front({id, std::move(map_id), std::move(views)});
    if (entries_.size() > 256) entries_.pop_back();
  }
  std::optional<mapping::BestView> view(const std::string& id, const std::string& map_id, std::size_t n) {
    std::lock_guard lock(mutex_);
    for (const auto& e : entries_)
      if (e.id == id && e.map_id == map_id) return n < e.views.size() ? std::optional(e.views[n]) : std::nullopt;
    return std::nullopt;
  }

 private:
  struct Entry {
    std::string id, map_id;
    std::vector<mapping::BestView> views;
  };
  std::mutex mutex_;
  std::list<Entry> entries_;
};

nlohmann::json vec(const Eigen::Vector3f& v) { return {v.x(), v.y(), v.z()}; }

// The frame's RGB cropped around `box` (plus a margin), as JPEG.
std::vector<std::uint8_t> cropJpeg(const scan::Frame& f, const std::array<float, 4>& box) {
  const float w = box[2] - box[0], h = box[3] - box[1];
  const float margin = 0.25f * std::max(w, h) + 8;
  const int x0 = std::clamp(static_cast<int>(box[0] - margin), 0, f.rgb_width - 1);
  const int y0 = std::clamp(static_cast<int>(box[1] - margin), 0, f.rgb_height - 1);
  const int x1 = std::clamp(static_cast<int>(box[2] + margin), x0 + 1, f.rgb_width);
  const int y1 = std::clamp(static_cast<int>(box[3] + margin), y0 + 1, f.rgb_height);
  tjhandle handle = tjInitCompress();
  if (!handle) throw Error(Code::internal, "cannot start the JPEG encoder");
  unsigned char* out = nullptr;
  unsigned long size = 0;
  const unsigned char* start = f.rgb.data() + (static_cast<std::size_t>(y0) * f.rgb_width + x0) * 3;
  const int rc = tjCompress2(handle, start, x1 - x0, f.rgb_width * 3, y1 - y0, TJPF_RGB, &out, &size, TJSAMP_420, 85,
                             TJFLAG_FASTDCT);
  std::vector<std::uint8_t> bytes;
  if (rc == 0) bytes.assign(out, out + size);
  tjFree(out);
  tjDestroy(handle);
  if (rc != 0) throw Error(Code::internal, "JPEG encoding of a thumbnail failed");
  return bytes;
}

}  // namespace

nlohmann::json candidateJson(const query::Candidate& c, const std::string& url) {
  nlohmann::json j = {{"center", vec(c.center)},
                      {"min", vec(c.min)},
                      {"max", vec(c.max)},
                      {"score", c.score},
                      {"similarity", c.similarity},
                      {"rgb", {c.rgb[0], c.rgb[1], c.rgb[2]}},
                      {"voxels", c.voxels},
                      {"points", c.points},
                      {"best_view", {{"frame", c.best.frame}, {"score", c.best.score},
                                     {"box", {c.best.box[0], c.best.box[1], c.best.box[2], c.best.box[3]}}}},
                      {"thumbnail", c.best.frame >= 0 && !url.empty() ? nlohmann::json(url) : nlohmann::json(nullptr)}};
  if (c.color_match >= 0) j["color_match"] = c.color_match;
  if (c.anchor_distance >= 0) j["anchor_distance_m"] = c.anchor_distance;
  return j;
}

const perception::TextEncoder& mapTextEncoder(const Services& services, const mapping::MapResult& map,
                                              const std::string& map_id) {
  const auto server_info = services.perception.info();
  if (map.perception.model_id != server_info.model_id || map.perception.backend != server_info.backend)
    throw Error(Code::encoder_mismatch,
                "map " + map_id + " was built with " + map.perception.backend + " (" + map.perception.model_id +
                    "); this server encodes text with " + server_info.backend + " (" + server_info.model_id +
                    "): rebuild the map or start the server with perception.backend=" + map.perception.backend,
                "perception.backend");
  if (!services.perception.textEncoder())
    throw Error(Code::conflict, "the server's perception backend has no text encoder", "perception.backend");
  return *services.perception.textEncoder();
}

void addQueryRoutes(Services& services, const std::shared_ptr<MapLibrary>& library) {
  auto recent = std::make_shared<RecentQueries>();
  services.router.add(
      {.method = "POST", .pattern = "/api/v1/maps/{id}/query", .handler = [&services, library, recent](Request& request, Reply reply) {
         const nlohmann::json body = request.json();
         for (const auto& [key, value] : body.items())
           if (key != "text" && key != "k" && key != "min_similarity")
             throw Error(Code::invalid_argument, "unknown field " + quoteInput(key) + " (fields: text, k, min_similarity)", key);
         if (!body.contains("text") || !body["text"].is_string() || body["text"].get<std::string>().empty() ||
             body["text"].get<std::string>().size() > 500)
           throw Error(Code::invalid_argument, "text must be a non-empty string of at most 500 bytes", "text");
         query::QueryOptions options;
         if (body.contains("k")) {
           if (!body["k"].is_number_integer() || body["k"].get<long long>() < 1 || body["k"].get<long long>() > 50)
             throw Error(Code::invalid_argument, "k must be an integer within 1..50", "k");
           options.k = body["k"].get<int>();
         }
         if (body.contains("min_similarity")) {
           if (!body["min_similarity"].is_number() || body["min_similarity"].get<double>() <= 0 ||
               body["min_similarity"].get<double>() >= 1)
             throw Error(Code::invalid_argument, "min_similarity must be a number within (0, 1)", "min_similarity");
           options.min_similarity = body["min_similarity"].get<float>();
         }
         const std::string text = body["text"].get<std::string>();
         const std::string map_id = request.params.at("id");
         if (!services.store.map(map_id)) throw Error(Code::not_found, "no map " + quoteInput(map_id), "id");
         offload(services.pool, request, reply, [&services, library, recent, map_id, text, options] {
           const auto map = library->loaded(map_id);
           const query::QueryResult r = query::runQuery(map->voxels, mapTextEncoder(services, *map, map_id), text, options);
           const std::string qid = store::newId("q");
           std::vector<mapping::BestView> views;
           nlohmann::json cands = nlohmann::json::array();
           for (std::size_t n = 0; n < r.candidates.size(); ++n) {
             views.push_back(r.candidates[n].best);
             cands.push_back(candidateJson(r.candidates[n], "/api/v1/maps/" + map_id + "/candidates/" +
                                                                 std::to_string(n) + ".jpg?query=" + qid));
           }
           recent->put(qid, map_id, std::move(views));
           nlohmann::json out = {{"query_id", qid},
                                 {"map_id", map_id},
                                 {"text", text},
                                 {"status", query::statusName(r.status)},
                                 {"reason", r.reason},
                                 {"parsed", {{"object", r.parsed.object}, {"color", r.parsed.color},
                                             {"relation", query::relationName(r.parsed.relation)},
                                             {"anchor", r.parsed.anchor}, {"anchor_color", r.parsed.anchor_color}}},
                                 {"best_similarity", r.best_similarity},
                                 {"threshold", r.threshold},
                                 {"frame", "map"},
                                 {"candidates", cands}};
           if (r.anchor) out["anchor"] = candidateJson(*r.anchor, "");
           return Response::json(out);
         });
       }});

  services.router.add(
      {.method = "GET", .pattern = "/api/v1/maps/{id}/candidates/{n}.jpg", .handler = [&services, recent](Request& request, Reply reply) {
         const std::string map_id = request.params.at("id");
         const auto n = static_cast<std::size_t>(parseIntField(request.params.at("n"), "n", 0, 49));
         const std::string qid = request.queryOr("query", "");
         if (qid.empty()) throw Error(Code::invalid_argument, "query (the query_id of a POST .../query answer) is required", "query");
         const auto view = recent->view(qid, map_id, n);
         if (!view || view->frame < 0)
           throw Error(Code::not_found, "no candidate " + std::to_string(n) + " in query " + quoteInput(qid) + " (expired?)", "n");
         const auto map_row = services.store.map(map_id);
         if (!map_row) throw Error(Code::not_found, "no map " + quoteInput(map_id), "id");
         const auto scan_row = services.store.scan(map_row->scan_id);
         if (!scan_row) throw Error(Code::not_found, "the scan of map " + map_id + " was deleted", "id");
         offload(services.files, request, reply, [path = scan_row->path, data = services.config.data_dir, v = *view] {
           std::filesystem::path p(path);
           if (p.is_relative()) p = std::filesystem::path(data) / p;
           const auto scan = scan::openScan(p);
           scan::FrameParts parts;
           parts.depth = false;
           parts.confidence = false;
           const scan::Frame f = scan->frame(static_cast<std::size_t>(v.frame), parts);
           Response response;
           response.content_type = "image/jpeg";
           const auto jpeg = cropJpeg(f, v.box);
           response.body.assign(jpeg.begin(), jpeg.end());
           response.header("Cache-Control", "private, max-age=3600");
           return response;
         });
       }});
}

}  // namespace okrobot::server
