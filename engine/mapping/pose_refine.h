#pragma once
/// Pose refinement. A scan's reported camera poses drift: ARKit's visual-inertial odometry wanders
/// a few centimetres over a minute, in position and in yaw about gravity (pitch and roll stay put:
/// gravity is observed). Keyframes, one every MapOptions::refine_interval_s, are registered in
/// order against a model of the keyframes before them (point-to-plane ICP over four degrees of
/// freedom: a translation and a turn about "up"), a Kalman filter turns the registrations into a
/// slowly varying correction, and every other frame takes the correction of the keyframe before
/// the one before it (see keyFor in the .cpp).
/// Where a keyframe sees surfaces mapped earlier, the drift since then is taken out; in space
/// seen for the first time there is nothing to register against, and the correction carries
/// over unchanged.
///
/// The registration runs inside the map build's frame pass (the keyframes' depth is decoded
/// there anyway): a keyframe waits for the one before it, and a frame for the keyframe whose
/// correction it takes. Frames are handed out in order, so the waits are short; the result is
/// the same for any thread count.

#include <cstddef>
#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Geometry>

#include "engine/core/stop_token.h"
#include "engine/mapping/map_builder.h"
#include "engine/scan/frame.h"

namespace okrobot::scan {
struct ScanInfo;
}

namespace okrobot::mapping {

class PoseRefiner {
 public:
  /// Keyframes among `frames` (the selected frames, ascending); `up` is the scan's rough up.
  /// With options.refine_poses off every pose is the reported one.
  PoseRefiner(const scan::ScanInfo& info, const std::vector<std::size_t>& frames, const MapOptions& options,
              const Eigen::Vector3d& up);
  ~PoseRefiner();
  PoseRefiner(const PoseRefiner&) = delete;
  PoseRefiner& operator=(const PoseRefiner&) = delete;

  /// The refined pose of frame `f` (decoded with depth and confidence). For a keyframe, registers
  /// it (after waiting for the keyframe before); otherwise waits for the keyframe it takes the
  /// correction of.
  /// Thread-safe. nullopt when `stop` is requested or a keyframe's registration failed (it
  /// rethrew on its own thread) while waiting.
  std::optional<Eigen::Isometry3d> pose(const scan::Frame& f, const StopToken& stop);
  /// After the frame pass: every frame's pose (index = frame number), as pose() gives it (frames
  /// the pass skipped take the correction they would have).
  std::vector<Eigen::Isometry3d> allPoses() const;
  /// A frame failed before it reached pose() (its decode threw): frames waiting for keyframes
  /// wake and get nullopt, as when a registration fails, so that the pass ends with that error.
  void abandon();
  PoseRefinement stats() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace okrobot::mapping
