<?xml version="1.0" encoding="UTF-8" ?>
<!-- tsmpc on networks without multicast: every participant is a CLIENT of one Discovery Server,
     started with `fast-discovery-server -i 0 -l <server ip> -p 11811` (package fastdds-tools;
     server id 0 has the GUID prefix below). User data still flows peer to peer over UDPv4.
     Edit the address for your network, or leave this file out and set
     ROS_DISCOVERY_SERVER=<ip>:11811 in every service's environment (Fast DDS turns a default
     participant into a client of that server).
     Fast DDS 2.9 cannot combine DDS Security with the Discovery Server (that came in 2.10), so this
     profile runs only with an explicit TSMPC_INSECURE_NETWORK=1 / --insecure-network: every host
     that reaches the server and the services can read and write every topic (docs/security.md). -->
<dds>
  <profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>tsmpc_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="tsmpc_ds_client" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>tsmpc_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <discoveryProtocol>CLIENT</discoveryProtocol>
            <discoveryServersList>
              <RemoteServer prefix="44.53.00.5f.45.50.52.4f.53.49.4d.41">
                <metatrafficUnicastLocatorList>
                  <locator>
                    <udpv4>
                      <address>127.0.0.1</address>
                      <port>11811</port>
                    </udpv4>
                  </locator>
                </metatrafficUnicastLocatorList>
              </RemoteServer>
            </discoveryServersList>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
