<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS settings of a glider session (glider_bringup.domains.isolated_ros_env sets
  FASTRTPS_DEFAULT_PROFILES_FILE to this file for the demo, the tests and the benchmarks;
  scripts/env.sh sets it for a shell that has none). Timing only: nothing here changes what
  is discovered or delivered, only how soon.

  - heartbeatPeriod 100 ms (Fast DDS: 3 s): a reliable reader acknowledges a writer's last
    samples when the writer's heartbeat comes, so a node that waits until its readers have
    everything before it exits (the simulator at the end of a run, the mission when it
    ends) waited up to 3 s; now up to 0.1 s.
  - participant announcements: 10 at the start, 50 ms apart (Fast DDS: 5, 100 ms apart),
    then every 0.5 s (Fast DDS: 3 s), with a 10 s lease (Fast DDS: 20 s): processes started
    a second apart find each other at once instead of at the next 3 s announcement.

  Measured (docs/performance.md): a 3 s section IV graph from launch to exit 9.5 s -> 2.9 s.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <participant profile_name="glider_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>10</count>
              <period><sec>0</sec><nanosec>50000000</nanosec></period>
            </initialAnnouncements>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
            <leaseDuration><sec>10</sec></leaseDuration>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="glider_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
