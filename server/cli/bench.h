#pragma once
/// `okrobot bench <what>`: the timing and quality harnesses. Each lives in its own
/// server/cli/<what>_bench.cpp; bench_command.cpp dispatches and holds the shared argument parsing.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace okrobot::cli {

/// `okrobot bench map ...` (server/cli/map_bench.cpp).
int runMapBench(const std::vector<std::string>& args);
/// `okrobot bench query ...` (server/cli/query_bench.cpp).
int runQueryBench(const std::vector<std::string>& args);
/// `okrobot bench plan ...` (server/cli/plan_bench.cpp).
int runPlanBench(const std::vector<std::string>& args);
/// `okrobot bench grasp ...` (server/cli/grasp_bench.cpp).
int runGraspBench(const std::vector<std::string>& args);

/// `okrobot bench tasks ...` (server/cli/tasks_bench.cpp).
int runTasksBench(const std::vector<std::string>& args);

/// The flags every harness takes.
struct BenchCommonArgs {
  std::uint64_t seed_lo = 1, seed_hi = 5;      ///< --seeds A-B
  int frames = 1800;                           ///< --frames F (60 s at 30 fps)
  std::filesystem::path cache = "/tmp/okrobot-bench";  ///< --cache DIR: synthetic scans and maps
  bool json = false;                           ///< --json
  bool quiet = false;                          ///< --quiet
};

/// One of a harness's own arguments, args[i] of parseBenchArgs: "" when it took it (advancing i
/// past its value), else what is wrong with it (unknownBenchArg for one it does not know).
using BenchOwnArg = std::function<std::string(std::size_t& i)>;

/// Parses the arguments of `okrobot bench <name>`: --help/-h prints `usage` to stdout, the common
/// flags fill `common`, every other argument goes to `own`. On an error prints
/// "okrobot bench <name>: <why>" and the usage to stderr. Returns the exit status when the harness
/// must not run (0 after --help, 2 after an error), std::nullopt when it should.
std::optional<int> parseBenchArgs(const std::vector<std::string>& args, const char* name, const char* usage,
                                  BenchCommonArgs& common, const BenchOwnArg& own);
/// "unknown argument 'x'", the error for an argument a harness does not take.
std::string unknownBenchArg(const std::string& arg);
/// When args[i + 1] is a decimal integer within [lo, hi]: stores it, advances i, true.
bool takeBenchInt(const std::vector<std::string>& args, std::size_t& i, long long lo, long long hi, long long& out);

/// "A-B" (or "A") with 1 <= A <= B <= 1e6 -> [lo, hi]; false when malformed.
bool parseSeedRange(const std::string& text, std::uint64_t& lo, std::uint64_t& hi);
/// A decimal integer within [lo, hi]; false otherwise.
bool parseBenchInt(const std::string& text, long long lo, long long hi, long long& out);
/// "1,2,4": thread counts, each 1..256; false when malformed or empty.
bool parseThreadList(const std::string& text, std::vector<std::size_t>& out);

}  // namespace okrobot::cli
