rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    wbt_scenario.description: 'a decision whose scooter action is lost: closed by
      the 10 s decision timeout (action marginalised) when the next event arrives;
      robot events then accepted again'
    wbt_scenario.generator: python -m wbt_ros.bags.scenarios
    wbt_scenario.group: typed
    wbt_scenario.name: typed_stale_decision
  duration:
    nanoseconds: 13010000000
  files:
  - duration:
      nanoseconds: 13010000000
    message_count: 6
    path: typed_stale_decision_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1735689600000000000
  message_count: 6
  relative_file_paths:
  - typed_stale_decision_0.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 1735689600000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 6
    topic_metadata:
      name: /interaction/events
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: wbt_msgs/msg/InteractionEvent
      type_description_hash: 
        RIHS01_4eb54a3de05fab310c9a95307b8cd02305fe04688ecfd04ee24678e987c43f1a
  version: 9
