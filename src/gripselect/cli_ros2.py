"""``gripselect ros2 …``: the ROS 2 planning node (the extra ``gripselect[ros2]``).

Registered on the main app by :func:`register`; rclpy is imported only when a command
runs, so ``gripselect --help`` works without ROS 2.
"""

from __future__ import annotations

from typing import List, Optional

import typer

__all__ = ["ros2_app", "register"]


ros2_app = typer.Typer(no_args_is_help=True, help="ROS 2: a planning node (pip install 'gripselect[ros2]').")


@ros2_app.command("node")
def node(
    part: str = typer.Option("", "--part", help="Initial value of the parameter part (a part file)."),
    gripper: str = typer.Option("", "--gripper", "-g", help="Initial gripper parameter: a built-in name or a device file."),
    vise: str = typer.Option("", "--vise", "-v", help="Initial vise parameter: a built-in name or a device file."),
    setup: str = typer.Option("", "--setup", help="Initial setup parameter: a cell file."),
    rest_on: str = typer.Option("", "--rest-on", help="Initial rest_on parameter: a face (f4), a direction (-z) or auto."),
    expose: List[str] = typer.Option([], "--expose", help="Initial expose parameter: an entity the vise leaves free; repeat for more."),
    scoring: str = typer.Option("default", "--scoring", help="Initial scoring parameter: default, robust or seed."),
    frame_id: str = typer.Option("world", "--frame-id", help="Initial frame_id parameter: the planning frame."),
    name: str = typer.Option("gripselect", "--name", help="The node's name (its service is /NAME/plan)."),
    ros_args: Optional[List[str]] = typer.Argument(None, help="Arguments for rclpy after --, e.g. -- --ros-args -p part:=p.step"),
) -> None:
    """Run the planning node: service ~/plan (std_srvs/Trigger); topics ~/grasps, ~/markers, ~/plan (transient local)."""
    from .errors import GripselectError
    from .ros2.node import NodeSettings, run_node

    settings = NodeSettings(part=part, gripper=gripper, vise=vise, setup=setup, rest_on=rest_on, expose=tuple(expose),
                            scoring=scoring, frame_id=frame_id)
    try:
        run_node(settings, name=name, args=["gripselect"] + list(ros_args or []))
    except GripselectError as exc:
        import sys

        sys.stderr.write(f"error: {exc}\n")
        raise typer.Exit(2)


def register(app: typer.Typer) -> None:
    """Add ``gripselect ros2 …`` to the main command line."""
    app.add_typer(ros2_app, name="ros2")
