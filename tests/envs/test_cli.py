"""The ``servo`` command line: listing, rendering, and the table of bad inputs."""

import json

import cv2
import pytest

from envs import cli
from envs.cli import main


def test_scenes_lists_scenes_cameras_and_every_prop(capsys):
    from envs.assets import prop_catalog

    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    for word in ["living_room", "pedestal", "hand", "standalone", "external", *prop_catalog()]:
        assert word in out


def test_unknown_names_are_errors_listing_the_valid_ones(capsys, tmp_path):
    with pytest.raises(SystemExit):
        main(["render", "--scene", "garage", "--out", str(tmp_path / "x.png")])
    assert "living_room, pedestal" in capsys.readouterr().err
    assert main(["render", "--camera", "ceiling", "--out", str(tmp_path / "x.png")]) == 2
    assert "hand, standalone, external" in capsys.readouterr().err


@pytest.mark.render
def test_render_writes_the_image_of_the_requested_camera(tmp_path):
    out = tmp_path / "hand.png"
    assert (
        main(
            [
                "render",
                "--camera",
                "hand",
                "--seed",
                "2",
                "--out",
                str(out),
                "--width",
                "160",
                "--height",
                "120",
            ]
        )
        == 0
    )
    img = cv2.imread(str(out))
    assert img.shape == (120, 160, 3) and img.std() > 10


# ------------------------------------------------------------------ bad inputs
# Each row: the command line ({d}: a folder, {f}: an existing file there), the input its
# error must name, and words of what was expected. Every one exits 2 with one line.
BAD_INPUTS = [
    # seeds: negative or not an integer (render, demo, eval)
    ("render --out {d}/x.png --seed -1", "--seed", "an integer >= 0"),
    ("render --out {d}/x.png --seed 1.5", "--seed", "an integer >= 0"),
    ("demo --out {d}/x.mp4 --seed -3", "--seed", "an integer >= 0"),
    ("demo --out {d}/x.mp4 --seed two", "--seed", "an integer >= 0"),
    ("eval fetch --out {d}/run --seed-start -1", "--seed-start", "an integer >= 0"),
    ("eval fetch --out {d}/run --seed-start 0.5", "--seed-start", "an integer >= 0"),
    # image sizes
    ("render --out {d}/x.png --width 0", "--width", "an integer from 1 to 1280"),
    ("render --out {d}/x.png --height -5", "--height", "an integer from 1 to 960"),
    ("render --out {d}/x.png --width 4000", "--width", "an integer from 1 to 1280"),
    # --out: an existing file where a folder is expected, a folder where a file is,
    # an unknown image extension, a video that is not an MP4
    ("eval fetch --out {f}", "--out", "expected a run folder"),
    ("eval fetch --out {f}/run", "--out", "is a file, not a folder"),
    ("render --out {d}", "--out", "expected an image file path"),
    ("render --out {d}/x.gif", "--out", "unknown image type '.gif'; expected .png"),
    ("render --out {d}/x", "--out", "unknown image type ''"),
    ("demo --out {d}", "--out", "expected an .mp4 file path"),
    ("demo --out {d}/x.avi", "--out", "expected an .mp4 file path"),
    # counts
    ("eval fetch --out {d}/run --episodes 0", "--episodes", "an integer >= 1"),
    ("eval fetch --out {d}/run --workers 0", "--workers", "an integer >= 1"),
    ("eval fetch --out {d}/run --workers -2", "--workers", "an integer >= 1"),
    ("train recognition --workers 0", "--workers", "an integer >= 1"),
    # --baseline: missing or malformed, or of another mission
    ("eval fetch --out {d}/run --baseline {d}/none.json", "--baseline", "not found; expected"),
    ("eval fetch --out {d}/run --baseline {d}/torn.json", "--baseline", "is not JSON"),
    ("eval fetch --out {d}/run --baseline {d}/list.json", "--baseline", "not a JSON object"),
    ("eval fetch --out {d}/run --baseline {d}/nokey.json", "--baseline", "has no 'successes'"),
    ("eval fetch --out {d}/run --baseline {d}/more.json", "--baseline", "0 <= successes"),
    ("eval fetch --out {d}/run --baseline {d}/slip.json", "--baseline", "expected a fetch one"),
    # the distractor, or an unknown prop, as the target
    ("demo --out {d}/x.mp4 --target pasta_box", "--target", "is a distractor, not a target"),
    ("eval slip --out {d}/run --target pasta_box", "--target", "target props: rice_package"),
    ("eval fetch --out {d}/run --target teapot", "--target", "unknown prop 'teapot'"),
    # an option that does not apply to the mission or backend
    ("eval slip --out {d}/run --servo ibvs", "--servo", "slip takes none"),
    ("eval align_track --out {d}/run --servo pbvs", "--servo", "align_track takes none"),
    ("eval fetch --out {d}/run --scenario pull", "--scenario", "applies to slip"),
    ("demo --out {d}/x.mp4 --mission slip --servo ibvs", "--servo", "slip takes none"),
    ("demo --out {d}/x.mp4 --scenario heavy", "--scenario", "applies to slip"),
    ("eval slip --out {d}/run --perception slip_monitor=truth", "--perception", "sources: oracle"),
    ("eval slip --out {d}/run --conditions paper", "--conditions", "applies to fetch"),
    ("eval fetch --out {d}/run --conditions foggy", "--conditions", "invalid choice: 'foggy'"),
    ("eval fetch --out {d}/run --ray-address auto", "--ray-address", "--backend ray only"),
    # --perception: an unknown module or source, a factory that is missing or returns
    # something without the module's Protocol, a vision source the pedestal tasks lack
    ("eval fetch --out {d}/run --perception eyes=vision", "--perception", "unknown perception"),
    ("demo --out {d}/x.mp4 --perception tracker=truth", "--perception", "sources: oracle"),
    ("eval fetch --out {d}/run --perception tracker={d}/none.py:make", "--perception", "no file"),
    (
        "eval fetch --out {d}/run --perception tracker={d}/plugin.py:wrong",
        "--perception",
        "(int) is not a Tracker2D: it lacks start(frame, detection), update(frame)",
    ),
    (
        "eval fetch --out {d}/run --perception detector={d}/plugin.py:make",
        "--perception",
        "(T) is not a ObjectDetector: it lacks detect(frame, label)",
    ),
    ("eval slip --out {d}/run --perception tracker=vision", "--perception", "are oracles there"),
    # the scorecard's options
    ("scorecard --out {d}/sc --episodes 0", "--episodes", "an integer >= 1"),
    ("scorecard --out {d}/sc --seed-start -4", "--seed-start", "an integer >= 0"),
    ("scorecard --out {f}", "--out", "expected a run folder"),
    ("scorecard --out {d}/sc --ray-address auto", "--ray-address", "--backend ray only"),
    # names
    ("eval walk --out {d}/run", "mission", "missions: fetch, align_track, slip"),
    ("render --out {d}/x.png --robot-start 1,2", "--robot-start", "'x,y,yaw'"),
]


@pytest.fixture
def inputs(tmp_path, monkeypatch):
    """The folder and files the table names; every command's work is forbidden."""
    (tmp_path / "file.txt").write_text("not a folder")
    (tmp_path / "torn.json").write_text('{"episodes": 20, "succ')
    (tmp_path / "list.json").write_text("[20, 19]")
    (tmp_path / "nokey.json").write_text(json.dumps({"episodes": 20}))
    (tmp_path / "more.json").write_text(json.dumps({"episodes": 20, "successes": 21}))
    slip = {"episodes": 20, "successes": 19, "mission": "slip"}
    (tmp_path / "plugin.py").write_text(
        "class T:\n    def start(self, frame, detection): ...\n    def update(self, frame): ...\n"
        "def make():\n    return T()\ndef wrong():\n    return 42\n"
    )
    (tmp_path / "slip.json").write_text(json.dumps(slip))

    def no_work(args):
        raise AssertionError(f"servo {args.command} started its work on a bad input")

    for name in ("_cmd_render", "_cmd_demo", "_cmd_eval", "_cmd_scorecard", "_cmd_train"):
        monkeypatch.setattr(cli, name, no_work)
    return {"d": str(tmp_path), "f": str(tmp_path / "file.txt")}


@pytest.mark.parametrize(("command", "option", "expected"), BAD_INPUTS)
def test_a_bad_input_is_one_line_naming_it_and_exit_2(command, option, expected, inputs, capsys):
    with pytest.raises(SystemExit) as stop:
        main(command.format(**inputs).split())
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err  # one line
    assert err.startswith(f"servo {command.split()[0]}: error: argument {option}: "), err
    assert expected in err, err


def test_the_options_of_a_mission_and_backend_are_accepted(tmp_path, monkeypatch):
    (tmp_path / "base.json").write_text(
        json.dumps({"episodes": 20, "successes": 19, "mission": "slip"})
    )
    seen = []
    monkeypatch.setattr(cli, "_cmd_eval", lambda args: seen.append(args) or 0)
    run = str(tmp_path / "run")
    assert main(["eval", "slip", "--out", run, "--scenario", "pull", "--seed-start", "0"]) == 0
    assert main(["eval", "fetch", "--out", run, "--servo", "ibvs", "--target", "cup"]) == 0
    assert main(["eval", "fetch", "--out", run, "--backend", "ray", "--ray-address", "auto"]) == 0
    assert main(["eval", "slip", "--out", run, "--baseline", str(tmp_path / "base.json")]) == 0
    assert [a.scenario for a in seen] == ["pull", None, None, None]  # None: slip's default
    assert [a.servo for a in seen] == [None, "ibvs", None, None]  # None: fetch's pbvs
    assert seen[1].target == "cup" and seen[0].seed_start == 0
