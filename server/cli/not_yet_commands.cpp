// Subcommands whose engine stage does not exist yet. Each says so and exits with status 3, so a
// script can tell "not implemented" from a failure. A stage's own *_command.cpp replaces its line.
#include <cstdio>

#include "server/cli/commands.h"

namespace okrobot::cli {

namespace {
int notImplemented(const char* name) {
  std::fprintf(stderr, "okrobot %s: not_implemented (arrives with a later issue)\n", name);
  return 3;
}
}  // namespace

int runBench(const std::vector<std::string>&) { return notImplemented("bench"); }

}  // namespace okrobot::cli
