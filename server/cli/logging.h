#pragma once
/// spdlog set-up shared by the long-running subcommands (serve, sim).

#include "engine/core/config.h"

namespace okrobot::cli {

/// Log to stderr at `log.level`, as text or one JSON object per line (`log.format`).
void setUpLogging(const LogConfig& log);

}  // namespace okrobot::cli
