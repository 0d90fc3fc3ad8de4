# harness_learning on Debian 12 with Debian's own ROS 1 packages.
# Build from the repository root:  docker build -f docker/Dockerfile -t harness_learning .
# Run next to franka_ros on the lab machine (same ROS master, host network):
#   docker run --rm -it --network host -e ROS_MASTER_URI=http://localhost:11311 harness_learning \
#     bash -lc 'source scripts/env.sh && roslaunch harness_learning learn.launch sim:=false task:=spc1'
FROM debian:12

ENV DEBIAN_FRONTEND=noninteractive LANG=C.UTF-8
RUN apt-get update -qq && apt-get install -y -qq --no-install-recommends \
      ca-certificates git make sudo && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/harness_learning
COPY . .
# The same install-and-build step as `make setup`: Debian packages, .venv, pinned pip, catkin_make.
RUN bash scripts/setup.sh && rm -rf /var/lib/apt/lists/*

CMD ["bash", "-lc", "source scripts/env.sh && exec bash"]
