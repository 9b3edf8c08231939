<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS participant profile used by the project's tests and launcher (FASTRTPS_DEFAULT_PROFILES_FILE).
     More initial announcements remove the ~3 s first-discovery stall seen in LOCALHOST mode; a 3 s lease makes a
     killed process leave the graph in ~3 s instead of 20 s. Discovery range itself is set by
     ROS_AUTOMATIC_DISCOVERY_RANGE (LOCALHOST by default), not here. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="uas_participant" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <initialAnnouncements>
              <count>30</count>
              <period><sec>0</sec><nanosec>100000000</nanosec></period>
            </initialAnnouncements>
            <leaseDuration><sec>3</sec><nanosec>0</nanosec></leaseDuration>
            <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
