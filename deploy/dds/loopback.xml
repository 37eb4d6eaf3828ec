<?xml version="1.0" encoding="UTF-8" ?>
<!-- Cyclone DDS 0.10 configuration for one host: everything on 127.0.0.1, no multicast.
     Used by the tests, `deploy/local-cluster` and `laof bench service`.
     Select with --dds-config deploy/dds/loopback.xml or CYCLONEDDS_URI=file://$PWD/deploy/dds/loopback.xml.
     See ../shared/notes/dds-notes.md for why each setting is here. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface address="127.0.0.1"/>
      </Interfaces>
      <!-- lo has no multicast flag: unicast discovery to the peer below -->
      <AllowMulticast>false</AllowMulticast>
      <!-- large samples (parameters, gradients): big UDP datagrams on lo -->
      <MaxMessageSize>65500B</MaxMessageSize>
      <FragmentSize>65000B</FragmentSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <!-- processes per host and domain: coordinator + workers + clients (+ ddsperf) -->
      <MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
      <!-- a killed process is noticed after about one lease -->
      <LeaseDuration>1s</LeaseDuration>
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
