<?xml version="1.0" encoding="UTF-8" ?>
<!-- tsmpc across hosts: UDPv4 only, simple (multicast) discovery. Needs IP multicast between the
     hosts (239.255.0.1) and the RTPS ports open: for domain d, 7400 + 250 d (+0 multicast
     discovery, +1 multicast user, +10 + 2 p / +11 + 2 p unicast for participant id p: 0-7 the services, 8-55 the rest).
     Select with FASTRTPS_DEFAULT_PROFILES_FILE=<this file>. It exposes the services to every host
     that reaches this one: they start with it only with DDS Security (TSMPC_SECURITY_DIR) or an
     explicit TSMPC_INSECURE_NETWORK=1 / --insecure-network (docs/security.md). -->
<dds>
  <profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>tsmpc_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="tsmpc_udp" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>tsmpc_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
