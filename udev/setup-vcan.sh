#!/bin/sh
# Create a virtual SocketCAN interface for the simulator and the SocketCAN tests
# (needs root and a kernel with the vcan module; this project's CI machines have none,
# and the SocketCAN tests skip there, saying so).
#   sudo udev/setup-vcan.sh [vcan0]
set -eu
name="${1:-vcan0}"
# the vcan driver: a CAN interface with no wire, frames loop back to every socket
modprobe vcan
# create the interface unless it exists already
ip link show "$name" >/dev/null 2>&1 || ip link add dev "$name" type vcan
# a 1000-frame transmit queue: the default 10 overflows at 2 x 1 kHz plus setpoints
ip link set "$name" txqueuelen 1000
ip link set up "$name"
echo "$name is up: baldwin sim --transport socketcan --channel $name"
