"""Disturbance campaigns: many `fly` runs per target, mission and controller, and their results
(docs/campaign.md). config: the campaign file; sitl: the autopilot processes it starts; runner:
the flights; results: results.json and results.md."""
