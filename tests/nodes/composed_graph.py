"""The lockstep graph's simulator, observer, controller and monitor composed in one
process (glider_ros.node_tools.spin with several node classes: one executor, the messages
stay in the process), for the long-run test. Parameters as for any process: ``--ros-args
--params-file ...`` (each file's ``/**/<node>`` sections reach their node)."""

import sys

from glider_control.controller_node import ControllerNode
from glider_estimator.observer_node import ObserverNode
from glider_ros.node_tools import spin
from glider_sim.monitor_node import MonitorNode
from glider_sim.simulator_node import SimulatorNode

if __name__ == '__main__':
    sys.exit(spin([SimulatorNode, ObserverNode, ControllerNode, MonitorNode]))
