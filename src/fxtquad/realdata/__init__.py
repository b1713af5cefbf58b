"""Real flights: NanoBench logs read into SI arrays (docs/validation.md).

:func:`read_flight` and :func:`read_directory` read the logs (the rows that are not real
found and cut, malformed files refused in one line); the identified vehicle and
``fxtquad validate`` build on them.
"""

from .reader import (BATTERY_FLOOR, G_LOG, PWM_MAX, REQUIRED, STREAMS, RealFlight, Refusal, controller_hint,
                     find_cuts, flight_files, flight_stem, read_directory, read_flight, shipped_data)

__all__ = ["BATTERY_FLOOR", "G_LOG", "PWM_MAX", "REQUIRED", "STREAMS", "RealFlight", "Refusal", "controller_hint",
           "find_cuts", "flight_files", "flight_stem", "read_directory", "read_flight", "shipped_data"]
