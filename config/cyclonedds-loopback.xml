<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS on the loopback interface only, unicast discovery (multicast is often off on lo).
     Used by scripts/demo and the tests: the server and `okrobot sim` on one machine. For a real
     Stretch on the network, see engine/robot/README.md. -->
<CycloneDDS>
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="lo"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>
      <Peers><Peer address="127.0.0.1"/></Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
