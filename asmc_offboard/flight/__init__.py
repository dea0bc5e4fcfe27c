"""The offboard flight: the session (session.py: preflight, arming, the loop; stream.py: its
setpoint streams; handback.py: the hand-back), the pilot (pilot.py: the mission flown by the
controller; mission_flight.py: `fly_mission`), the thrust mapping, the rates level, the safety limits and the flight
log. Imports nothing of the analysis side."""
