#pragma once
// Test helpers: keep DDS traffic on loopback (no multicast on lo here: unicast discovery to
// 127.0.0.1) and give each test process its own domain id.
#include <unistd.h>

#include <cstdlib>
#include <string>

namespace okrobot::robot::testing {

/// Cyclone DDS 0.10 configuration restricted to the loopback interface with unicast discovery.
inline const char* loopbackDdsConfig() {
  return "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
         "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
         "<MaxAutoParticipantIndex>40</MaxAutoParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers>"
         "</Discovery></Domain></CycloneDDS>";
}

/// Sets CYCLONEDDS_URI for this process (and its children) unless the caller already did.
inline void useLoopbackDds() { setenv("CYCLONEDDS_URI", loopbackDdsConfig(), 0); }

/// A domain id in 100..229 derived from the pid (plus `salt`), so parallel tests don't meet.
inline int uniqueDomain(int salt = 0) { return 100 + static_cast<int>((getpid() * 7 + salt) % 130); }

}  // namespace okrobot::robot::testing
