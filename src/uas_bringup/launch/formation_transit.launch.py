"""`ros2 launch uas_bringup formation_transit.launch.py [duration:=S] [record:=true] [run_dir:=DIR]`.

The formation_transit scenario: airport.launch.py with scenario:=formation_transit (the other arguments pass
through). The agent node does not fly the formation yet (issue #22: the batch simulation does), so this run flies
the scenario's agents, area and fault without it.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource


def generate_launch_description() -> LaunchDescription:
    main = os.path.join(get_package_share_directory("uas_bringup"), "launch", "airport.launch.py")
    return LaunchDescription([IncludeLaunchDescription(PythonLaunchDescriptionSource(main),
                                                       launch_arguments={"scenario": "formation_transit"}.items())])
