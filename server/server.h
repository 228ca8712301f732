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
#include "engine/core/thread_pool.h"
#include "engine/robot/robot_link.h"
#include "engine/store/store.h"
#include "server/event_hub.h"
#include "server/http/router.h"
#include "server/metrics.h"

namespace okrobot::server {

class Listener;

class Server {
 public:
  /// Opens the store (creating `config.data_dir`), starts the engine pool, registers routes.
  explicit Server(Config config);
  ~Server();

  /// Bind, print "listening on http://HOST:PORT", write <data>/server.json, serve until
  /// SIGINT/SIGTERM or stop(). Returns after a graceful shutdown.
  void run();
  /// Ask run() to return (thread-safe).
  void stop();

  const Config& config() const { return config_; }
  store::Store& store() { return *store_; }
  ThreadPool& pool() { return *pool_; }
  EventHub& hub() { return *hub_; }
  Metrics& metrics() { return metrics_; }
  Router& router() { return router_; }
  /// The robot link chosen by `robot.link` (never null; "none" reports connected=false).
  robot::RobotLink& robot() { return *robot_; }
  bool stopping() const { return stopping_.load(); }
  /// Folder served at "/".
  const std::string& webRoot() const { return web_root_; }
  /// Port actually bound (after run() started listening).
  unsigned short port() const { return port_.load(); }

  /// Called once during shutdown, before the store closes (routes register their own cleanups).
  void onShutdown(std::function<void()> fn) { shutdown_hooks_.push_back(std::move(fn)); }

 private:
  Config config_;
  std::unique_ptr<store::Store> store_;
  std::unique_ptr<ThreadPool> pool_;
  std::unique_ptr<EventHub> hub_;
  Metrics metrics_;
  Router router_;
  std::unique_ptr<robot::RobotLink> robot_;  // after hub_: destroyed first
  std::string web_root_;
  std::atomic<bool> stopping_{false};
  std::atomic<unsigned short> port_{0};
  std::function<void()> stop_fn_;
  std::vector<std::function<void()>> shutdown_hooks_;
};

/// Route registration, one function per API area (server/routes_<area>.cpp).
void addSystemRoutes(Server& server);
void addEventRoutes(Server& server);
void addJobRoutes(Server& server);
void addScanRoutes(Server& server);
class ScanLibrary;
/// tus uploads and the plain POST /api/v1/scans (called by addScanRoutes with its library).
void addUploadRoutes(Server& server, const std::shared_ptr<ScanLibrary>& library);
void addRobotRoutes(Server& server);

}  // namespace okrobot::server
