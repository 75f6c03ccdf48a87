"""mjx_dex.render on CPU: frames of a short hand_block rollout, video and filmstrip files, the
error when no GL backend renders."""

import importlib.util
import os

import jax
import numpy as np
import pytest
from PIL import Image

from mjx_dex import render

NUM_FRAMES, WIDTH, HEIGHT = 10, 160, 120


@pytest.fixture(scope="module")
def states(hand_block):
    return render.rollout(hand_block, None, jax.random.PRNGKey(0), NUM_FRAMES - 1)


@pytest.fixture(scope="module")
def rgb(hand_block, states):
    return render.frames(hand_block, states, width=WIDTH, height=HEIGHT)


def test_frames_show_the_moving_hand(rgb):
    assert rgb.shape == (NUM_FRAMES, HEIGHT, WIDTH, 3) and rgb.dtype == np.uint8
    assert all(frame.std() > 10.0 and len(np.unique(frame.reshape(-1, 3), axis=0)) > 50 for frame in rgb)
    assert all(np.abs(np.diff(rgb.astype(np.int16), axis=0)).mean(axis=(1, 2, 3)) > 1.0)  # ~5 here


def test_frames_of_one_env_of_a_batch(hand_block, states, rgb):
    batched = jax.tree.map(lambda x: np.stack([x, x[::-1]], axis=1), states)  # (T, 2 envs, ...)
    last_first = render.frames(hand_block, render.select_env(batched, 1), width=WIDTH, height=HEIGHT)
    np.testing.assert_array_equal(last_first, rgb[::-1])
    one = render.frames(hand_block, jax.tree.map(lambda x: x[0], states), width=WIDTH, height=HEIGHT)  # one unstacked state
    np.testing.assert_array_equal(one, rgb[:1])
    with pytest.raises(ValueError, match="select_env"):
        render.frames(hand_block, batched)


def test_video_and_filmstrip_files(rgb, tmp_path):
    video = render.write_video(tmp_path / "rollout.mp4", rgb, fps=25.0)
    assert os.path.getsize(video) > 1000
    assert video.endswith(".mp4") or importlib.util.find_spec("imageio_ffmpeg") is None
    if video.endswith(".mp4"):
        import imageio_ffmpeg

        assert imageio_ffmpeg.count_frames_and_secs(video)[0] == NUM_FRAMES  # ffmpeg decodes every frame
    gif = render.write_video(tmp_path / "rollout.gif", rgb, fps=25.0)
    with Image.open(gif) as image:
        assert image.size == (WIDTH, HEIGHT) and image.n_frames == NUM_FRAMES
    strip = render.filmstrip(tmp_path / "strip.png", rgb, num=4)
    with Image.open(strip) as image:
        assert image.size == (4 * WIDTH + 3 * 4, HEIGHT)


def test_video_without_ffmpeg_is_a_gif(rgb, tmp_path, monkeypatch):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")

    def no_ffmpeg():
        raise RuntimeError("No ffmpeg exe could be found.")

    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", no_ffmpeg)
    path = render.write_video(tmp_path / "rollout.mp4", rgb, fps=25.0)
    assert path == str(tmp_path / "rollout.gif")
    with Image.open(path) as image:
        assert image.n_frames == NUM_FRAMES


def test_no_backend_is_one_clear_error(hand_block, states, monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(render, "_renders", lambda backend: False)
    render._probed_backend.cache_clear()
    try:
        with pytest.raises(render.RenderError, match="libosmesa6.*MUJOCO_GL=osmesa") as error:
            render.frames(hand_block, states)
    finally:
        render._probed_backend.cache_clear()
    assert "libegl1" in str(error.value) and "tried MUJOCO_GL=egl" in str(error.value)
    monkeypatch.setenv("MUJOCO_GL", "vulkan")
    with pytest.raises(render.RenderError, match="'vulkan' is not a rendering backend"):
        render.gl_backend()
