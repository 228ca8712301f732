#pragma once
/// The okrobot server: owns the config, store, engine pool, event hub, metrics, router and the
/// Asio I/O context, and passes them down to sessions and route handlers (no singletons).

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "engine/core/config.h"
#include "engine/core/serial_executor.h"
#include "engine/core/thread_pool.h"
#include "engine/perception/perception.h"
#include "engine/robot/robot_link.h"
#include "engine/store/store.h"
#include "server/event_hub.h"
#include "server/http/router.h"
#include "server/metrics.h"
#include "server/services.h"

namespace okrobot::server {

class Listener;
class JobRunner;
class MapLibrary;
class WebhookDispatcher;

class Server {
 public:
  /// Opens the store (creating `config.data_dir`), starts the engine pool, the file-I/O pool and
  /// the robot executor, registers routes.
  explicit Server(Config config);
  /// Shuts down in order (see shutdown()) if run() did not.
  ~Server();

  /// Bind, print "listening on http://HOST:PORT", write <data>/server.json, serve until
  /// SIGINT/SIGTERM or stop(). Returns after a graceful, ordered shutdown.
  void run();
  /// Ask run() to return (thread-safe).
  void stop();

  const Config& config() const { return config_; }
  /// The parts route handlers use (valid until shutdown()).
  Services& services() { return *services_; }
  Metrics& metrics() { return metrics_; }
  Router& router() { return router_; }
  EventHub& hub() { return *hub_; }
  EventTickets& tickets() { return tickets_; }
  bool stopping() const { return stopping_.load(); }
  /// Folder served at "/".
  const std::string& webRoot() const { return web_root_; }
  /// Port actually bound (after run() started listening).
  unsigned short port() const { return port_.load(); }

 private:
  /// The one shutdown sequence, after the I/O threads have stopped: end the job runner (the
  /// running job is stopped and recorded, the robot told to stop) and the webhook worker, run the routes' shutdown
  /// hooks, cancel and join the engine work (its tasks' StopTokens stop), the file-I/O and robot
  /// executors, stop and close the robot link, then close the hub and the store. Idempotent.
  void shutdown() noexcept;

  Config config_;
  std::unique_ptr<store::Store> store_;
  std::unique_ptr<ThreadPool> pool_;
  std::unique_ptr<ThreadPool> files_;
  std::unique_ptr<SerialExecutor> robot_work_;
  std::unique_ptr<EventHub> hub_;
  Metrics metrics_;
  Router router_;
  EventTickets tickets_;
  std::unique_ptr<robot::RobotLink> robot_;
  std::unique_ptr<perception::Backend> perception_;
  std::unique_ptr<Services> services_;
  std::shared_ptr<MapLibrary> maps_;
  std::unique_ptr<WebhookDispatcher> webhooks_;
  std::unique_ptr<JobRunner> jobs_;
  std::string web_root_;
  std::atomic<bool> stopping_{false};
  std::atomic<bool> shut_down_{false};
  std::atomic<unsigned short> port_{0};
  std::function<void()> stop_fn_;
  std::vector<std::function<void()>> shutdown_hooks_;
};

/// Route registration, one function per API area (server/routes_<area>.cpp).
void addSystemRoutes(Services& services);
void addEventRoutes(Services& services);
void addJobRoutes(Services& services);
void addScanRoutes(Services& services);
class ScanLibrary;
/// tus uploads and the plain POST /api/v1/scans (called by addScanRoutes with its library).
void addUploadRoutes(Services& services, const std::shared_ptr<ScanLibrary>& library);
void addRobotRoutes(Services& services);
/// Map builds and the map read routes (server/routes_maps.cpp).
void addMapRoutes(Services& services);

}  // namespace okrobot::server
