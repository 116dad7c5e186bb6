# ros2 run ship_motion_predictor player --ros-args --params-file config/player.yaml \
#   -p bag_file:=bags/FILE.mcap
player:
  ros__parameters:
    bag_file: ""                    # required: the .mcap to play
    rate: 1.0
    start_offset_s: 0.0
    loop: false
    # topics: [/wave_height]        # unset = every topic in the bag
    # remap: ["/wave_height:=/probe/eta"]
    topic_regex: ""
    exclude_regex: ""
    publish_clock: true             # /clock with bag time, for nodes on use_sim_time
    clock_frequency_hz: 100.0
    start_delay_s: 0.0
    wait_for_subscribers: 0         # wait for this many subscriptions per topic first
    wait_timeout_s: 10.0
    qos_depth: 100
    linger_s: 2.0
