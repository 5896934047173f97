"""The benches: code that runs SLAM jobs to measure them (``fastmap bench``, ``benchmarks/``).

``benchmark`` (seconds per iteration, cells per second, memory), ``accuracy`` (the accuracy
suite, its table and one line per target), ``truth_map`` (the readings written at the true
path: what the sensors and the map model can show at best), ``likelihood_profile`` (the
readings scored around the true path: where the model pulls a particle), ``dpslam_reference``
(the original DP-SLAM's loop5 trajectories, beside it as CSV, as a yardstick).
"""
