rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 1130000000
  files:
  - duration:
      nanoseconds: 1130000000
    message_count: 566
    path: benchmark.mcap
    starting_time:
      nanoseconds_since_epoch: 1767225600000000000
  message_count: 566
  relative_file_paths:
  - benchmark.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1767225600000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 566
    topic_metadata:
      name: /rod_tip/twist
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/TwistStamped
      type_description_hash: 
        RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
  version: 9
