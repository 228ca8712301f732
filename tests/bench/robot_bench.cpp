// Robot link costs: URDF forward kinematics, and one head-camera depth image (640x480 16UC1)
// through Cyclone DDS (serialise, deliver locally, deserialise on take).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <thread>

#include "api/dds/sensor_msgs.h"
#include "engine/model/stretch_model.h"
#include "engine/robot/dds_wire.h"

namespace {

using namespace okrobot::robot;
using okrobot::model::JointValues;
using okrobot::model::StretchModel;

const char* kLoopback =
    "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>";

void BM_GraspCenterFk(benchmark::State& state) {
  const StretchModel model = StretchModel::load(StretchModel::defaultUrdfPath());
  JointValues q{{"joint_lift", 0.8}, {"joint_arm", 0.3}, {"joint_wrist_yaw", 0.4}, {"joint_wrist_pitch", -0.3}};
  for (auto _ : state) benchmark::DoNotOptimize(model.linkPose("link_grasp_center", q));
}
BENCHMARK(BM_GraspCenterFk);

void BM_DepthImageThroughDds(benchmark::State& state) {
  setenv("CYCLONEDDS_URI", kLoopback, 0);
  dds::Participant pp(231);
  dds::Writer<sensor_msgs_msg_dds__Image_> w(pp, sensor_msgs_msg_dds__Image__desc, "rt/bench/depth",
                                             dds::QosSpec{true, false, 1});
  dds::Reader<sensor_msgs_msg_dds__Image_> r(pp, sensor_msgs_msg_dds__Image__desc, "rt/bench/depth", dds::sensorQos(1));
  while (w.matched() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  std::vector<std::uint8_t> data(640 * 480 * 2, 7);
  std::string enc = "16UC1", frame = "camera_color_optical_frame";
  sensor_msgs_msg_dds__Image_ img{};
  img.header.frame_id = dds::cstr(frame);
  img.encoding = dds::cstr(enc);
  img.width = 640;
  img.height = 480;
  img.step = 1280;
  dds::viewSequence(img.data, data);
  std::size_t got = 0;
  for (auto _ : state) {
    w.write(img);
    int n = 0;
    while (n == 0) n = r.takeEach([&](const sensor_msgs_msg_dds__Image_& s, const dds_sample_info_t&) { got += s.data._length; });
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * 640 * 480 * 2);
  benchmark::DoNotOptimize(got);
}
BENCHMARK(BM_DepthImageThroughDds)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
