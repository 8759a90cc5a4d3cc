<?xml version="1.0" encoding="UTF-8" ?>
<!-- robust_planner's default Fast DDS participant profile (FASTRTPS_DEFAULT_PROFILES_FILE, unless the user
     set one): a participant that stops announcing itself for 0.8 s is dropped from the graph, so a client
     notices a killed node within about a second (Fast DDS's default lease is 20 s). Discovery stays on the
     loopback interface through ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="robust_planner_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>0</sec><nanosec>800000000</nanosec></leaseDuration>
          <leaseAnnouncement><sec>0</sec><nanosec>100000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
