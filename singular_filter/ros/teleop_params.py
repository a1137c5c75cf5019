"""The scripted teleop node's parameters, through the same schema as the other nodes'."""

from __future__ import annotations

from singular_filter.ros.param_schema import (
    BOOL,
    by_name,
    DOUBLE,
    INTEGER,
    ParamRange,
    ParamSpec,
    STRING,
)
from singular_filter.tools.demo_scenario import DEFAULT_SCRIPT, SCRIPTS

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(
        'script',
        STRING,
        DEFAULT_SCRIPT,
        'Name of the twist script to play (singular_filter.tools.demo_scenario).',
        read_only=True,
        choices=tuple(SCRIPTS),
    ),
    ParamSpec(
        'rate_hz',
        DOUBLE,
        50.0,
        'Publication rate [Hz]. Default 50, like teleop_twist_joy repeating at the joystick rate.',
        ParamRange(1.0, 1000.0),
        read_only=True,
    ),
    ParamSpec(
        'loop',
        BOOL,
        False,
        'Restart the script when it ends instead of exiting.',
        read_only=True,
    ),
    ParamSpec(
        'speed_scale',
        DOUBLE,
        1.0,
        'Factor on every twist of the script [1].',
        ParamRange(0.0, 10.0),
        read_only=True,
    ),
    ParamSpec(
        'stamped',
        BOOL,
        False,
        'Publish geometry_msgs/TwistStamped instead of Twist.',
        read_only=True,
    ),
    ParamSpec(
        'frame_id',
        STRING,
        '',
        "header.frame_id of stamped twists (empty: the filter's base frame).",
        read_only=True,
    ),
    ParamSpec(
        'wait_for_subscribers',
        INTEGER,
        1,
        'Start the script clock only once cmd_vel has this many subscribers [1] (0: at '
        'once), so that no segment is lost to discovery.',
        ParamRange(0, 100),
        read_only=True,
    ),
    ParamSpec(
        'start_delay',
        DOUBLE,
        0.0,
        'Seconds to wait after start-up and the subscribers [s]; zero twists meanwhile.',
        ParamRange(0.0, 3600.0),
        read_only=True,
    ),
    ParamSpec(
        'time_scale',
        DOUBLE,
        1.0,
        'Playback speed [1]: 2 plays every segment in half its duration (the twists '
        'themselves are unchanged).',
        ParamRange(0.01, 100.0),
        read_only=True,
    ),
    ParamSpec(
        'zero_tail',
        DOUBLE,
        0.5,
        'Seconds of zero twists published after the script ends [s].',
        ParamRange(0.0, 60.0),
        read_only=True,
    ),
)

SPEC_BY_NAME: dict[str, ParamSpec] = by_name(SPECS)
