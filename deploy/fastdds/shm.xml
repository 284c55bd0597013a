<?xml version="1.0" encoding="UTF-8" ?>
<!-- tsmpc, one host (the default): shared-memory transport only, discovery included.
     Every process of the deployment must run on the same host and share /dev/shm (in containers:
     ipc: host). The lowest-latency set-up. Select with FASTRTPS_DEFAULT_PROFILES_FILE=<this file>.
     QoS of the topics is set in code (common/dds/src/qos.cpp); this file only picks transports. -->
<dds>
  <profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>tsmpc_shm</transport_id>
        <type>SHM</type>
        <segment_size>2097152</segment_size>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="tsmpc_shm" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>tsmpc_shm</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
