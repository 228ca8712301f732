#pragma once
/// What route handlers use: the server's parts, handed to every add*Routes once (no accessor on
/// Server grows with each stage). Plain references; the Server owns every part and outlives every
/// route, and its shutdown order (server.cpp) ends the work that uses them before they go.

#include <functional>
#include <memory>
#include <string>

#include "engine/core/config.h"
#include "engine/core/serial_executor.h"
#include "engine/core/thread_pool.h"
#include "engine/perception/perception.h"
#include "engine/robot/robot_link.h"
#include "engine/store/store.h"
#include "server/event_hub.h"
#include "server/http/router.h"
#include "server/http/ws_auth.h"
#include "server/metrics.h"

namespace okrobot::server {

class JobRunner;
class MapLibrary;

struct Services {
  const Config& config;
  store::Store& store;
  /// Engine work: indexing, perception, mapping, planning. Bounded (engine.queue_limit).
  ThreadPool& pool;
  /// Blocking file I/O done for a request (reading JPEGs, writing upload chunks, fsync), so it
  /// never runs on an I/O thread and never waits behind engine work.
  ThreadPool& files;
  /// Long robot work (stop, trajectories, jobs): one at a time, never behind engine work.
  SerialExecutor& robot_work;
  EventHub& hub;
  Metrics& metrics;
  Router& router;
  /// The link chosen by `robot.link` (never null; "none" reports connected=false).
  robot::RobotLink& robot;
  /// Single-use tickets for browser WebSocket upgrades (POST /api/v1/events/ticket).
  EventTickets& tickets;
  /// The perception backend chosen by `perception.backend`, built once at start-up (map builds
  /// and queries use it; thread-safe).
  const perception::Backend& perception;
  /// True once shutdown began.
  std::function<bool()> stopping;
  /// Register `fn` to run once during shutdown, after the I/O threads stopped and before the
  /// engine pools are shut down.
  std::function<void(std::function<void()>)> on_shutdown;
  /// The maps (builds, loaded maps); set by the Server before any route is added.
  std::shared_ptr<MapLibrary> maps;
  /// The job runner (server/job_runner.h); set by the Server before any route is added. The
  /// Server ends it first at shutdown, before the link and the store go.
  JobRunner* jobs = nullptr;
};

}  // namespace okrobot::server
