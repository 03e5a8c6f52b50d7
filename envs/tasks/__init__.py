"""Tasks: scene generation from a seed, and success judged from ground truth."""

from envs.tasks.fetch import FetchJudge, FetchTaskConfig, fetch_scene

__all__ = ["FetchJudge", "FetchTaskConfig", "fetch_scene"]
