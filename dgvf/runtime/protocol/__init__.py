"""What crosses the network: Zenoh keys, msgpack messages, and their structural validation.

Between agents only ``Coord`` travels: the sender's virtual coordinates w = (w1, ..., w_m), its
id, its incarnation and sequence number, and two times (about 50 bytes). Everything else
(``State``, ``Stats``; ``Inputs`` in a recorded run) is telemetry for the monitor and the
recorder and never feeds back into control; ``Pose`` is the target's position, ``Event`` the
launcher's record of an injected fault, ``Reconfigure`` a live change of the formation (the
commander's) and ``FleetConfig`` the latest one (the launcher's answer to a query, for
processes that start later).

Messages are msgpack arrays (msgspec structs with ``array_like``), versioned by their first
element. ``Validator`` checks what a message is: size, version, types, finiteness, lengths and
that the sender matches its key. Whether its values are believable (times, ranges, what the
sender could have reached) is dgvf.runtime.admission's job. Both return None for a bad message
and count why; neither raises into a control loop.

Incarnation: a random 32-bit number a process draws when it starts. Sequence numbers count the
messages of one incarnation from 0, so a restarted sender is told apart from a replay of its
old messages, and gaps are losses.
"""

from dgvf.runtime.protocol.histograms import (
    AGE_BINS,
    LATENCY_EDGES_MS,
    age_bin,
    age_quantile,
    empty_age_histogram,
    empty_histogram,
    histogram_quantile,
    latency_bin,
)
from dgvf.runtime.protocol.keys import Keys, new_incarnation
from dgvf.runtime.protocol.messages import (
    INPUT_COMMAND,
    INPUT_LEADER,
    INPUT_ROBOT_POSE,
    INPUT_SENSED,
    INPUT_TARGET,
    MAX_COORD_BYTES,
    MAX_COORDINATES,
    MAX_EPOCH_BYTES,
    MAX_EVENT_BYTES,
    MAX_OVERRIDE_CHARS,
    MAX_OVERRIDES,
    MAX_POSE_BYTES,
    MAX_RECONFIG_BYTES,
    MAX_SENSED,
    MAX_TELEMETRY_BYTES,
    VERSION,
    Command,
    Coord,
    Event,
    FleetConfig,
    Inputs,
    Leader,
    LinkStats,
    PlantStatus,
    Pose,
    Reconfigure,
    RobotPose,
    Sensed,
    State,
    Stats,
    TickInputs,
    encode,
    overrides_problem,
    signed_event,
)
from dgvf.runtime.protocol.validate import Validator

__all__ = [
    "AGE_BINS",
    "INPUT_COMMAND",
    "INPUT_LEADER",
    "INPUT_ROBOT_POSE",
    "INPUT_SENSED",
    "INPUT_TARGET",
    "LATENCY_EDGES_MS",
    "MAX_COORDINATES",
    "MAX_COORD_BYTES",
    "MAX_EPOCH_BYTES",
    "MAX_EVENT_BYTES",
    "MAX_OVERRIDES",
    "MAX_OVERRIDE_CHARS",
    "MAX_POSE_BYTES",
    "MAX_RECONFIG_BYTES",
    "MAX_SENSED",
    "MAX_TELEMETRY_BYTES",
    "VERSION",
    "Command",
    "Coord",
    "Event",
    "FleetConfig",
    "Inputs",
    "Keys",
    "Leader",
    "LinkStats",
    "PlantStatus",
    "Pose",
    "Reconfigure",
    "RobotPose",
    "Sensed",
    "State",
    "Stats",
    "TickInputs",
    "Validator",
    "age_bin",
    "age_quantile",
    "empty_age_histogram",
    "empty_histogram",
    "encode",
    "histogram_quantile",
    "latency_bin",
    "new_incarnation",
    "overrides_problem",
    "signed_event",
]
