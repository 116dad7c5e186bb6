# ros2 run ship_motion_predictor recorder --ros-args --params-file config/recorder.yaml
# Files: <output_dir>/<file_prefix>_<YYYY_MM_DD-HH_MM_SS>.mcap (rosbag2-compatible MCAP).
recorder:
  ros__parameters:
    output_dir: recordings          # created if missing
    file_prefix: ship_motion
    output_file: ""                 # exact path of the first file instead (later: _<n>.mcap)
    # topics: [/wave_height, /pitch_prediction]   # unset = every topic of the graph
    topic_regex: ""                 # re.search; combined with topics (either selects)
    exclude_regex: ""               # e.g. "^/(rosout|parameter_events)$"
    include_hidden_topics: false
    chunk_duration_s: 1.0           # at most this much is lost on SIGKILL / power loss
    chunk_size_bytes: 1048576
    compression: zstd               # zstd | none
    fsync: true                     # fsync every chunk
    max_file_size_bytes: 0          # rotate before a file exceeds this; 0 = never
    max_file_duration_s: 0.0        # rotate after this much recorded time; 0 = never
    discovery_period_s: 1.0
    qos_depth: 1000
    diagnostics_period_s: 1.0
