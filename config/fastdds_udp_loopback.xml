<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile: UDP on the loopback interface only, no shared memory.

  Why: Fast DDS 2.14 (ROS 2 Jazzy) makes a running node's publishes wait in its shared-memory
  transport (1) while it opens the port of a participant that is starting, under a
  cross-process mutex, holding its participant-wide send lock: the demo measured 0.33 s
  gaps in joint_states while a new participant's port was opened; (2) while a subscriber is frozen
  holding its own port's mutex: the filter sent no commands, zeros included, while another
  subscriber of commands was stopped. UDP on the loopback has neither
  (benchmarks/dds_stalls.py measures both; README, "DDS transport").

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
