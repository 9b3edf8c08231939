"""`ros2 launch uas_bringup busy_airport.launch.py [duration:=S] [record:=true] [run_dir:=DIR]`.

The busy_airport scenario: airport.launch.py with scenario:=busy_airport (the other arguments pass through).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource


def generate_launch_description() -> LaunchDescription:
    main = os.path.join(get_package_share_directory("uas_bringup"), "launch", "airport.launch.py")
    return LaunchDescription([IncludeLaunchDescription(PythonLaunchDescriptionSource(main),
                                                       launch_arguments={"scenario": "busy_airport"}.items())])
