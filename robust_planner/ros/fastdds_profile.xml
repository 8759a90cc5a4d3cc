<?xml version="1.0" encoding="UTF-8" ?>
<!-- robust_planner's default Fast DDS participant profile (FASTRTPS_DEFAULT_PROFILES_FILE, unless the user
     set one): a participant that stops announcing itself for 3 s is dropped from the graph, so a client
     notices a killed node within about 3 s (Fast DDS's default lease is 20 s), while a process starved of CPU
     for a second or two stays matched (a shorter lease, 0.8 s, dropped such processes: a plant's report
     published on resumption was lost before the re-match). Discovery stays on the loopback interface through
     ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="robust_planner_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>3</sec><nanosec>0</nanosec></leaseDuration>
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
