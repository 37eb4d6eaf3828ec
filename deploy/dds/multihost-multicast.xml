<?xml version="1.0" encoding="UTF-8" ?>
<!-- Cyclone DDS 0.10 configuration for a pool across hosts on one LAN segment: multicast for
     discovery only (SPDP), unicast for data. Set the interface with LAOF_DDS_INTERFACE
     (default eth0). Use --dds-config FILE or CYCLONEDDS_URI. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="${LAOF_DDS_INTERFACE:-eth0}"/>
      </Interfaces>
      <AllowMulticast>spdp</AllowMulticast>
    </General>
    <Discovery>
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
