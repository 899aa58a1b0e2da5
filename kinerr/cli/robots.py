"""``kinerr robots``: list the built-in robots."""

from __future__ import annotations

from kinerr.output import robots_table
from kinerr.robot import builtin_robot_names, load_robot


def register(sub) -> None:
    parser = sub.add_parser("robots", help="list the built-in robots")
    parser.set_defaults(func=run)


def run(args) -> int:
    rows = []
    for name in builtin_robot_names():
        robot = load_robot(name)
        types = "".join("R" if revolute else "P" for revolute in robot.joint_is_revolute())
        rows.append((name, robot.title, robot.n, types))
    print(robots_table(rows))
    return 0
