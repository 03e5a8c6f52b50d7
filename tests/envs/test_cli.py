"""The ``servo`` command line."""

import cv2
import pytest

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
