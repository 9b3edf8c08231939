# The UAS coordination stack as containers: one service per node type, agents as uav0..uav4 (the default
# scenario's five agents; add a uavN block per further agent). Run from the repository root:
#   docker compose -f docker/compose.yaml up --build        (Ctrl-C / `down` stops; the recorder closes the file)
# All services share one DDS domain (ROS_DOMAIN_ID) on the private `dds` network: SUBNET discovery is safe there
# because that bridge network holds only these containers. Parameters come from one params file written from the
# scenario (SCENARIO, default: the packaged default) by the `params` service, exactly as uas-launch writes it.

name: uas-stack

x-node: &node
  image: uas-stack:jazzy
  pull_policy: never          # built once by the `params` service (docker compose build)
  environment:
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-42}
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
    RMW_IMPLEMENTATION: rmw_fastrtps_cpp
  volumes:
    - ../runs/compose:/run/uas     # params.yaml and recording.mcap, on the host
  networks: [dds]
  stop_signal: SIGINT
  depends_on:
    params:
      condition: service_completed_successfully

services:
  params:
    image: uas-stack:jazzy
    build:
      context: ..
      dockerfile: docker/Dockerfile
    command: [python3, /ws/docker/write_params.py, "${SCENARIO:-}", /run/uas/params.yaml]
    volumes:
      - ../runs/compose:/run/uas     # params.yaml and recording.mcap, on the host
    network_mode: none

  recorder:
    <<: *node
    command: [ros2, run, uas_sim, recorder_node, --ros-args, -r, __node:=recorder,
              --params-file, /run/uas/params.yaml]
    stop_grace_period: 20s

  traffic:
    <<: *node
    command: [ros2, run, uas_sim, traffic_node, --ros-args, -r, __ns:=/traffic, -r, __node:=traffic,
              --params-file, /run/uas/params.yaml]

  planner:
    <<: *node
    command: [ros2, run, uas_planner, planner_node, --ros-args, -r, __ns:=/planner, -r, __node:=planner,
              --params-file, /run/uas/params.yaml]

  reach:
    <<: *node
    command: [ros2, run, uas_reach, reach_node, --ros-args, -r, __ns:=/reach, -r, __node:=reach,
              --params-file, /run/uas/params.yaml]

  uav0:
    <<: *node
    command: [ros2, run, uas_controller, agent_node, --ros-args, -r, __ns:=/uav0, -r, __node:=agent,
              --params-file, /run/uas/params.yaml]
  uav1:
    <<: *node
    command: [ros2, run, uas_controller, agent_node, --ros-args, -r, __ns:=/uav1, -r, __node:=agent,
              --params-file, /run/uas/params.yaml]
  uav2:
    <<: *node
    command: [ros2, run, uas_controller, agent_node, --ros-args, -r, __ns:=/uav2, -r, __node:=agent,
              --params-file, /run/uas/params.yaml]
  uav3:
    <<: *node
    command: [ros2, run, uas_controller, agent_node, --ros-args, -r, __ns:=/uav3, -r, __node:=agent,
              --params-file, /run/uas/params.yaml]
  uav4:
    <<: *node
    command: [ros2, run, uas_controller, agent_node, --ros-args, -r, __ns:=/uav4, -r, __node:=agent,
              --params-file, /run/uas/params.yaml]

  clock:
    <<: *node
    command: [ros2, run, uas_sim, clock_node, --ros-args, -r, __node:=clock,
              --params-file, /run/uas/params.yaml]
    depends_on:
      params:
        condition: service_completed_successfully
      recorder: {condition: service_started}
      traffic: {condition: service_started}
      planner: {condition: service_started}
      reach: {condition: service_started}
      uav0: {condition: service_started}
      uav1: {condition: service_started}
      uav2: {condition: service_started}
      uav3: {condition: service_started}
      uav4: {condition: service_started}

networks:
  dds:
    driver: bridge
    internal: true
