<?xml version="1.0" encoding="UTF-8" ?>
<!-- tsmpc on one host over UDP only (no shared memory): for processes that cannot share /dev/shm
     (containers without `ipc: host`), or to take the shared-memory transport out of a measurement.
     Closed to the network like the default (no profile at all: shared memory plus UDP on loopback,
     common/dds/src/qos.cpp): sockets on 127.0.0.1 only, no multicast; discovery announces to the
     unicast ports of participant ids 0-55 on 127.0.0.1 (services 0-7, standbys and tools 8-55).
     Select with FASTRTPS_DEFAULT_PROFILES_FILE=<this file> (compose: TSMPC_PROFILES). -->
<dds>
  <profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>tsmpc_udp_loopback</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>56</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="tsmpc_udp_loopback" is_default_profile="true">
      <rtps>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>tsmpc_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
