#include "engine/core/registry.h"

#include <algorithm>

#include "engine/core/error.h"

namespace okrobot {

void checkPluginChoice(const PluginChoice& choice, std::string_view value) {
  if (std::find(choice.names.begin(), choice.names.end(), value) != choice.names.end()) return;
  std::string list;
  for (const auto& name : choice.names) list += (list.empty() ? "" : ", ") + name;
  throw Error(Code::invalid_config,
              "config key '" + choice.config_key + "': value '" + std::string(value) + "' is not one of: " + list,
              choice.config_key);
}

namespace detail {
void badRegistration(std::string_view config_key, std::string_view name, std::string_view why) {
  throw Error(Code::internal,
              "plugin registry " + std::string(config_key) + ": '" + std::string(name) + "': " + std::string(why));
}
}  // namespace detail

}  // namespace okrobot
