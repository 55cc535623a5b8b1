# Source me (bash or zsh), from any directory:   source scripts/env.sh
#
# Gives this shell the project's environment: the .venv activated (Python 3.11 with the
# ROS 2 Jazzy wheels, colcon, pytest, ...) and the built workspace ros_ws/install sourced,
# so rclpy, glider_msgs and every workspace package import, and `ros2 run`-style
# executables are found through the ament index (AMENT_PREFIX_PATH). Run
# ./scripts/setup.sh first (test.sh and demo.sh do that for you).
#
# What it sets, in this order:
#   .venv/bin/activate                 VIRTUAL_ENV, PATH
#   ros_ws/install/setup.bash          chains .venv/local_setup.bash (written by setup.sh:
#                                      LD_LIBRARY_PATH for the wheels' libraries,
#                                      AMENT_PREFIX_PATH, RMW_IMPLEMENTATION=rmw_fastrtps_cpp,
#                                      ROS_DISTRO=jazzy), then adds the workspace packages
#                                      to AMENT_PREFIX_PATH, PYTHONPATH, LD_LIBRARY_PATH
#   GLIDER_ROOT                        the repository root
#   OPENBLAS_NUM_THREADS=1             unless already set: the models' matrices are tiny
#   FASTRTPS_DEFAULT_PROFILES_FILE     unless already set: the Fast DDS timing of
#                                      glider_bringup's config/fastdds.xml

if [ -n "${BASH_VERSION:-}" ]; then
    _glider_env_file="${BASH_SOURCE[0]}"
elif [ -n "${ZSH_VERSION:-}" ]; then
    # shellcheck disable=SC2296
    _glider_env_file="${(%):-%x}"
else
    _glider_env_file=""
fi

if [ -z "$_glider_env_file" ]; then
    echo "env.sh: unsupported shell: source it from bash or zsh" >&2
    unset _glider_env_file
    return 1 2>/dev/null || exit 1
fi

_glider_root="$(cd "$(dirname "$_glider_env_file")/.." && pwd)"
unset _glider_env_file

if [ ! -x "$_glider_root/.venv/bin/python" ] || [ ! -f "$_glider_root/.venv/local_setup.sh" ]; then
    echo "env.sh: no Python environment at $_glider_root/.venv: run $_glider_root/scripts/setup.sh first" >&2
    unset _glider_root
    return 1 2>/dev/null || exit 1
fi
if [ ! -f "$_glider_root/ros_ws/install/setup.bash" ]; then
    echo "env.sh: workspace not built ($_glider_root/ros_ws/install): run $_glider_root/scripts/setup.sh first" >&2
    unset _glider_root
    return 1 2>/dev/null || exit 1
fi

# The colcon and venv scripts are not written for `set -u`; relax it while sourcing them.
case "$-" in *u*) _glider_nounset=1; set +u ;; *) _glider_nounset=0 ;; esac

# shellcheck source=/dev/null
. "$_glider_root/.venv/bin/activate"
if [ -n "${ZSH_VERSION:-}" ]; then
    # shellcheck source=/dev/null
    . "$_glider_root/ros_ws/install/setup.zsh"
else
    # shellcheck source=/dev/null
    . "$_glider_root/ros_ws/install/setup.bash"
fi

[ "$_glider_nounset" = 1 ] && set -u
export GLIDER_ROOT="$_glider_root"
# Small matrices everywhere: OpenBLAS threads only contend on 2 cores (see README).
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
# Fast DDS timing for the nodes started from this shell (`ros2 run`-style), unless the shell
# has a profiles file of its own: 100 ms heartbeats, quick participant announcements
# (ros_ws/src/glider_bringup/config/fastdds.xml says why).
_glider_dds="$_glider_root/ros_ws/install/glider_bringup/share/glider_bringup/config/fastdds.xml"
if [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ] && [ -f "$_glider_dds" ]; then
    export FASTRTPS_DEFAULT_PROFILES_FILE="$_glider_dds"
fi
unset _glider_root _glider_nounset _glider_dds
