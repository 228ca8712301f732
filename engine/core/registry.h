#pragma once
/// Plugins chosen by name from config (Nav2's planner server loads planners by name): a stage
/// registers each implementation of its interface once, with the config keys the implementation
/// reads; start-up builds the configured one, and an unknown name fails listing the valid names.
/// Config validation reads the names from here, never from a second hand-written list.

#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace okrobot {

/// The valid names for one config key that selects a plugin (e.g. "robot.link": none, dds).
struct PluginChoice {
  std::string config_key;
  std::vector<std::string> names;  ///< in registration order
};

/// Throws Error(Code::invalid_config, field = choice.config_key) when `value` is not one of
/// `choice.names`; the message lists the valid names.
void checkPluginChoice(const PluginChoice& choice, std::string_view value);

namespace detail {
/// Error(Code::internal) for a registry built wrong (duplicate or empty name): a bug at start-up.
[[noreturn]] void badRegistration(std::string_view config_key, std::string_view name, std::string_view why);
}  // namespace detail

/// Name -> factory for implementations of `Interface`, built by `Args...`. Built once (usually a
/// function-local static in the stage that owns the interface) and read-only afterwards, so
/// concurrent lookups are safe; add() is not thread-safe.
template <class Interface, class... Args>
class Registry {
 public:
  using Factory = std::function<std::unique_ptr<Interface>(Args...)>;

  /// One implementation.
  struct Plugin {
    std::string name;                      ///< the config value that selects it, e.g. "dds"
    std::string summary;                   ///< one line for --help and docs
    std::vector<std::string> config_keys;  ///< the keys this implementation reads
    Factory make;
  };

  /// `config_key`: the key whose value picks the plugin (e.g. "robot.link").
  explicit Registry(std::string config_key) : config_key_(std::move(config_key)) {}

  /// Register an implementation; a duplicate or empty name, or a missing factory, is a bug and
  /// throws Error(Code::internal).
  Registry& add(Plugin plugin) {
    if (plugin.name.empty()) detail::badRegistration(config_key_, plugin.name, "empty name");
    if (!plugin.make) detail::badRegistration(config_key_, plugin.name, "no factory");
    if (find(plugin.name)) detail::badRegistration(config_key_, plugin.name, "registered twice");
    plugins_.push_back(std::move(plugin));
    return *this;
  }

  /// The plugin called `name`, or nullptr.
  const Plugin* find(std::string_view name) const {
    for (const auto& p : plugins_)
      if (p.name == name) return &p;
    return nullptr;
  }
  /// The plugin called `name`; throws Error(Code::invalid_config) listing the valid names.
  const Plugin& at(std::string_view name) const {
    if (const Plugin* p = find(name)) return *p;
    checkPluginChoice(choice(), name);
    detail::badRegistration(config_key_, name, "lookup failed");  // unreachable: the check threw
  }
  /// Build the plugin called `name`.
  std::unique_ptr<Interface> create(std::string_view name, Args... args) const {
    return at(name).make(std::forward<Args>(args)...);
  }

  /// Registered names, in registration order (the order error messages list them in).
  std::vector<std::string> names() const { return choice().names; }
  /// The key and its valid names, for config validation.
  PluginChoice choice() const {
    PluginChoice c{config_key_, {}};
    for (const auto& p : plugins_) c.names.push_back(p.name);
    return c;
  }
  const std::string& configKey() const noexcept { return config_key_; }
  const std::vector<Plugin>& plugins() const noexcept { return plugins_; }

 private:
  std::string config_key_;
  std::vector<Plugin> plugins_;
};

}  // namespace okrobot
