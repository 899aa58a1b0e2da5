"""The built-in robot files (package data): one TOML file per robot, each
with its source in a comment. Listed by :func:`kinerr.robot.builtin_robot_names`."""
