"""The flight daemon's parts, each owning one stream; :class:`daemon.runtime.FlightDaemon` wires them together.

- :mod:`.navdata`: every navdata packet → ``FlightCore`` and the recording;
- :mod:`.link`: the driver's link-lost / link-restored events → the event log;
- :mod:`.video`: every decoded frame → the vision worker's slot, the recording, the raw console picture;
- :mod:`.vision`: the vision worker, its results → ``FlightCore``, its restarts and pipeline switches;
- :mod:`.control`: ``FlightCore.tick`` → PCMD / take-off / land / emergency on the driver;
- :mod:`.gamepad_input`: gamepad buttons → the daemon's commands, sticks → the control loop;
- :mod:`.truth`: the simulator's ground truth, for the console overlay and the recording only;
- :mod:`.telemetry` and :mod:`.snapshot`: the state the console and external controllers see;
- :mod:`.recording`: the flight recorder and what each stream writes to it;
- :mod:`.events`: the runtime's own transitions beside the core's;
- :mod:`.tasks`: the coroutines' supervisor (a crashed loop is reported and restarted);
- :mod:`.shutdown`: landing a flying drone before the process exits.

Components get the parts they need in their constructor and nothing else, so
each can be read (and tested) on its own.
"""
