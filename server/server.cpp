#include <utility>  // before Asio headers (Boost 1.74 with g++ 12)

#include "server/server.h"

#include <boost/asio.hpp>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "engine/core/error.h"
#include "engine/scan/scan.h"
#include "server/http/session.h"
#include "server/job_runner.h"
#include "server/map_library.h"
#include "server/webhooks.h"

namespace okrobot::server {

namespace fs = std::filesystem;

namespace {

std::string findWebRoot(const Config& config) {
  if (!config.server.web_root.empty()) return config.server.web_root;
  // The working directory's build of the web app first (a checkout run from its root), then the
  // source tree the binary was built from.
  std::error_code ec;
  const fs::path cwd = fs::current_path(ec);
  for (const fs::path& base : {cwd, fs::path(OKROBOT_SOURCE_DIR)})
    for (const char* candidate : {"web/dist", "web"}) {
      const fs::path path = base / candidate;
      if (fs::is_regular_file(path / "index.html")) return path.string();
    }
  return (fs::path(OKROBOT_SOURCE_DIR) / "web").string();
}

void writeFileAtomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    if (!out) throw Error(Code::io_error, "cannot write " + tmp.string());
  }
  fs::rename(tmp, path);
}

}  // namespace

Server::Server(Config config) : config_(std::move(config)) {
  if (config_.server.io_threads == 0)
    config_.server.io_threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::error_code ec;
  fs::create_directories(config_.data_dir, ec);
  if (ec) throw Error(Code::io_error, "cannot create data dir '" + config_.data_dir + "': " + ec.message(), "--data");
  for (const char* sub : {"scans", "uploads", "maps"}) fs::create_directories(fs::path(config_.data_dir) / sub, ec);
  store_ = std::make_unique<store::Store>(config_.storePath(), config_.store.synchronous == "full");
  pool_ = std::make_unique<ThreadPool>(static_cast<std::size_t>(config_.engine.threads),
                                       static_cast<std::size_t>(config_.engine.queue_limit));
  // Blocking file work done for requests: as many threads as I/O threads, at least 2.
  files_ = std::make_unique<ThreadPool>(static_cast<std::size_t>(std::max(2, config_.server.io_threads)),
                                        static_cast<std::size_t>(config_.engine.queue_limit));
  robot_work_ = std::make_unique<SerialExecutor>();
  hub_ = std::make_unique<EventHub>(store_.get(), config_.events.ring_size);
  web_root_ = findWebRoot(config_);
  robot::RobotLinkOptions link_options;
  link_options.link = config_.robot.link;
  link_options.domain = config_.robot.dds_domain;
  link_options.link_timeout_s = config_.robot.link_timeout_s;
  robot_ = robot::makeRobotLink(link_options);
  // Built once: an unknown perception.backend (or a torch backend without its model files) fails
  // start-up naming the key.
  perception_ = perception::makeBackend(config_.perception);
  services_ = std::make_unique<Services>(Services{
      .config = config_,
      .store = *store_,
      .pool = *pool_,
      .files = *files_,
      .robot_work = *robot_work_,
      .hub = *hub_,
      .metrics = metrics_,
      .router = router_,
      .robot = *robot_,
      .tickets = tickets_,
      .perception = *perception_,
      .stopping = [this] { return stopping_.load(); },
      .on_shutdown = [this](std::function<void()> fn) { shutdown_hooks_.push_back(std::move(fn)); },
      .maps = nullptr,  // set below, before the routes
      .jobs = nullptr,
  });

  metrics_.addGauge("okrobot_engine_queue_depth", "Engine tasks waiting for a worker.",
                    [this] { return std::vector<std::pair<std::string, double>>{{"", double(pool_->queueDepth())}}; });
  metrics_.addGauge("okrobot_engine_busy_workers", "Engine workers running a task.",
                    [this] { return std::vector<std::pair<std::string, double>>{{"", double(pool_->busy())}}; });
  metrics_.addGauge("okrobot_jobs", "Jobs by state.", [this] {
    std::vector<std::pair<std::string, double>> out;
    for (const char* state : {"queued", "executing", "canceling", "succeeded", "failed", "canceled"})
      out.emplace_back(std::string("state=\"") + state + "\"", 0.0);
    try {
      for (const auto& [state, count] : store_->jobCounts())
        for (auto& [labels, value] : out)
          if (labels == "state=\"" + state + "\"") value = double(count);
    } catch (const Error& e) {
      spdlog::debug("jobs gauge: store unavailable: {}", e.what());
    }
    return out;
  });

  maps_ = std::make_shared<MapLibrary>(*services_, *perception_);
  services_->maps = maps_;
  // Webhooks: every URL checked here (https and malformed URLs fail start-up naming webhooks[i].url).
  webhooks_ = std::make_unique<WebhookDispatcher>(
      *store_, WebhookOptions{.hooks = config_.webhooks,
                              .max_attempts = config_.jobs.webhook_max_attempts,
                              .backoff_s = config_.jobs.webhook_backoff_s,
                              .timeout_s = config_.jobs.webhook_timeout_s});
  // What a job reads: the map (the library's loaded copy) and a head-camera detector built from
  // the map's scan (the labels backend needs the scan's okrobot/scene.json).
  JobInputsLoader inputs = [this](const std::string& map_id) {
    JobInputs in;
    in.map = maps_->loaded(map_id);
    const auto map_row = store_->map(map_id);
    const auto scan_row = map_row ? store_->scan(map_row->scan_id) : std::nullopt;
    if (!scan_row) {
      spdlog::warn("job on map {}: its scan is gone; no head-camera detector (the map alone guides the job)", map_id);
      return in;
    }
    fs::path path(scan_row->path);
    if (path.is_relative()) path = fs::path(config_.data_dir) / path;
    try {
      const auto scan = scan::openScan(path);
      in.head_detector = perception_->makeDetector(detectorContext(*scan, in.map->options));
    } catch (const Error& e) {
      if (e.code() != Code::perception_unavailable && e.code() != Code::not_found && e.code() != Code::io_error) throw;
      spdlog::warn("job on map {}: no head-camera detector ({}); the map alone guides the job", map_id, e.what());
    }
    return in;
  };
  jobs_ = std::make_unique<JobRunner>(*store_, *hub_, *robot_, *perception_, std::move(inputs),
                                      jobRunnerOptionsFrom(config_.jobs, config_.planning), task::runPickDrop, webhooks_.get());
  services_->jobs = jobs_.get();
  store_->purgeIdempotent(store::nowSeconds() - config_.jobs.idempotency_ttl_h * 3600);

  addSystemRoutes(*services_);
  addEventRoutes(*services_);
  addJobRoutes(*services_);
  addScanRoutes(*services_);
  addMapRoutes(*services_);
  addRobotRoutes(*services_);
  // After the routes (the map library's recovery ran): interrupted jobs fail, queued ones run on.
  jobs_->start();
}

Server::~Server() { shutdown(); }

void Server::shutdown() noexcept {
  if (shut_down_.exchange(true)) return;
  stopping_ = true;
  const auto step = [](const char* what, const auto& fn) {
    try {
      fn();
    } catch (const std::exception& e) {
      spdlog::error("shutdown: {} failed: {}", what, e.what());
    }
  };
  // 0. Jobs first: the running job is stopped and recorded (the robot told to stop) while the
  //    link, the store and the hub are all still there; then the webhook worker (undone
  //    deliveries stay stored and resume at the next start).
  if (jobs_) step("job runner", [&] { jobs_->shutdown(); });
  if (webhooks_) step("webhooks", [&] { webhooks_->shutdown(); });
  // 1. Routes' own hooks (robot telemetry unsubscribes, so nothing publishes from the link).
  for (auto& hook : shutdown_hooks_) step("a shutdown hook", hook);
  // 2. Running work is asked to stop (every task's StopToken), queued work dropped, workers joined:
  //    after this no task can touch the hub, the store or the robot.
  step("engine pool", [&] { pool_->shutdown(); });
  step("file-I/O pool", [&] { files_->shutdown(); });
  step("robot executor", [&] { robot_work_->shutdown(); });
  // 3. The robot: stop it moving, then close the link.
  step("robot stop", [&] { robot_->stop(); });
  step("jobs", [&] { jobs_.reset(); });
  step("robot link", [&] { robot_.reset(); });
  step("perception backend", [&] { perception_.reset(); });
  // 4. Hub and store last.
  step("event hub", [&] { hub_.reset(); });
  step("webhook dispatcher", [&] { webhooks_.reset(); });
  step("store", [&] { store_.reset(); });
}

void Server::stop() {
  if (stop_fn_) stop_fn_();
}

void Server::run() {
  namespace net = boost::asio;
  net::io_context ioc(config_.server.io_threads);
  const auto [host, port] = parseHostPort(config_.server.listen, "server.listen");
  // Signals are caught before the "listening" line, so a supervisor can stop us right after it.
  net::signal_set signals(ioc, SIGINT, SIGTERM);
  Listener listener(*this, ioc, host, port);
  port_ = listener.port();
  listener.start();

  const std::string shown_host = host.find(':') != std::string::npos ? "[" + host + "]" : host;
  const std::string url = "http://" + shown_host + ":" + std::to_string(port_.load());
  writeFileAtomically(fs::path(config_.data_dir) / "server.json",
                      nlohmann::json({{"url", url}, {"host", host}, {"port", port_.load()}, {"pid", ::getpid()}})
                          .dump(2, ' ', false, nlohmann::json::error_handler_t::replace));
  std::printf("listening on %s\n", url.c_str());
  std::fflush(stdout);
  spdlog::info("okrobot serving {} (data {}, web {}, engine threads {})", url, config_.data_dir, web_root_,
               pool_->threadCount());
  hub_->publish("server", {{"event", "started"}, {"url", url}});

  auto shutdown = [&] {
    if (stopping_.exchange(true)) return;
    spdlog::info("shutting down: no new connections, finishing open requests");
    hub_->publish("server", {{"event", "stopping"}});
    listener.shutdown();
    signals.cancel();
    // Stop when every connection has ended, or after 5 s whatever is still open.
    auto timer = std::make_shared<net::steady_timer>(ioc);
    auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    auto check = std::make_shared<std::function<void()>>();
    *check = [this, &ioc, timer, deadline, check] {
      if (metrics_.open_connections.load() == 0 || std::chrono::steady_clock::now() > deadline) {
        ioc.stop();
        *check = nullptr;  // break the self-reference
        return;
      }
      timer->expires_after(std::chrono::milliseconds(20));
      timer->async_wait([check](const boost::system::error_code&) {
        if (*check) (*check)();
      });
    };
    (*check)();
  };
  signals.async_wait([&](const boost::system::error_code& ec, int) {
    if (!ec) shutdown();
  });
  stop_fn_ = [&] { net::post(ioc, shutdown); };

  // The last line of defence: every session handler is already guarded, but should anything
  // still escape into run(), log it and keep serving rather than exit.
  auto serve = [&ioc] {
    for (;;) {
      try {
        ioc.run();
        return;
      } catch (const std::exception& e) {
        spdlog::error("I/O thread: unexpected exception, continuing: {}", e.what());
      } catch (...) {
        spdlog::error("I/O thread: unexpected non-standard exception, continuing");
      }
    }
  };
  std::vector<std::thread> threads;
  for (int i = 1; i < config_.server.io_threads; ++i) threads.emplace_back(serve);
  serve();
  for (auto& t : threads) t.join();
  stop_fn_ = nullptr;
  shutdown();
  spdlog::info("stopped");
}

}  // namespace okrobot::server
