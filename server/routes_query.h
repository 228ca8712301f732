#pragma once
/// Query routes over ready maps: POST /api/v1/maps/{id}/query and the candidates' thumbnails.

#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "engine/mapping/map_builder.h"
#include "engine/query/query.h"

#include "server/services.h"

namespace okrobot::server {

class MapLibrary;

/// Registers the query routes; `library` gives the loaded maps (shared with the map routes).
void addQueryRoutes(Services& services, const std::shared_ptr<MapLibrary>& library);

/// One candidate as the query API shows it (centre, box, score, colour, best view; `thumbnail_url`
/// or null when empty or the candidate has no view). The plan preview shows its candidates so too.
nlohmann::json candidateJson(const query::Candidate& candidate, const std::string& thumbnail_url);

/// The server's text encoder for querying `map` (id `map_id`): Error(encoder_mismatch) when the
/// map was built with another backend or model, Error(conflict) when the backend has none.
const perception::TextEncoder& mapTextEncoder(const Services& services, const mapping::MapResult& map,
                                              const std::string& map_id);

}  // namespace okrobot::server
