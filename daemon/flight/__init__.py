"""The parts :class:`daemon.core.FlightCore` is made of, each with one job and no I/O or clock of its own.

- :mod:`.intake`: navdata and vision into the estimators, and the drone's latest reported state;
- :mod:`.safety`: the timestamp rules that override every mode (navdata silent, battery low);
- :mod:`.operator`: the operator-flown modes — MANUAL sticks, SETPOINT, an EXTERNAL controller's velocities;
- :mod:`.autoland`: flying a landing planner's guidance (controllers, the view keeper, the climb feed-forward);
- :mod:`.oneshots`: take-off and land, each sent on one tick (land only once);
- :mod:`.log`: the mode, planner and safety transitions with their reasons.

``FlightCore`` owns the mode, the set-point and the one-shot commands and
decides, each tick, which of these parts flies.
"""
