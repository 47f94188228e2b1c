"""The FC's MAVLink microservices, one module each (the framework: base.py). The router offers
every GCS message to the services that declare it; adding one is its module and a line here.
The order is the order of their ticks and of their parameter updates."""
from .commands import Commands
from .failsafe import Failsafes
from .missions import Missions
from .offboard import OffboardSetpoints
from .param_protocol import Params
from .signing_setup import Signing
from .status import Status
from .streams import Streams
from .flight_telemetry import Telemetry
from .timesync import Time

SERVICES = [Status, Time, Params, Missions, Commands, Streams, Telemetry, OffboardSetpoints, Signing,
            Failsafes]
