#include "engine/perception/torch_backend.h"

#include "engine/core/error.h"

namespace okrobot::perception {

std::unique_ptr<Backend> makeTorchBackend(const PerceptionConfig&) {
  throw Error(Code::not_implemented, "torch backend: not yet", "perception.backend");
}

}  // namespace okrobot::perception
