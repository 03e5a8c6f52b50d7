"""Missions: phase state machines with timeouts and failure reasons."""

from servo.mission.fetch import FailureReason, FetchConfig, FetchMission, FetchStatus, Phase

__all__ = ["FailureReason", "FetchConfig", "FetchMission", "FetchStatus", "Phase"]
