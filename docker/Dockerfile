# syntax=docker/dockerfile:1
# The UAS coordination stack on ROS 2 Jazzy (Ubuntu 24.04). Build from the repository root:
#   docker build -f docker/Dockerfile -t uas-stack:jazzy .
# Every node is then `ros2 run <package> <executable>` (see docker/compose.yaml and docker/README.md).
FROM ros:jazzy-ros-base-noble

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# The scientific stack from Ubuntu (built for the image's Python 3.12; the ROS packages use the same ones).
# Versions follow the pinned base image tag and noble-updates; see docker/README.md on pinning.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        python3-colcon-common-extensions \
        python3-matplotlib \
        python3-numpy \
        python3-pip \
        python3-pyproj \
        python3-scipy \
        python3-shapely \
        python3-sympy \
        python3-yaml \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /ws

# What Ubuntu does not package, at the versions pinned in requirements/python.txt (the ROS wheels of
# requirements/ros-jazzy.txt are not needed: the image is a real ROS install).
COPY requirements/python.txt requirements/python.txt
RUN grep -E '^(foxglove-sdk|mcap|mcap-ros2-support|pymavlink)==' requirements/python.txt > /tmp/pip.txt \
    && pip3 install --no-cache-dir --break-system-packages -r /tmp/pip.txt \
    && rm /tmp/pip.txt

COPY src/ src/
RUN source /opt/ros/jazzy/setup.bash \
    && colcon build --merge-install --event-handlers console_direct- \
    && rm -rf build log

COPY docker/entrypoint.sh docker/write_params.py /ws/docker/

# Inside a container the default stays on loopback; compose.yaml switches to SUBNET on its private network.
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    RMW_IMPLEMENTATION=rmw_fastrtps_cpp \
    FASTRTPS_DEFAULT_PROFILES_FILE=/ws/install/share/uas_sim/config/fastdds.xml \
    PYTHONUNBUFFERED=1

ENTRYPOINT ["/ws/docker/entrypoint.sh"]
CMD ["ros2", "pkg", "executables", "uas_sim"]
