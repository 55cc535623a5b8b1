# Recorder parameters for the glider node graph (namespace /glider, simulated time): every
# topic under the namespace plus /clock, and the start-up handshake with the simulator (add
# recorder/ready to its lockstep.ready_topics so that the first step is recorded).
# Use: ros2 run glider_bag recorder --ros-args -r __ns:=/glider --params-file <this file>
/**/recorder:
  ros__parameters:
    use_sim_time: true
    topics: ["*", "/clock"]       # relative: under the node namespace; fnmatch patterns
    exclude: ["/rosout", "/parameter_events"]
    output_dir: "."               # the demo passes its --out folder
    file_name: ""                 # empty: <prefix>_<YYYYmmdd-HHMMSS>.mcap
    prefix: glider
    overwrite: false              # an existing file is kept; the bag goes to name-2.mcap
    compression: zstd             # zstd | lz4 | none
    chunk_size: 1048576           # [bytes] uncompressed
    flush_period: 1.0             # [s wall] the chunk in progress is written at least this often
    min_free_space: 50000000      # [bytes] below this much free disk the bag is finalized and
                                  # recording stops (losses reported); 0: until a write fails
    split:
      max_size: 0                 # [bytes] 0: one file
      max_duration: 0.0           # [s of log time] 0: one file
    qos:
      depth: 10000                # history of the recording subscriptions (bursts)
    discovery_period: 0.1         # [s wall]
    drain_timeout: 1.0            # [s wall] at shutdown, for messages still queued
    ready:
      topic: recorder/ready       # announced once every topic below is recorded
      wait_for: [/clock, sensors/pitch, sensors/moving_mass, sensors/ballast, sensors/depth,
                 truth/state, estimate/state, estimate/velocity, control/command,
                 control/glide_path, diagnostics]
