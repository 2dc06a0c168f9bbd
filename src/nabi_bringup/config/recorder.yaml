# Parameters of nabi_bringup's recorder in `scripts/nabi sim --record DIR` and
# `scripts/nabi record` (declared, described and range-checked in nabi_bringup/recorder.py:
# Recorder.PARAMS). `--record DIR` sets output_dir.
/**:
  ros__parameters:
    topics: []                 # empty: every topic of the graph, discovered periodically
    include_hidden: false      # hidden topics (a name part starting with '_')
    discovery_period_s: 0.5    # how often the graph is searched for new topics at first [s]
    discovery_max_period_s: 8.0  # doubling after each search that finds nothing new, up to [s]
    queue_depth: 10000         # per-subscription queue: 10 s at 1 kHz [messages]
    chunk_size_bytes: 1048576  # uncompressed MCAP chunk before zstd [bytes]
    drain_s: 2.0               # on stop, drain at most this long: until the simulator's last messages are held [s]
