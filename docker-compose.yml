# The cell as containers: the official Zenoh router, the simulated world, the five
# services and the recorder, each running the command the launcher runs (`vservo up`).
# The process graph is written once in vservo/launch/graph.py; this file writes it out
# for containers and tests/unit/test_process_graph.py checks the two agree (what a
# container may add: the router's host through VSERVO_CONNECT, /runs as its run dir,
# `--driver`). Swap the simulated drivers for a real robot by changing `--driver` of
# arm_driver, head_driver and image_server (and dropping `world`, the one sim-only node).
# Multicast does not cross the Docker bridge, so every client connects to the router.

x-vservo: &vservo
  build:
    context: .
    dockerfile: deploy/Dockerfile
  image: vservo:latest
  restart: unless-stopped
  depends_on: [router]
  environment:
    VSERVO_CONNECT: tcp/router:7447
    VSERVO_CELL: ${VSERVO_CELL:-sim}
    MUJOCO_GL: egl

services:
  router:
    image: eclipse/zenoh:1.10.2
    command: ["--cfg", "listen/endpoints:[\"tcp/0.0.0.0:7447\"]",
              "--cfg", "scouting/multicast/enabled:false"]
    ports: ["7447:7447"]
    restart: unless-stopped

  world:
    <<: *vservo
    command: ["python", "-m", "sim_robot.world", "--time-scale", "1"]

  image_server:
    <<: *vservo
    command: ["python", "-m", "services.image_server", "--driver", "sim", "--fps", "10"]

  features:
    <<: *vservo
    command: ["python", "-m", "services.features"]

  controller:
    <<: *vservo
    command: ["python", "-m", "services.controller", "--runs-dir", "/runs"]
    volumes: ["./runs:/runs"]

  arm_driver:
    <<: *vservo
    command: ["python", "-m", "services.arm_driver", "--driver", "sim"]

  head_driver:
    <<: *vservo
    command: ["python", "-m", "services.head_driver", "--driver", "sim"]

  recorder:
    <<: *vservo
    command: ["python", "-m", "vservo.launch.recorder", "--out", "/runs/recording.rrd"]
    volumes: ["./runs:/runs"]
