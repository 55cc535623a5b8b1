"""A guard against a Fast DDS 2.14 defect that can hang a process's last node teardown.

rmw_fastrtps destroys a context's DDS participant with its last node, and first clears the
participant's listener: ``DomainParticipant::set_listener(nullptr)``, which waits, with no
time limit, until no discovery callback is running. In the Fast DDS 2.14.5 of the ROS 2
Jazzy wheels that wait has a deadline of "never" on the steady clock, converted to the
system clock for ``pthread_cond_timedwait``: the sum overflows to a negative time whose
nanoseconds are negative too, so every wait fails at once (EINVAL) without releasing the
listener's mutex, and the call loops holding it. A discovery callback running at that
moment (a peer removing its endpoints: every node of a graph stopping together) needs that
mutex once more to finish, and never gets it: the process spins for ever, deaf to signals,
and only SIGKILL ends it. The steady-clock deadline came with "Improve resilience
against clock adjustments" (#5018, backported to 2.14.5); the spin is reported as
eProsima/Fast-DDS#6513, open, with no release that fixes it.

:func:`detach_participant_listener` makes the same call first, with a finite timeout, for
which the wait is a real one: the running callback finishes, the listener is cleared, and
rmw's own call later returns at once. The names it uses are exported by rcl,
rmw_fastrtps_cpp and Fast DDS (``rcl_node_get_rmw_handle``,
``rmw_fastrtps_cpp::get_domain_participant``, ``DomainParticipant::set_listener``); it only
looks them up in libraries this process already has loaded, and does nothing under another
RMW or Fast DDS ABI.
"""

import ctypes
import os
from typing import Optional

#: The RMW implementation this guards.
RMW = 'rmw_fastrtps_cpp'
#: Shared objects (by soname) the names are looked up in; only if already loaded.
RCL_LIB, RMW_LIB, FASTDDS_LIB = 'librcl.so', 'librmw_fastrtps_cpp.so', 'libfastrtps.so.2.14'
#: ``rmw_fastrtps_cpp::get_domain_participant(rmw_node_t *)``.
GET_PARTICIPANT = '_ZN16rmw_fastrtps_cpp22get_domain_participantEP10rmw_node_s'
#: ``eprosima::fastdds::dds::DomainParticipant::set_listener(DomainParticipantListener *,
#: std::chrono::seconds)``: ``this``, the listener and the timeout in registers; returns a
#: ``ReturnCode_t`` (a 32-bit code, 0 is RETCODE_OK).
SET_LISTENER = ('_ZN8eprosima7fastdds3dds17DomainParticipant12set_listenerEPNS1_25Domain'
                'ParticipantListenerENSt6chrono8durationIlSt5ratioILl1ELl1EEEE')
#: How long [s] :func:`detach_participant_listener` waits, by default, for a running
#: discovery callback to finish.
DETACH_TIMEOUT = 2

_functions = None


def _resident(soname: str):
    """The already loaded shared object ``soname`` (never loads one), or None."""
    try:
        return ctypes.CDLL(soname, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
    except OSError:
        return None


def _lookup():
    """``(rcl_node_get_rmw_handle, get_domain_participant, set_listener)`` as ctypes
    functions, or None when a library or a name is not there."""
    global _functions
    if _functions is None:
        found = ()
        libs = [_resident(name) for name in (RCL_LIB, RMW_LIB, FASTDDS_LIB)]
        if all(lib is not None for lib in libs):
            try:
                get_rmw = libs[0].rcl_node_get_rmw_handle
                get_participant = getattr(libs[1], GET_PARTICIPANT)
                set_listener = getattr(libs[2], SET_LISTENER)
            except AttributeError:
                pass
            else:
                get_rmw.argtypes, get_rmw.restype = [ctypes.c_void_p], ctypes.c_void_p
                get_participant.argtypes = [ctypes.c_void_p]
                get_participant.restype = ctypes.c_void_p
                set_listener.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int64]
                set_listener.restype = ctypes.c_uint32
                found = (get_rmw, get_participant, set_listener)
        _functions = found
    return _functions or None


def detach_participant_listener(node, timeout: int = DETACH_TIMEOUT) -> Optional[bool]:
    """Clear the discovery listener of ``node``'s DDS participant, waiting at most
    ``timeout`` [s] for a discovery callback that is running to finish.

    Call it once the process is done with the ROS graph, just before its nodes are
    destroyed: from then on the participant no longer reports discovery (graph queries are
    stale). The participant is shared by every node of ``node``'s context.

    Parameters
    ----------
    node : rclpy.node.Node
        A node that has not been destroyed.
    timeout : int
        Longest wait [s] (whole seconds, at least 1).

    Returns
    -------
    bool or None
        True when the listener was cleared, False when a callback was still running after
        ``timeout`` (rmw's own call may then hang as before), None when this does not apply
        (another RMW, libraries or names not found, the node already destroyed).
    """
    from rclpy.utilities import get_rmw_implementation_identifier
    if get_rmw_implementation_identifier() != RMW:
        return None
    functions = _lookup()
    if functions is None:
        return None
    get_rmw, get_participant, set_listener = functions
    try:
        handle = node.handle
        with handle:                        # kept alive while its pointer is used
            rmw_node = get_rmw(handle.pointer)
            participant = get_participant(rmw_node) if rmw_node else None
            if not participant:
                return None
            return set_listener(participant, None, max(1, int(timeout))) == 0
    except Exception:                       # an invalid handle: the node is gone
        return None
