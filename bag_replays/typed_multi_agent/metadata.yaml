rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 4000000000
  starting_time:
    nanoseconds_since_epoch: 1735689600000000000
  message_count: 10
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
    message_count: 10
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - typed_multi_agent_0.mcap
  files:
  - path: typed_multi_agent_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1735689600000000000
    duration:
      nanoseconds: 4000000000
    message_count: 10
  custom_data:
    wbt_scenario.name: typed_multi_agent
    wbt_scenario.group: typed
    wbt_scenario.description: three other road users (bot1, ped2, cyc3), each with its own wO; the rider's (w, t) follows every interaction
    wbt_scenario.generator: python -m wbt_ros.bags.scenarios
  ros_distro: jazzy
