// okrobot serve: the HTTP/WebSocket server.
#include <boost/program_options.hpp>
#include <spdlog/spdlog.h>

#include <filesystem>
#include <iostream>

#include "engine/core/config.h"
#include "engine/core/error.h"
#include "engine/perception/perception.h"
#include "engine/planning/arm_planner.h"
#include "engine/robot/robot_link.h"
#include "server/cli/commands.h"
#include "server/cli/logging.h"
#include "server/server.h"

namespace okrobot::cli {

namespace po = boost::program_options;

int runServe(const std::vector<std::string>& args) {
  po::options_description options("okrobot serve [options]\n\nRuns the HTTP/WebSocket server");
  std::string config_path;
  std::string listen;
  std::string data_dir;
  std::vector<std::string> overrides;
  options.add_options()("help,h", "show this help")(
      "config", po::value(&config_path)->default_value("config/okrobot.yaml"),
      "YAML config file (every key is documented in config/okrobot.yaml); a missing default file is skipped")(
      "listen", po::value(&listen), "HOST:PORT to bind (default 127.0.0.1:8080; port 0 picks a free port)")(
      "data", po::value(&data_dir)->default_value("./data"), "data directory (store, scans, uploads, maps)")(
      "set", po::value(&overrides)->composing(), "override a config key: --set key=value (repeatable), "
                                                 "e.g. --set auth.tokens=[abc] --set log.level=debug");
  po::variables_map vm;
  try {
    po::store(po::command_line_parser(args).options(options).run(), vm);
    po::notify(vm);
  } catch (const po::error& e) {
    std::cerr << "okrobot serve: " << e.what() << "\n\n" << options << "\n";
    return 2;
  }
  if (vm.count("help")) {
    std::cout << options << "\n";
    return 0;
  }
  const bool default_config = vm["config"].defaulted();
  if (default_config && !std::filesystem::exists(config_path)) {
    const auto in_source = std::filesystem::path(OKROBOT_SOURCE_DIR) / "config/okrobot.yaml";
    config_path = std::filesystem::exists(in_source) ? in_source.string() : "";
  }
  if (!listen.empty()) overrides.push_back("server.listen=" + listen);
  Config config = loadConfig(config_path, overrides,
                             {robot::linkRegistry().choice(), perception::backendRegistry().choice(),
                              planning::armPlannerRegistry().choice()});
  config.data_dir = data_dir;
  setUpLogging(config.log);
  server::Server server(std::move(config));
  server.run();
  return 0;
}

}  // namespace okrobot::cli
