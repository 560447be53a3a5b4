# `efm ingest mcap INPUT OUTPUT --mapping conf/examples/mcap_mapping.yaml`
# One MCAP file = one episode. Topics may carry JSON or ROS 2 (CDR) messages.
fps: 10                 # the dataset's frame rate: every stream is resampled onto this grid
tolerance_s: 0.05       # the sample used for a grid time may be at most this old
state:                  # -> observation.state
  topic: /joint_states
  field: position       # dotted path into the message
  # names: [j1, j2, ...]   optional names of the dimensions
action:                 # -> action
  topic: /joint_commands
  field: data
cameras:                # -> observation.images.<name>; sensor_msgs/Image (rgb8, bgr8) or CompressedImage
  front: {topic: /camera/front/image_raw}
task: "pick up the red block"   # a literal, or {topic: /task, field: data}
