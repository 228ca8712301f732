#pragma once
/// Subcommands of the `okrobot` binary. Each lives in its own server/cli/<name>_command.cpp and is
/// listed once in commands.cpp. `args` excludes the program and subcommand names.

#include <string>
#include <string_view>
#include <vector>

namespace okrobot::cli {

/// One subcommand: `run` returns the process exit code; it prints its own --help.
struct Command {
  std::string_view name;     ///< e.g. "serve", "scan", "lzfse"
  std::string_view summary;  ///< one line for `okrobot --help`
  int (*run)(const std::vector<std::string>& args);
};

/// All subcommands, in the order `okrobot --help` lists them.
const std::vector<Command>& commands();

int runServe(const std::vector<std::string>& args);
int runLzfse(const std::vector<std::string>& args);
int runScan(const std::vector<std::string>& args);
int runSynth(const std::vector<std::string>& args);
int runSim(const std::vector<std::string>& args);
int runMap(const std::vector<std::string>& args);
int runBench(const std::vector<std::string>& args);

}  // namespace okrobot::cli
