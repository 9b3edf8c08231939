"""`ros2 launch uas_bringup large_area.launch.py [duration:=S] [record:=true] [run_dir:=DIR]`.

The large_area scenario: airport.launch.py with scenario:=large_area (the other arguments pass through).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource


def generate_launch_description() -> LaunchDescription:
    main = os.path.join(get_package_share_directory("uas_bringup"), "launch", "airport.launch.py")
    return LaunchDescription([IncludeLaunchDescription(PythonLaunchDescriptionSource(main),
                                                       launch_arguments={"scenario": "large_area"}.items())])
