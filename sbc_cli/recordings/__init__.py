"""Other people's recordings: ROS 1 and ROS 2 bags and foreign MCAP, read through a mapping.

- `bags`: what kind of recording a path is, and opening it (rosbags for ROS
  bags, sbc's bounded MCAP walk for MCAP) as one stream of decoded messages;
- `foreign`: that stream (`Recording`) for MCAP of any encoding;
- `ros2`: the ROS 2 message definitions sbc knows, and CDR decoding;
- `mapping`: the mapping format (a TOML file naming each quantity's topic,
  field, units and frame);
- `resample`: a recording read through a mapping onto the control clock,
  as the `Session` sbc's own reader returns;
- `sessions`: session tables (a CSV of files, mappings and metadata);
- `plausibility`: the units-and-frames check of a mapped session;
- `bag_writer`: writing sessions as ROS bags (the synthetic participant).

This package sits above `logs` (sbc's own format) and below `metrics`.
"""

__all__ = ["bag_writer", "bags", "foreign", "mapping", "plausibility", "resample", "ros2",
           "sessions"]
