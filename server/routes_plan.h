#pragma once
/// The plan preview route, POST /api/v1/maps/{id}/plan (engine/task/plan_preview.h on the engine
/// pool), and the previews it keeps so that GET .../occupancy.png?overlay=plan:<plan_id> can draw
/// them (both paths, base goals with heading arrows, targets).

#include <cstddef>
#include <list>
#include <memory>
#include <mutex>
#include <string>

#include "engine/core/pose2d.h"
#include "engine/mapping/occupancy_image.h"
#include "engine/task/plan_preview.h"
#include "server/services.h"

namespace okrobot::server {

class MapLibrary;

/// One answered preview.
struct StoredPlan {
  std::string id;
  std::string map_id;
  Pose2D start;  ///< map frame
  task::PlanPreview preview;
};

/// The last `capacity` previews of this server, in memory only (a restart forgets them; the
/// overlay of a forgotten plan is a 404). Thread-safe.
class PlanPreviews {
 public:
  explicit PlanPreviews(std::size_t capacity) : capacity_(capacity < 1 ? 1 : capacity) {}
  /// Keep `plan`, dropping the oldest beyond the capacity.
  void put(std::shared_ptr<const StoredPlan> plan);
  /// The plan `id` of map `map_id`, or null when unknown, of another map, or forgotten.
  std::shared_ptr<const StoredPlan> find(const std::string& id, const std::string& map_id) const;
  std::size_t capacity() const noexcept { return capacity_; }

 private:
  std::size_t capacity_;
  mutable std::mutex mutex_;
  std::list<std::shared_ptr<const StoredPlan>> plans_;  ///< newest first
};

/// Registers POST /api/v1/maps/{id}/plan. The Stretch model (config/stretch.urdf, or $OKROBOT_URDF)
/// is read once here; when it cannot be read the route answers 503 `unavailable` saying why.
void addPlanRoutes(Services& services, const std::shared_ptr<MapLibrary>& library,
                   const std::shared_ptr<PlanPreviews>& previews);

/// The overlay layer of a stored plan: start (green disc), pick path (blue) and place path
/// (orange) through their waypoints, each base goal as the robot's footprint circle with an arrow
/// along its heading (+x of base_link) and a thin line to its target, each target as a cross.
mapping::OccupancyOverlay planOverlay(std::shared_ptr<const StoredPlan> plan);

}  // namespace okrobot::server
