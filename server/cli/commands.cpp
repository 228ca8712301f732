#include "server/cli/commands.h"

namespace okrobot::cli {

const std::vector<Command>& commands() {
  static const std::vector<Command> list = {
      {"serve", "run the HTTP/WebSocket server", runServe},
      {"sim", "run the simulated Stretch on DDS", runSim},
      {"synth", "write a synthetic home as a real .r3d file plus its ground truth", runSynth},
      {"scan", "inspect a Record3D scan (scan inspect FILE [--json])", runScan},
      {"lzfse", "decode an LZFSE stream (lzfse -d IN OUT)", runLzfse},
      {"map", "build a semantic map offline (map build)", runMap},
      {"bench", "timing harness", runBench},
  };
  return list;
}

}  // namespace okrobot::cli
