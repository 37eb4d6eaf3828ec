<?xml version="1.0" encoding="UTF-8" ?>
<!-- Cyclone DDS 0.10 configuration for a pool across hosts, unicast only: every process
     knows the hosts of the pool by address. Edit NetworkInterface (this host's interface or
     address) and the Peers list, or set them per host through environment variables:
       LAOF_DDS_INTERFACE=eth0  LAOF_DDS_PEER1=10.0.0.1  LAOF_DDS_PEER2=10.0.0.2
     (Cyclone expands ${VAR} in configuration files.) Use --dds-config FILE or CYCLONEDDS_URI. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="${LAOF_DDS_INTERFACE:-eth0}"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="${LAOF_DDS_PEER1:-127.0.0.1}"/>
        <Peer address="${LAOF_DDS_PEER2:-127.0.0.1}"/>
        <Peer address="${LAOF_DDS_PEER3:-127.0.0.1}"/>
      </Peers>
      <LeaseDuration>2s</LeaseDuration>
    </Discovery>
    <Internal>
      <SocketReceiveBufferSize max="64MiB"/>
      <SocketSendBufferSize max="64MiB"/>
      <Watermarks>
        <WhcHigh>16MiB</WhcHigh>
        <WhcHighInit>4MiB</WhcHighInit>
      </Watermarks>
    </Internal>
  </Domain>
</CycloneDDS>
