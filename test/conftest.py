"""Suite-wide test settings.

Hypothesis runs derandomised (the same examples on every run), so that CI results are
reproducible; ``HYPOTHESIS_PROFILE=explore`` searches with fresh random examples instead.

DDS traffic stays on this machine's loopback for every process the suite starts (in process or
as subprocesses, which inherit the environment): ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, as
ROS 2 keeps discovery on the host, and the lo interface through ``CYCLONEDDS_URI`` (Cyclone would
otherwise advertise the machine's network address; the same URI lets plain Cyclone DDS readers
in the tests discover the nodes). Tests give each process a ROS_DOMAIN_ID.

SIGINT and SIGQUIT are handled again if the suite inherited them ignored (started in the
background by a non-interactive shell): every child would inherit that too, and bash cannot trap
a signal ignored at its start, so ``run_nodes.sh`` would not stop its nodes on SIGINT (seen: a
test killed the script after 60 s and its nodes ran on).
"""

import os
import signal

from hypothesis import HealthCheck, settings

# = collidability_ros.runtime.dds.discovery.LOOPBACK_CONFIG (written out: importing the package
# here would load the ROS runtime for every test; test/runtime/test_discovery.py checks it)
LOOPBACK_CONFIG = (
    '<CycloneDDS><Domain><General><Interfaces><NetworkInterface address="127.0.0.1"/>'
    '</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>'
    '<ParticipantIndex>auto</ParticipantIndex>'
    '<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex><Peers><Peer address="localhost"/>'
    '</Peers></Discovery></Domain></CycloneDDS>'
)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)
if not os.environ.get('CYCLONEDDS_URI'):
    os.environ['CYCLONEDDS_URI'] = LOOPBACK_CONFIG
# A handler of ours is reset to the default in a child at exec; SIG_IGN would be kept.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
if signal.getsignal(signal.SIGQUIT) is signal.SIG_IGN:
    signal.signal(signal.SIGQUIT, signal.SIG_DFL)

settings.register_profile(
    'repeatable', derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile('explore', deadline=None)
settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'repeatable'))
