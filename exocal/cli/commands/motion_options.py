"""Command-line options that `exocal drive-poses` and `exocal capture` share: robot link, motion, sim."""

from __future__ import annotations

from typing import Annotated

import typer

ROBOT, MOTION, SIM, CAMERA, OUTPUT = "Robot link", "Motion", "Simulated robot", "Camera", "Output"

Auto = Annotated[
    bool,
    typer.Option("--auto", help="Run all poses without asking (else Enter/b/q at each pose).", rich_help_panel=MOTION),
]
Duration = Annotated[
    float, typer.Option("--duration", help="Minimum duration of each move [s].", rich_help_panel=MOTION)
]
MaxVel = Annotated[
    float,
    typer.Option(
        "--max-velocity", help="Joint speed limit [rad/s]; moves last longer to respect it.", rich_help_panel=MOTION
    ),
]
Rate = Annotated[float, typer.Option("--rate", help="Command rate [Hz] (>= 50).", rich_help_panel=MOTION)]
StateTimeout = Annotated[
    float,
    typer.Option("--state-timeout", help="Wait this long for the first joint state [s].", rich_help_panel=ROBOT),
]
SettleTol = Annotated[
    float,
    typer.Option("--settle-tol", help="A pose is reached within this joint error [rad].", rich_help_panel=MOTION),
]
SettleTimeout = Annotated[
    float, typer.Option("--settle-timeout", help="Give up settling after this long [s].", rich_help_panel=MOTION)
]
Sim = Annotated[
    bool,
    typer.Option("--sim", help="Drive a simulated robot in-process (no hardware needed).", rich_help_panel=SIM),
]
SimLag = Annotated[
    float, typer.Option("--sim-lag", help="Time constant of the simulated follower [s].", rich_help_panel=SIM)
]
TimeScale = Annotated[
    float,
    typer.Option(
        "--time-scale",
        help="[--sim] Run the simulated robot this many times faster than real time (a quick rehearsal).",
        rich_help_panel=SIM,
    ),
]
Host = Annotated[str, typer.Option("--host", help="rosbridge host.", rich_help_panel=ROBOT)]
Port = Annotated[int, typer.Option("--port", help="rosbridge port.", rich_help_panel=ROBOT)]
Timeout = Annotated[float, typer.Option("--timeout", help="rosbridge connect timeout [s].", rich_help_panel=ROBOT)]
StateTopic = Annotated[
    str, typer.Option("--state-topic", help="Measured sensor_msgs/JointState topic.", rich_help_panel=ROBOT)
]
CommandTopic = Annotated[
    str, typer.Option("--command-topic", help="Command sensor_msgs/JointState topic.", rich_help_panel=ROBOT)
]
Namespace = Annotated[
    str, typer.Option("--namespace", help="Prefix for both topics, e.g. /left.", rich_help_panel=ROBOT)
]
JointNames = Annotated[
    str | None,
    typer.Option("--joint-names", help="panda | fr3 | comma list (default: the robot model's).", rich_help_panel=ROBOT),
]
Robot = Annotated[
    str | None,
    typer.Option("--robot", help="Robot model: panda | fr3 (default: the pose list's).", rich_help_panel=ROBOT),
]
StaleS = Annotated[
    float,
    typer.Option("--stale-s", help="Stop when no joint state arrived for this long [s].", rich_help_panel=ROBOT),
]
