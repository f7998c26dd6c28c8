# Source this after tools/setup.sh: the venv, ROS 2 Jazzy and the SimDAT-AV workspace.
# shellcheck shell=bash
_simdat_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
set +u
if [ -d /opt/ros/jazzy ]; then
  # shellcheck disable=SC1091
  . /opt/ros/jazzy/setup.bash
else
  export AMENT_PREFIX_PATH="$_simdat_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
fi
# shellcheck disable=SC1091
. "$_simdat_root/.venv/bin/activate"
# shellcheck disable=SC1091
. "$_simdat_root/ros_ws/install/setup.sh"
unset _simdat_root
