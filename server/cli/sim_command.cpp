// `okrobot sim`: the simulated Stretch on DDS (engine/sim_robot/sim_stretch.h), serving the same
// topics, services and action as stretch_driver until SIGINT / SIGTERM (or --duration).
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "engine/core/error.h"
#include "engine/scan/archive.h"
#include "engine/scan/scan.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim_robot/sim_stretch.h"
#include "server/cli/commands.h"

namespace okrobot::cli {

namespace {

constexpr const char* kUsage =
    "usage: okrobot sim (--seed N [--rooms R] | --scene home.r3d) [--domain D] [--start x,y,yaw]\n"
    "                   [--faults LIST] [--camera-hz HZ] [--camera WxH] [--unhomed] [--urdf FILE]\n"
    "                   [--speed N] [--duration S]\n"
    "\n"
    "A simulated Hello Robot Stretch on Cyclone DDS with stretch_driver's ROS 2 names and types:\n"
    "cmd_vel, joint_states, odom, mode, battery, is_homed, is_runstopped, the Trigger/SetBool\n"
    "services, the stretch_controller/follow_joint_trajectory action, and the head camera (colour,\n"
    "aligned depth in mm, camera_info), plus its own okrobot_sim/camera/instances and\n"
    "okrobot_sim/ground_truth topics. Runs until SIGINT/SIGTERM.\n"
    "\n"
    "  --seed N        generate the home from seed N (as `okrobot synth --seed N` does)\n"
    "  --rooms R       rooms of the generated home, 1..6 (default 3)\n"
    "  --scene FILE    the home of a scan written by `okrobot synth` (its okrobot/scene.json)\n"
    "  --domain D      DDS domain id 0..232 (default $ROS_DOMAIN_ID or 0)\n"
    "  --start x,y,yaw start pose in the scene's world frame (m, m, rad); default: a free spot\n"
    "                  near the centre of the first room, facing +x\n"
    "  --faults LIST   comma-separated: drop_link=T:D (silent from T for D s), fail_next_grasp,\n"
    "                  runstop_at=T, slow_camera[=HZ], move_object=ID:X,Y (object ID stands at\n"
    "                  world X,Y from the start), block_path=X,Y (a 0.4x0.4x0.8 m box appears\n"
    "                  there); times are simulated seconds\n"
    "  --camera-hz HZ  head-camera rate (default 10)\n"
    "  --camera WxH    head-camera size (default 640x480)\n"
    "  --unhomed       start not homed (motion refused until home_the_robot)\n"
    "  --urdf FILE     robot model (default config/stretch.urdf)\n"
    "  --speed N       run the simulated clock N times faster than real time, 1..50 (default 1);\n"
    "                  it goes out on /clock (rt/clock); the camera keeps --camera-hz of wall time\n"
    "  --duration S    exit after S seconds (wall time)\n"
    "\n"
    "Use CYCLONEDDS_URI to choose interfaces (e.g. loopback only). Exit status: 0 ok, 1 failure,\n"
    "2 bad usage.\n";

volatile std::sig_atomic_t g_stop = 0;
void onSignal(int) { g_stop = 1; }

int usageError(const std::string& why) {
  std::fprintf(stderr, "okrobot sim: %s\n%s", why.c_str(), kUsage);
  return 2;
}

double parseNumber(const std::string& s, const char* flag) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(s, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != s.size() || !std::isfinite(v))
    throw Error(Code::invalid_argument, std::string(flag) + ": not a number: '" + s + "'", flag);
  return v;
}

/// The scene of a synth scan: regenerated from the seed and room count in okrobot/scene.json,
/// and checked against the objects listed there.
sim::Scene sceneFromScan(const std::string& path) {
  scan::ScanLimits limits;
  auto archive = scan::openZipArchive(path, limits);
  const scan::ArchiveEntry* entry = archive->find("okrobot/scene.json");
  if (!entry)
    throw Error(Code::corrupt_input, path + " has no okrobot/scene.json (not written by okrobot synth)", "scene");
  const auto bytes = archive->read(*entry);
  const auto j = nlohmann::json::parse(bytes.begin(), bytes.end(), nullptr, false);
  if (j.is_discarded() || !j.contains("seed") || !j.contains("rooms") || !j.contains("objects"))
    throw Error(Code::corrupt_input, path + ": okrobot/scene.json lacks seed/rooms/objects", "scene");
  sim::SceneOptions options;
  options.seed = j["seed"].get<std::uint64_t>();
  options.rooms = static_cast<int>(j["rooms"].size());
  sim::Scene scene = sim::generateScene(options);
  if (scene.objects.size() != j["objects"].size())
    throw Error(Code::corrupt_input, path + ": its scene does not match seed " + std::to_string(options.seed) +
                                         " (different generator version?)", "scene");
  return scene;
}

/// The scene as it ended and the counters, for tests that check where things went.
void writeTruth(const std::string& path, const sim::Scene& scene, const sim::SimStats& st) {
  nlohmann::json objects = nlohmann::json::array();
  for (const auto& o : scene.objects) {
    const sim::Aabb box = sim::objectBounds(o);
    const Eigen::Vector3d p = o.T_world_object.translation();
    objects.push_back({{"id", o.id},
                       {"label", o.label},
                       {"position", {p.x(), p.y(), p.z()}},
                       {"bounds", {{"min", {box.min.x(), box.min.y(), box.min.z()}},
                                   {"max", {box.max.x(), box.max.y(), box.max.z()}}}},
                       {"support_id", o.support_id}});
  }
  const nlohmann::json truth = {
      {"objects", objects},
      {"stats", {{"collisions", st.collisions}, {"hard_collisions", st.hard_collisions},
                 {"grasp_failures", st.grasp_failures}, {"held_object", st.held_object},
                 {"sim_time_s", st.sim_time_s}}}};
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << truth.dump(1) << "\n";
    if (!out) throw Error(Code::io_error, "cannot write " + tmp, "--truth-out");
  }
  std::filesystem::rename(tmp, path);
}

}  // namespace

int runSim(const std::vector<std::string>& args) {
  sim::SimStretchOptions options;
  std::optional<std::uint64_t> seed;
  std::string scene_path;
  int rooms = 3;
  double duration = -1;
  std::string truth_out;
  if (const char* env = std::getenv("ROS_DOMAIN_ID"); env && *env) options.domain = std::atoi(env);
  try {
    for (std::size_t i = 0; i < args.size(); ++i) {
      const std::string& a = args[i];
      auto value = [&]() -> const std::string& {
        if (i + 1 >= args.size()) throw Error(Code::invalid_argument, a + " needs a value", a);
        return args[++i];
      };
      if (a == "--help" || a == "-h") {
        std::fputs(kUsage, stdout);
        return 0;
      } else if (a == "--seed") {
        const double s = parseNumber(value(), "--seed");
        if (s < 0 || s != std::floor(s)) return usageError("--seed must be a non-negative integer");
        seed = static_cast<std::uint64_t>(s);
      } else if (a == "--rooms") {
        rooms = static_cast<int>(parseNumber(value(), "--rooms"));
      } else if (a == "--scene") {
        scene_path = value();
      } else if (a == "--domain") {
        const double d = parseNumber(value(), "--domain");
        if (d < 0 || d > 232 || d != std::floor(d)) return usageError("--domain must be an integer 0..232");
        options.domain = static_cast<int>(d);
      } else if (a == "--start") {
        const std::string s = value();
        const auto c1 = s.find(','), c2 = s.find(',', c1 == std::string::npos ? 0 : c1 + 1);
        if (c1 == std::string::npos || c2 == std::string::npos) return usageError("--start wants x,y,yaw");
        options.has_start = true;
        options.start_x = parseNumber(s.substr(0, c1), "--start");
        options.start_y = parseNumber(s.substr(c1 + 1, c2 - c1 - 1), "--start");
        options.start_yaw = parseNumber(s.substr(c2 + 1), "--start");
      } else if (a == "--faults") {
        options.faults = sim::parseFaults(value());
      } else if (a == "--camera-hz") {
        options.camera_hz = parseNumber(value(), "--camera-hz");
        if (!(options.camera_hz > 0 && options.camera_hz <= 60)) return usageError("--camera-hz must be in (0, 60]");
      } else if (a == "--camera") {
        const std::string s = value();
        const auto x = s.find('x');
        if (x == std::string::npos) return usageError("--camera wants WxH");
        options.camera_width = static_cast<int>(parseNumber(s.substr(0, x), "--camera"));
        options.camera_height = static_cast<int>(parseNumber(s.substr(x + 1), "--camera"));
        if (options.camera_width < 16 || options.camera_height < 16 || options.camera_width > 4096 ||
            options.camera_height > 4096)
          return usageError("--camera sides must be 16..4096");
      } else if (a == "--unhomed") {
        options.start_homed = false;
      } else if (a == "--urdf") {
        options.urdf_path = value();
      } else if (a == "--speed") {
        options.speed = parseNumber(value(), "--speed");
        if (!(options.speed >= 1 && options.speed <= 50)) return usageError("--speed must be 1..50");
      } else if (a == "--truth-out") {
        truth_out = value();
      } else if (a == "--duration") {
        duration = parseNumber(value(), "--duration");
      } else {
        return usageError("unknown argument '" + a + "'");
      }
    }
  } catch (const Error& e) {
    return usageError(e.what());
  }
  if (seed.has_value() == !scene_path.empty()) return usageError("give exactly one of --seed N or --scene FILE");
  if (options.urdf_path.empty()) {
#ifdef OKROBOT_SOURCE_DIR
    const std::string source_urdf = std::string(OKROBOT_SOURCE_DIR) + "/config/stretch.urdf";
    std::error_code ec;
    if (!std::getenv("OKROBOT_URDF") && std::filesystem::exists(source_urdf, ec)) options.urdf_path = source_urdf;
#endif
  }
  try {
    sim::Scene scene;
    if (seed) {
      sim::SceneOptions so;
      so.seed = *seed;
      so.rooms = rooms;
      scene = sim::generateScene(so);
    } else {
      scene = sceneFromScan(scene_path);
    }
    sim::SimStretch robot(std::move(scene), options);
    std::signal(SIGINT, onSignal);
    std::signal(SIGTERM, onSignal);
    robot.start();
    const Eigen::Vector3d p = robot.basePoseWorld();
    std::printf("okrobot sim: ready domain=%d start=%.3f,%.3f,%.3f speed=%g\n", options.domain, p.x(), p.y(), p.z(),
                options.speed);
    std::fflush(stdout);
    const auto t0 = std::chrono::steady_clock::now();
    while (!g_stop) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (duration >= 0 && std::chrono::steady_clock::now() - t0 > std::chrono::duration<double>(duration)) break;
    }
    robot.stop();
    const sim::SimStats st = robot.stats();
    std::fprintf(stderr,
                 "okrobot sim: stopped; sim time %.1f s, joint_states %llu, camera frames %llu (render %.1f ms), "
                 "collisions %u (hard %u), goals accepted %u rejected %u, control load %.0f%%\n",
                 st.sim_time_s, static_cast<unsigned long long>(st.joint_state_msgs),
                 static_cast<unsigned long long>(st.camera_frames), st.mean_render_ms, st.collisions,
                 st.hard_collisions, st.goals_accepted, st.goals_rejected, 100 * st.control_load);
    if (!truth_out.empty()) writeTruth(truth_out, robot.sceneNow(), st);
    return 0;
  } catch (const Error& e) {
    std::fprintf(stderr, "okrobot sim: %s: %s\n", std::string(codeName(e.code())).c_str(), e.what());
    return e.code() == Code::invalid_argument ? 2 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "okrobot sim: %s\n", e.what());
    return 1;
  }
}

}  // namespace okrobot::cli
