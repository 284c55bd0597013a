<?xml version="1.0" encoding="UTF-8" ?>
<!-- tsmpc, one host (the default): user data between the processes over shared memory (Fast DDS
     uses the SHM locators whenever both ends are on this host and share /dev/shm; in containers:
     ipc: host), plus UDPv4 so that discovery works with participants that run with Fast DDS's
     defaults (tsmpcctl, a test observer, a debugging tool): an SHM-only participant is invisible
     to them, because their discovery announcements go to UDP multicast.
     Select with FASTRTPS_DEFAULT_PROFILES_FILE=<this file>.
     QoS of the topics is set in code (common/dds/src/qos.cpp); this file only picks transports. -->
<dds>
  <profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>tsmpc_shm</transport_id>
        <type>SHM</type>
        <segment_size>2097152</segment_size>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>tsmpc_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="tsmpc_shm" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>tsmpc_shm</transport_id>
          <transport_id>tsmpc_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
