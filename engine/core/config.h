#pragma once
/// Typed configuration, one struct per component, loaded once at start-up from YAML
/// (config/okrobot.yaml documents every key and its default) plus `--set key=value` overrides.
/// An unknown key or an out-of-range value is an Error(Code::invalid_config) naming the key.

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "engine/core/registry.h"

namespace okrobot {

struct ServerConfig {
  std::string listen = "127.0.0.1:8080";     ///< HOST:PORT; port 0 picks a free port
  int max_connections = 256;                 ///< open connections beyond this are refused
  std::uint64_t max_body_bytes = 1 << 20;    ///< default JSON body limit (uploads have their own)
  double header_timeout_s = 10;              ///< time allowed to send a request's header
  double idle_timeout_s = 60;                ///< keep-alive idle time before closing
  double body_timeout_s = 300;               ///< time allowed between body bytes of an upload
  int io_threads = 0;                        ///< Asio threads serving sockets; 0 = one per core
  std::string web_root;                      ///< static files for "/"; empty = <source>/web/dist or web/
  bool debug_routes = false;                 ///< enables /api/v1/debug/* (tests only)
};

struct AuthConfig {
  std::vector<std::string> tokens;           ///< accepted bearer tokens; empty = no auth
  bool required_for_loopback = true;         ///< false: loopback peers need no token
  bool allow_open = false;                   ///< allow a non-loopback bind with no token
};

struct StoreConfig {
  std::string path;                          ///< SQLite file; empty = <data>/okrobot.db
  /// normal: durable across process crashes (kill -9); full: also across power loss (fsync per commit)
  std::string synchronous = "normal";
};

struct EngineConfig {
  int threads = 0;                           ///< engine worker threads; 0 = one per core
  int queue_limit = 256;                     ///< engine tasks that may wait; beyond: 503 overloaded
};

struct LogConfig {
  std::string level = "info";                ///< trace|debug|info|warn|error|off
  std::string format = "text";               ///< text|json
};

struct RobotConfig {
  std::string link = "none";                 ///< a robot::linkRegistry() name: none|dds
  int dds_domain = 0;                        ///< DDS domain id, 0..232 (ROS_DOMAIN_ID)
  double link_timeout_s = 1.0;               ///< no joint_states for this long = link lost
};

/// Perception (engine/perception): which backend detects objects and encodes text.
struct PerceptionConfig {
  /// A perception::backendRegistry() name: labels (synthetic homes' ground truth + a lexical text
  /// encoder), torch (TorchScript OWL-ViT from model_dir), none (geometry only).
  std::string backend = "labels";
  std::string model_dir;                     ///< torch: folder written by scripts/export_models.py
  std::string device = "cpu";                ///< torch: cpu|cuda
  double score_threshold = 0.15;             ///< torch: detections below this are dropped (OK-Robot: 0.15)
  // labels backend realism (so the benchmark is not a lookup table); seeded, deterministic.
  double miss_rate = 0.15;                   ///< probability an instance is dropped from a frame
  double confusion_rate = 0.05;              ///< probability a label becomes a sibling (mug -> cup)
  int mask_jitter_px = 2;                    ///< masks eroded or dilated by 0..this many pixels
  double score_jitter = 0.1;                 ///< scores drawn from [1 - jitter, 1] (0 = always 1)
};

/// Planning (engine/planning, the plan preview): which arm planner, its budget, previews kept.
struct PlanningConfig {
  /// A planning::armPlannerRegistry() name: rrtconnect (OMPL RRTConnect) or prm (OMPL PRM).
  std::string arm = "rrtconnect";
  double arm_time_budget_s = 1.0;            ///< OMPL solve time per arm plan, seconds (0.01..60)
  int previews_kept = 64;                    ///< plan previews kept in memory for overlays (1..10000)
};

struct UploadsConfig {
  std::uint64_t max_bytes = 8ull << 30;      ///< largest accepted upload (scan file)
  double expire_hours = 24;                  ///< unfinished uploads older than this are removed
};

struct EventsConfig {
  int ring_size = 1024;                      ///< events kept in memory per topic for resume
  int client_queue = 256;                    ///< queued messages per WebSocket client before it is dropped
};

/// Pick-and-drop jobs: the task's limits (engine/task TaskOptions, same names and defaults) and
/// the job runner's own knobs.
struct JobsConfig {
  double min_battery_fraction = 0.15;        ///< below: a job is refused (low_battery); 0..1
  int max_candidates = 3;                    ///< objects tried when the first is not where the map says
  int max_grasp_attempts = 3;                ///< grasps tried per object
  int max_base_poses = 3;                    ///< base placements tried per target
  int max_replans = 3;                       ///< base re-plans per navigation leg
  double navigate_timeout_s = 180;           ///< robot-clock seconds per navigation leg
  double perceive_timeout_s = 30;
  double grasp_timeout_s = 120;
  double drop_timeout_s = 90;
  double localize_timeout_s = 30;
  double icp_max_fitness_m = 0.06;           ///< localisation fails above this ICP fitness, metres
  bool refine_localization = true;           ///< ICP at the start and after each navigation leg
  bool update_map = true;                    ///< head-camera frames update the live grid and voxels
  int queue_limit = 100;                     ///< jobs that may wait behind the running one; beyond: 503
  double progress_event_interval_s = 0.25;   ///< hub progress events per job at most this often
  double idempotency_ttl_h = 24;             ///< an Idempotency-Key replays its first answer this long
  double status_error_minutes = 10;          ///< GET /api/v1/status says "error" this long after a failed job
  std::string urdf_path;                     ///< the Stretch model; empty = config/stretch.urdf of the source tree
  int webhook_max_attempts = 5;              ///< tries per webhook delivery (1, 2, 4, 8 s apart)
  double webhook_backoff_s = 1;              ///< wait before the second try; doubles each time
  double webhook_timeout_s = 5;              ///< connect + send + answer, per try
};

/// One webhook: job events are POSTed to `url`, signed with `secret` (see server/webhooks.h).
struct WebhookConfig {
  std::string url;                  ///< http://host[:port]/path (https is not implemented)
  std::string secret;               ///< HMAC-SHA256 key, at least 8 characters
  std::vector<std::string> events;  ///< job state names (queued, executing, ...) or "*"
};

/// The whole configuration. `data_dir` comes from `--data`, not from the file.
struct Config {
  ServerConfig server;
  AuthConfig auth;
  StoreConfig store;
  EngineConfig engine;
  LogConfig log;
  RobotConfig robot;
  PerceptionConfig perception;
  PlanningConfig planning;
  UploadsConfig uploads;
  EventsConfig events;
  JobsConfig jobs;
  std::vector<WebhookConfig> webhooks;
  std::string data_dir = "./data";

  /// Resolved SQLite path (store.path or <data>/okrobot.db).
  std::string storePath() const;
};

/// Load `yaml_path` (empty = built-in defaults only), then apply each "dotted.key=yaml_value"
/// override in order, then validate. Keys that pick a plugin (robot.link, ...) are checked
/// against `choices`, the names the stages' registries hold (e.g. robot::linkRegistry().choice());
/// a key without a choice here is checked when its stage builds the plugin.
/// Throws Error(Code::invalid_config, ..., key).
Config loadConfig(const std::string& yaml_path, const std::vector<std::string>& overrides,
                  const std::vector<PluginChoice>& choices = {});

/// Same, from YAML text (for tests).
Config parseConfig(const std::string& yaml_text, const std::vector<std::string>& overrides,
                   const std::vector<PluginChoice>& choices = {});

/// Throws Error(Code::invalid_config) when a plugin key of `config` names no registered plugin.
void validatePluginChoices(const Config& config, const std::vector<PluginChoice>& choices);

/// Every known key in dotted form, for error messages and docs.
std::vector<std::string> configKeys();

/// Split "host:port" (IPv6 as "[::1]:8080"); throws Error(invalid_config) naming `key`.
std::pair<std::string, std::uint16_t> parseHostPort(const std::string& text, const std::string& key);

}  // namespace okrobot
