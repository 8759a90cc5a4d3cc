"""rosbag2-layout MCAP bags without ROS: schemas, exact CDR, writer, reader, recovery."""
