// `okrobot bench`: dispatch to the harness named by the first argument.
#include <charconv>
#include <cstdio>

#include "engine/core/json_io.h"
#include "server/cli/bench.h"
#include "server/cli/commands.h"

namespace okrobot::cli {

namespace {

constexpr const char* kUsage =
    "usage: okrobot bench map   [--seeds A-B] [--frames F] [--threads LIST] [--json]   map quality and speed\n"
    "       okrobot bench query [--seeds A-B] [--json]                                 query accuracy and latency\n"
    "       okrobot bench plan  [--seeds A-B] [--arm rrtconnect|prm] [--json]             base goals, A*, arm plans\n"
    "       okrobot bench grasp [--seeds A-B] [--json]                                 grasp found rate and time\n"
    "       okrobot bench tasks [--seeds A-B] [--speed N] [--json]                        pick-and-drop success in the sim\n"
    "\n"
    "Run `okrobot bench <what> --help` for the options of one harness. With --json each prints one\n"
    "JSON object whose keys the README documents.\n";

struct Harness {
  const char* name;
  int (*run)(const std::vector<std::string>&);
};

}  // namespace

bool parseBenchInt(const std::string& text, long long lo, long long hi, long long& out) {
  long long v = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || v < lo || v > hi) return false;
  out = v;
  return true;
}

bool parseSeedRange(const std::string& text, std::uint64_t& lo, std::uint64_t& hi) {
  const auto dash = text.find('-');
  long long a = 0, b = 0;
  if (!parseBenchInt(text.substr(0, dash), 1, 1000000, a)) return false;
  b = a;
  if (dash != std::string::npos && !parseBenchInt(text.substr(dash + 1), 1, 1000000, b)) return false;
  if (b < a) return false;
  lo = static_cast<std::uint64_t>(a);
  hi = static_cast<std::uint64_t>(b);
  return true;
}

bool parseThreadList(const std::string& text, std::vector<std::size_t>& out) {
  std::size_t start = 0;
  while (start <= text.size()) {
    const auto comma = text.find(',', start);
    const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    long long v = 0;
    if (!parseBenchInt(item, 1, 256, v)) return false;
    out.push_back(static_cast<std::size_t>(v));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return !out.empty();
}

namespace {

/// Outcome of parseCommonBenchArg.
enum class BenchArg { not_common, consumed, bad };

/// When args[i] is a common flag, consume it (advancing i past its value) and fill `out`;
/// `error` says what is wrong for BenchArg::bad.
BenchArg parseCommonBenchArg(const std::vector<std::string>& args, std::size_t& i, BenchCommonArgs& out,
                             std::string& error) {
  const std::string& a = args[i];
  const std::string* value = i + 1 < args.size() ? &args[i + 1] : nullptr;
  long long x = 0;
  if (a == "--json") {
    out.json = true;
  } else if (a == "--quiet") {
    out.quiet = true;
  } else if (a == "--seeds") {
    if (!value || !parseSeedRange(*value, out.seed_lo, out.seed_hi)) {
      error = "--seeds expects A-B with 1 <= A <= B";
      return BenchArg::bad;
    }
    ++i;
  } else if (a == "--frames") {
    if (!value || !parseBenchInt(*value, 10, 100000, x)) {
      error = "--frames expects 10..100000";
      return BenchArg::bad;
    }
    out.frames = static_cast<int>(x);
    ++i;
  } else if (a == "--cache") {
    if (!value) {
      error = "--cache expects a folder";
      return BenchArg::bad;
    }
    out.cache = *value;
    ++i;
  } else {
    return BenchArg::not_common;
  }
  return BenchArg::consumed;
}

}  // namespace

std::optional<int> parseBenchArgs(const std::vector<std::string>& args, const char* name, const char* usage,
                                  BenchCommonArgs& common, const BenchOwnArg& own) {
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--help" || args[i] == "-h") {
      std::fputs(usage, stdout);
      return 0;
    }
    std::string error;
    const BenchArg parsed = parseCommonBenchArg(args, i, common, error);
    if (parsed == BenchArg::not_common) error = own(i);
    if (!error.empty()) {
      std::fprintf(stderr, "okrobot bench %s: %s\n", name, error.c_str());
      std::fputs(usage, stderr);
      return 2;
    }
  }
  return std::nullopt;
}

std::string unknownBenchArg(const std::string& arg) { return "unknown argument " + quoteInput(arg); }

bool takeBenchInt(const std::vector<std::string>& args, std::size_t& i, long long lo, long long hi, long long& out) {
  if (i + 1 >= args.size() || !parseBenchInt(args[i + 1], lo, hi, out)) return false;
  ++i;
  return true;
}

int runBench(const std::vector<std::string>& args) {
  static const Harness harnesses[] = {{"map", runMapBench},
                                      {"query", runQueryBench},
                                      {"plan", runPlanBench},
                                      {"grasp", runGraspBench},
                                      {"tasks", runTasksBench}};
  if (args.empty() || args[0] == "--help" || args[0] == "-h") {
    std::fputs(kUsage, args.empty() ? stderr : stdout);
    return args.empty() ? 2 : 0;
  }
  const std::vector<std::string> rest(args.begin() + 1, args.end());
  for (const auto& h : harnesses)
    if (args[0] == h.name) return h.run(rest);
  std::fprintf(stderr, "okrobot bench: unknown harness '%s'\n%s", args[0].c_str(), kUsage);
  return 2;
}

}  // namespace okrobot::cli
