#pragma once
/// Query routes over ready maps: POST /api/v1/maps/{id}/query and the candidates' thumbnails.

#include <memory>

#include "server/services.h"

namespace okrobot::server {

class MapLibrary;

/// Registers the query routes; `library` gives the loaded maps (shared with the map routes).
void addQueryRoutes(Services& services, const std::shared_ptr<MapLibrary>& library);

}  // namespace okrobot::server
