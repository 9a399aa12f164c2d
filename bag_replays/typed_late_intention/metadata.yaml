rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 2060000000
  starting_time:
    nanoseconds_since_epoch: 1735689600000000000
  message_count: 9
  topics_with_message_count:
  - topic_metadata:
      name: /interaction/events
      type: wbt_msgs/msg/InteractionEvent
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_8cae883664ba1356caa57885e386b974cd032fd98415e4124ef9d12e8a441c96
    message_count: 9
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - typed_late_intention_0.mcap
  files:
  - path: typed_late_intention_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1735689600000000000
    duration:
      nanoseconds: 2060000000
    message_count: 9
  custom_data:
    wbt_scenario.name: typed_late_intention
    wbt_scenario.group: typed
    wbt_scenario.description: 'three producers; the HMI''s intention arrives 30 ms after the planner''s scooter action it precedes: put in its place, as if in order'
    wbt_scenario.generator: python -m wbt_ros.bags.scenarios
  ros_distro: jazzy
