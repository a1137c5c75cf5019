<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile: UDP on the loopback interface only, no shared memory.

  Why: Fast DDS 2.14 (ROS 2 Jazzy) opens the shared-memory port of each participant it meets
  under a cross-process mutex while holding its own participant-wide send lock, so every
  publish of a running node can wait while another participant starts up. The demo measured
  0.33 s gaps in joint_states when its teleop process started (benchmarks/new_participants.py
  measures it; README, "DDS transport"). UDP on the loopback has no such lock.

  Use (every process of the graph that should not stall):
    export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT   # else rmw adds shared memory back
    export FASTRTPS_DEFAULT_PROFILES_FILE=<this file>
  Discovery stays on this machine: unicast to 127.0.0.1, participants 0 to 31, no multicast.
-->
<profiles xmlns="http://www.eprosima.com">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="udp_loopback_only" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>udp_loopback</transport_id>
      </userTransports>
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator/>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
