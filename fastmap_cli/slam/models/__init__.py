"""The sensor and motion models: ray traversal, the DP-SLAM observation model, IR / sonar /
laser readings to beam tables, omni-wheel and odometry motion."""
