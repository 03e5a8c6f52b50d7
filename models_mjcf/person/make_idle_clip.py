"""Regenerate idle_14_24.npz: the living room person's idle motion.

CMU motion capture clip 14_24 (traffic-direction gestures: standing, waving,
pointing, turning on the spot; CMU Graphics Lab, free for research and
commercial use), frames 100-600 at 25 fps (20 s), mapped onto dm_control's
humanoid_CMU by envs.motion.load_clip and stored as float32 joint positions.

    python models_mjcf/person/make_idle_clip.py path/to/cmu_mocap/14_24.amc
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def main(amc: str) -> None:
    from dm_control import mujoco as dm_mujoco
    from dm_control.suite import common

    from envs.motion import load_clip

    physics = dm_mujoco.Physics.from_xml_string(
        common.read_model("humanoid_CMU.xml"), common.ASSETS
    )
    clip = load_clip(amc, physics, fps=25.0).stretch(100, 500)
    out = Path(__file__).with_name("idle_14_24.npz")
    np.savez_compressed(out, qpos=clip.qpos.astype(np.float32), fps=np.float32(clip.fps))
    print(f"wrote {out}: {clip.n_frames} frames at {clip.fps:g} fps")


if __name__ == "__main__":
    main(sys.argv[1])
