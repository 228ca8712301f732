// okrobot: one binary, many subcommands (DESIGN.md "Executables").
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "engine/core/error.h"
#include "server/cli/commands.h"

namespace {

void printUsage() {
  std::printf("usage: okrobot <command> [options]\n\ncommands:\n");
  for (const auto& command : okrobot::cli::commands())
    std::printf("  %-8s %.*s\n", std::string(command.name).c_str(), static_cast<int>(command.summary.size()),
                command.summary.data());
  std::printf("\n`okrobot <command> --help` describes each command's flags.\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    printUsage();
    return argc < 2 ? 2 : 0;
  }
  const std::string name = argv[1];
  if (name == "--version") {
    std::printf("okrobot 0.1.0\n");
    return 0;
  }
  for (const auto& command : okrobot::cli::commands()) {
    if (command.name != name) continue;
    try {
      return command.run(std::vector<std::string>(argv + 2, argv + argc));
    } catch (const okrobot::Error& e) {
      std::fprintf(stderr, "okrobot %s: %s%s%s\n", name.c_str(), e.what(), e.field().empty() ? "" : " (",
                   e.field().empty() ? "" : (e.field() + ")").c_str());
      return 1;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "okrobot %s: %s\n", name.c_str(), e.what());
      return 1;
    }
  }
  std::fprintf(stderr, "okrobot: unknown command '%s'\n\n", name.c_str());
  printUsage();
  return 2;
}
