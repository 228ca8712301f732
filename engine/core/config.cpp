#include "engine/core/config.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>

#include "engine/core/error.h"
#include "engine/core/states.h"

namespace okrobot {

namespace {

using Setter = std::function<void(Config&, const YAML::Node&, const std::string& key)>;

struct KeySpec {
  std::string key;
  Setter set;
};

[[noreturn]] void bad(const std::string& key, const std::string& why) {
  throw Error(Code::invalid_config, "config key '" + key + "': " + why, key);
}

template <class T>
T scalarAs(const YAML::Node& node, const std::string& key, const char* type_name) {
  if (!node.IsScalar()) bad(key, std::string("expected ") + type_name);
  try {
    return node.as<T>();
  } catch (const YAML::Exception&) {
    bad(key, std::string("expected ") + type_name + ", got '" + node.Scalar() + "'");
  }
}


template <class Section, class T>
Setter number(Section Config::*section, T Section::*field, double lo, double hi) {
  return [=](Config& c, const YAML::Node& n, const std::string& key) {
    const double value = scalarAs<double>(n, key, "a number");
    if (!std::isfinite(value) || value < lo || value > hi) {
      std::ostringstream why;
      why << "value " << n.Scalar() << " is out of range [" << lo << ", " << hi << "]";
      bad(key, why.str());
    }
    if constexpr (std::is_integral_v<T>) {
      if (value != std::floor(value)) bad(key, "expected an integer, got '" + n.Scalar() + "'");
    }
    (c.*section).*field = static_cast<T>(value);
  };
}

template <class Section>
Setter boolean(Section Config::*section, bool Section::*field) {
  return [=](Config& c, const YAML::Node& n, const std::string& key) {
    (c.*section).*field = scalarAs<bool>(n, key, "true or false");
  };
}

template <class Section>
Setter text(Section Config::*section, std::string Section::*field, std::vector<std::string> allowed = {}) {
  return [=](Config& c, const YAML::Node& n, const std::string& key) {
    std::string value = n.IsNull() ? std::string() : scalarAs<std::string>(n, key, "a string");
    if (!allowed.empty() && std::find(allowed.begin(), allowed.end(), value) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : "|") + a;
      bad(key, "value '" + value + "' is not one of " + list);
    }
    (c.*section).*field = value;
  };
}

// `webhooks: [{url, secret, events}]`: every entry checked here, once, naming webhooks[i].<field>.
std::vector<WebhookConfig> parseWebhooks(const YAML::Node& n, const std::string& key) {
  std::vector<WebhookConfig> hooks;
  if (n.IsNull()) return hooks;
  if (!n.IsSequence()) bad(key, "expected a list of {url, secret, events}");
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string at = key + "[" + std::to_string(i) + "]";
    const YAML::Node item = n[i];
    if (!item.IsMap()) bad(at, "expected a mapping with url, secret, events");
    WebhookConfig hook;
    bool has_events = false;
    for (const auto& entry : item) {
      const std::string name = entry.first.as<std::string>();
      const std::string field = at + "." + name;
      if (name == "url") {
        hook.url = scalarAs<std::string>(entry.second, field, "a URL string");
      } else if (name == "secret") {
        hook.secret = scalarAs<std::string>(entry.second, field, "a string");
      } else if (name == "events") {
        has_events = true;
        if (!entry.second.IsSequence()) bad(field, "expected a list of job state names or \"*\"");
        for (const auto& event : entry.second) {
          const auto value = scalarAs<std::string>(event, field, "a job state name or \"*\"");
          if (value != "*" && !parseJobState(value)) {
            std::string names;
            for (const auto state : allJobStates()) names += std::string(toString(state)) + "|";
            bad(field, "'" + value + "' is not one of " + names + "*");
          }
          hook.events.push_back(value);
        }
      } else {
        bad(field, "unknown webhook field (fields: url, secret, events)");
      }
    }
    if (hook.url.rfind("https://", 0) == 0)
      bad(at + ".url", "https webhooks are not implemented (no TLS client yet): use an http:// URL on a trusted "
                       "network, or a local relay");
    if (hook.url.rfind("http://", 0) != 0 || hook.url.size() <= 7 || hook.url[7] == '/')
      bad(at + ".url", "expected http://host[:port]/path, got '" + hook.url + "'");
    if (hook.secret.size() < 8) bad(at + ".secret", "a secret of at least 8 characters is required");
    if (!has_events || hook.events.empty()) bad(at + ".events", "list the job states to send, or [\"*\"] for all");
    hooks.push_back(std::move(hook));
  }
  return hooks;
}

const std::vector<KeySpec>& keySpecs() {
  static const std::vector<KeySpec> specs = {
      {"server.listen", [](Config& c, const YAML::Node& n, const std::string& key) {
         c.server.listen = scalarAs<std::string>(n, key, "HOST:PORT");
         parseHostPort(c.server.listen, key);
       }},
      {"server.max_connections", number(&Config::server, &ServerConfig::max_connections, 1, 100000)},
      {"server.max_body_bytes", number(&Config::server, &ServerConfig::max_body_bytes, 1024, 1e9)},
      {"server.header_timeout_s", number(&Config::server, &ServerConfig::header_timeout_s, 0.1, 3600)},
      {"server.idle_timeout_s", number(&Config::server, &ServerConfig::idle_timeout_s, 0.1, 86400)},
      {"server.body_timeout_s", number(&Config::server, &ServerConfig::body_timeout_s, 0.1, 86400)},
      {"server.io_threads", number(&Config::server, &ServerConfig::io_threads, 0, 64)},
      {"server.web_root", text(&Config::server, &ServerConfig::web_root)},
      {"server.debug_routes", boolean(&Config::server, &ServerConfig::debug_routes)},
      {"auth.tokens", [](Config& c, const YAML::Node& n, const std::string& key) {
         c.auth.tokens.clear();
         if (n.IsNull()) return;
         if (!n.IsSequence()) bad(key, "expected a list of strings, e.g. [abc]");
         for (const auto& item : n) {
           auto token = scalarAs<std::string>(item, key, "a string");
           if (token.size() < 3) bad(key, "a token must be at least 3 characters");
           c.auth.tokens.push_back(token);
         }
       }},
      {"auth.required_for_loopback", boolean(&Config::auth, &AuthConfig::required_for_loopback)},
      {"auth.allow_open", boolean(&Config::auth, &AuthConfig::allow_open)},
      {"store.path", text(&Config::store, &StoreConfig::path)},
      {"store.synchronous", text(&Config::store, &StoreConfig::synchronous, {"normal", "full"})},
      {"engine.threads", number(&Config::engine, &EngineConfig::threads, 0, 256)},
      {"engine.queue_limit", number(&Config::engine, &EngineConfig::queue_limit, 1, 1000000)},
      {"log.level", text(&Config::log, &LogConfig::level, {"trace", "debug", "info", "warn", "error", "off"})},
      {"log.format", text(&Config::log, &LogConfig::format, {"text", "json"})},
      // The valid names come from the robot stage's registry (validatePluginChoices).
      {"robot.link", text(&Config::robot, &RobotConfig::link)},
      {"robot.dds_domain", number(&Config::robot, &RobotConfig::dds_domain, 0, 232)},
      {"robot.link_timeout_s", number(&Config::robot, &RobotConfig::link_timeout_s, 0.05, 60)},
      // The valid names come from the perception stage's registry (validatePluginChoices).
      {"perception.backend", text(&Config::perception, &PerceptionConfig::backend)},
      {"perception.model_dir", text(&Config::perception, &PerceptionConfig::model_dir)},
      {"perception.device", text(&Config::perception, &PerceptionConfig::device, {"cpu", "cuda"})},
      {"perception.score_threshold", number(&Config::perception, &PerceptionConfig::score_threshold, 0, 1)},
      {"perception.miss_rate", number(&Config::perception, &PerceptionConfig::miss_rate, 0, 1)},
      {"perception.confusion_rate", number(&Config::perception, &PerceptionConfig::confusion_rate, 0, 1)},
      {"perception.mask_jitter_px", number(&Config::perception, &PerceptionConfig::mask_jitter_px, 0, 8)},
      {"perception.score_jitter", number(&Config::perception, &PerceptionConfig::score_jitter, 0, 0.9)},
      // The valid names come from the planning stage's registry (validatePluginChoices).
      {"planning.arm", text(&Config::planning, &PlanningConfig::arm)},
      {"planning.arm_time_budget_s", number(&Config::planning, &PlanningConfig::arm_time_budget_s, 0.01, 60)},
      {"planning.previews_kept", number(&Config::planning, &PlanningConfig::previews_kept, 1, 10000)},
      {"uploads.max_bytes", number(&Config::uploads, &UploadsConfig::max_bytes, 1, 1e13)},
      {"uploads.expire_hours", number(&Config::uploads, &UploadsConfig::expire_hours, 0.001, 24 * 365)},
      {"events.ring_size", number(&Config::events, &EventsConfig::ring_size, 16, 1000000)},
      {"events.client_queue", number(&Config::events, &EventsConfig::client_queue, 1, 100000)},
      {"jobs.min_battery_fraction", number(&Config::jobs, &JobsConfig::min_battery_fraction, 0, 1)},
      {"jobs.max_candidates", number(&Config::jobs, &JobsConfig::max_candidates, 1, 20)},
      {"jobs.max_grasp_attempts", number(&Config::jobs, &JobsConfig::max_grasp_attempts, 1, 20)},
      {"jobs.max_base_poses", number(&Config::jobs, &JobsConfig::max_base_poses, 1, 20)},
      {"jobs.max_replans", number(&Config::jobs, &JobsConfig::max_replans, 0, 20)},
      {"jobs.navigate_timeout_s", number(&Config::jobs, &JobsConfig::navigate_timeout_s, 1, 3600)},
      {"jobs.perceive_timeout_s", number(&Config::jobs, &JobsConfig::perceive_timeout_s, 1, 3600)},
      {"jobs.grasp_timeout_s", number(&Config::jobs, &JobsConfig::grasp_timeout_s, 1, 3600)},
      {"jobs.drop_timeout_s", number(&Config::jobs, &JobsConfig::drop_timeout_s, 1, 3600)},
      {"jobs.localize_timeout_s", number(&Config::jobs, &JobsConfig::localize_timeout_s, 1, 3600)},
      {"jobs.icp_max_fitness_m", number(&Config::jobs, &JobsConfig::icp_max_fitness_m, 0.001, 1)},
      {"jobs.refine_localization", boolean(&Config::jobs, &JobsConfig::refine_localization)},
      {"jobs.update_map", boolean(&Config::jobs, &JobsConfig::update_map)},
      {"jobs.queue_limit", number(&Config::jobs, &JobsConfig::queue_limit, 1, 10000)},
      {"jobs.progress_event_interval_s", number(&Config::jobs, &JobsConfig::progress_event_interval_s, 0.05, 60)},
      {"jobs.idempotency_ttl_h", number(&Config::jobs, &JobsConfig::idempotency_ttl_h, 0.001, 24 * 365)},
      {"jobs.status_error_minutes", number(&Config::jobs, &JobsConfig::status_error_minutes, 0, 24 * 60)},
      {"jobs.urdf_path", text(&Config::jobs, &JobsConfig::urdf_path)},
      {"jobs.webhook_max_attempts", number(&Config::jobs, &JobsConfig::webhook_max_attempts, 1, 10)},
      {"jobs.webhook_backoff_s", number(&Config::jobs, &JobsConfig::webhook_backoff_s, 0.01, 3600)},
      {"jobs.webhook_timeout_s", number(&Config::jobs, &JobsConfig::webhook_timeout_s, 0.1, 60)},
      {"webhooks", [](Config& c, const YAML::Node& n, const std::string& key) { c.webhooks = parseWebhooks(n, key); }},
  };
  return specs;
}

const KeySpec* findSpec(const std::string& key) {
  for (const auto& spec : keySpecs())
    if (spec.key == key) return &spec;
  return nullptr;
}

[[noreturn]] void unknownKey(const std::string& key) {
  std::string known;
  for (const auto& spec : keySpecs()) known += (known.empty() ? "" : ", ") + spec.key;
  throw Error(Code::invalid_config, "unknown config key '" + key + "' (known keys: " + known + ")", key);
}

// Walk a mapping, applying leaves; a mapping whose dotted prefix is not a known key recurses.
void applyTree(Config& config, const YAML::Node& node, const std::string& prefix) {
  if (!node.IsMap()) {
    if (prefix.empty() && node.IsNull()) return;  // empty file
    if (prefix.empty()) throw Error(Code::invalid_config, "config file must be a YAML mapping");
    unknownKey(prefix);
  }
  for (const auto& entry : node) {
    const std::string key = (prefix.empty() ? "" : prefix + ".") + entry.first.as<std::string>();
    if (const KeySpec* spec = findSpec(key)) {
      spec->set(config, entry.second, key);
    } else if (entry.second.IsMap()) {
      applyTree(config, entry.second, key);
    } else {
      unknownKey(key);
    }
  }
}

void applyOverride(Config& config, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw Error(Code::invalid_config, "--set expects key=value, got '" + assignment + "'", assignment);
  const std::string key = assignment.substr(0, eq);
  const KeySpec* spec = findSpec(key);
  if (!spec) unknownKey(key);
  YAML::Node value;
  try {
    value = YAML::Load(assignment.substr(eq + 1));
  } catch (const YAML::Exception& e) {
    throw Error(Code::invalid_config, "--set " + key + ": value is not valid YAML: " + e.what(), key);
  }
  try {
    spec->set(config, value, key);
  } catch (const Error&) {
    // "[::1]:8080" is a YAML flow sequence: string keys get the raw text as a scalar instead.
    if (value.IsScalar()) throw;
    spec->set(config, YAML::Node(assignment.substr(eq + 1)), key);
  }
}

void validate(const Config& config) {
  const auto [host, port] = parseHostPort(config.server.listen, "server.listen");
  (void)port;
  const bool loopback = host == "127.0.0.1" || host == "::1" || host == "localhost";
  if (!loopback && config.auth.tokens.empty() && !config.auth.allow_open)
    throw Error(Code::invalid_config,
                "refusing to listen on non-loopback address '" + host +
                    "' without auth.tokens; set auth.tokens or auth.allow_open: true",
                "auth.tokens");
}

// The config value of each key that selects a plugin.
const std::string* pluginValue(const Config& config, const std::string& key) {
  if (key == "robot.link") return &config.robot.link;
  if (key == "perception.backend") return &config.perception.backend;
  if (key == "planning.arm") return &config.planning.arm;
  return nullptr;
}

Config buildConfig(const YAML::Node& root, const std::vector<std::string>& overrides,
                   const std::vector<PluginChoice>& choices) {
  Config config;
  applyTree(config, root, "");
  for (const auto& assignment : overrides) applyOverride(config, assignment);
  validate(config);
  validatePluginChoices(config, choices);
  return config;
}

}  // namespace

void validatePluginChoices(const Config& config, const std::vector<PluginChoice>& choices) {
  for (const auto& choice : choices) {
    const std::string* value = pluginValue(config, choice.config_key);
    if (!value) throw Error(Code::internal, "no plugin config key '" + choice.config_key + "'", choice.config_key);
    checkPluginChoice(choice, *value);
  }
}

std::string Config::storePath() const {
  return store.path.empty() ? data_dir + "/okrobot.db" : store.path;
}

Config parseConfig(const std::string& yaml_text, const std::vector<std::string>& overrides,
                   const std::vector<PluginChoice>& choices) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw Error(Code::invalid_config, std::string("config is not valid YAML: ") + e.what());
  }
  return buildConfig(root, overrides, choices);
}

Config loadConfig(const std::string& yaml_path, const std::vector<std::string>& overrides,
                  const std::vector<PluginChoice>& choices) {
  if (yaml_path.empty()) return buildConfig(YAML::Node(), overrides, choices);
  std::ifstream in(yaml_path);
  if (!in) throw Error(Code::invalid_config, "cannot read config file '" + yaml_path + "'", "--config");
  std::stringstream text;
  text << in.rdbuf();
  try {
    return parseConfig(text.str(), overrides, choices);
  } catch (const Error& e) {
    throw Error(e.code(), yaml_path + ": " + e.what(), e.field());
  }
}

std::vector<std::string> configKeys() {
  std::vector<std::string> keys;
  for (const auto& spec : keySpecs()) keys.push_back(spec.key);
  return keys;
}

std::pair<std::string, std::uint16_t> parseHostPort(const std::string& text, const std::string& key) {
  std::string host;
  std::string port_text;
  if (!text.empty() && text.front() == '[') {
    const auto close = text.find(']');
    if (close == std::string::npos || close + 1 >= text.size() || text[close + 1] != ':')
      bad(key, "expected [IPV6]:PORT, got '" + text + "'");
    host = text.substr(1, close - 1);
    port_text = text.substr(close + 2);
  } else {
    const auto colon = text.rfind(':');
    if (colon == std::string::npos || colon == 0) bad(key, "expected HOST:PORT, got '" + text + "'");
    host = text.substr(0, colon);
    port_text = text.substr(colon + 1);
  }
  if (port_text.empty() || port_text.size() > 5 ||
      port_text.find_first_not_of("0123456789") != std::string::npos || std::stoi(port_text) > 65535)
    bad(key, "port '" + port_text + "' is not a number in 0..65535");
  return {host, static_cast<std::uint16_t>(std::stoi(port_text))};
}

}  // namespace okrobot
