"""Offscreen pictures and videos of tasks and policies.

    states = render.rollout(task, policy_fn, jax.random.PRNGKey(0), num_steps=100)   # or policy_fn=None
    render.write_video("rollout.mp4", render.frames(task, states), fps=render.control_fps(task))
    python -m mjx_dex.render --task hand_block --out hand_block.png [--steps 40]

GL backend: ``$MUJOCO_GL`` if set (``egl``, ``osmesa``, ``glfw``), else the first of egl, osmesa,
glfw (on Linux) that renders in a probe subprocess, once per process. ``mujoco.Renderer`` binds its backend
when ``import mujoco`` runs, which ``import mjx_dex`` already did, so ``frames`` creates the GL
context itself and draws with ``MjrContext``. Nothing touches GL before ``frames`` is called.
"""

import argparse
import copy
import functools
import importlib
import os
import platform
import subprocess
import sys
import warnings
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from PIL import Image

from mjx_dex.agents.acting import EPISODE_FIELDS

__all__ = ["RenderError", "gl_backend", "rollout", "episodes", "select_env", "frames", "control_fps", "write_video", "filmstrip"]


class RenderError(RuntimeError):
    """No OpenGL backend can render here; the message names the packages to install."""


_INSTALL_HINT = (
    "Rendering needs one OpenGL backend: EGL (GPU driver, or mesa's software rasteriser on a CPU machine: "
    "`apt-get install -y libegl1 libegl-mesa0 libgl1-mesa-dri`, then MUJOCO_GL=egl) or OSMesa "
    "(`apt-get install -y libosmesa6`, then MUJOCO_GL=osmesa); MUJOCO_GL=glfw needs a display."
)
# MUJOCO_GL value -> module of mujoco's GLContext for it (mujoco maps glx to glfw too)
_GL_MODULES = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw", "glx": "mujoco.glfw", "cgl": "mujoco.cgl"}
_CANDIDATES = {"Linux": ("egl", "osmesa", "glfw"), "Darwin": ("cgl", "glfw")}.get(platform.system(), ("glfw",))
_PROBE = "import mujoco; r = mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8); r.render(); r.close()"

# Free cameras that frame each registered task's robot and object: look-at point (m), distance (m),
# azimuth and elevation (deg). Other tasks look at mj_model.stat.center from 1.6 stat.extent away.
_CAMERAS = {
    "hand_block": ((-0.03, 0.04, 0.11), 0.4, 160.0, -35.0),
    "hand_egg": ((-0.03, 0.04, 0.11), 0.4, 160.0, -35.0),
    "kinesthetic_rotate": ((0.0, 0.0, 0.07), 0.34, 60.0, -15.0),
    "prosthetic_grasp": ((0.0, -0.02, 0.16), 0.55, 150.0, -25.0),
    "space_grasp": ((0.1, 0.0, 0.38), 1.1, 135.0, -20.0),
}


def _renders(backend: str) -> bool:
    """Whether a fresh Python renders with ``MUJOCO_GL=backend`` (PyOpenGL binds one platform per process)."""
    try:
        probe = subprocess.run([sys.executable, "-c", _PROBE], env={**os.environ, "MUJOCO_GL": backend}, capture_output=True, timeout=120)
    except subprocess.TimeoutExpired:
        return False
    return probe.returncode == 0


@functools.cache
def _probed_backend() -> str:
    for backend in _CANDIDATES:
        if _renders(backend):
            return backend
    raise RenderError(f"no OpenGL backend renders here (tried MUJOCO_GL={', '.join(_CANDIDATES)}). {_INSTALL_HINT}")


def gl_backend() -> str:
    """The backend ``frames`` uses: ``$MUJOCO_GL`` if set, else the first of ``_CANDIDATES`` that renders."""
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not backend:
        return _probed_backend()
    if backend not in _GL_MODULES:
        raise RenderError(f"MUJOCO_GL={backend!r} is not a rendering backend (one of {', '.join(_GL_MODULES)}). {_INSTALL_HINT}")
    return backend


@functools.partial(jax.jit, static_argnames=("task", "policy_fn", "num_steps"))
def rollout(task, policy_fn, key: jax.Array, num_steps: int):
    """The reset state and ``num_steps`` steps of one env under ``policy_fn(obs) -> action`` (uniform random
    actions in [-1, 1] if None), stacked on a leading time axis (num_steps + 1 states). ``policy_fn`` is a
    static argument (a function; wrap an unhashable callable in a lambda): one compilation per
    (task, policy_fn, num_steps)."""
    reset_key, action_key = jax.random.split(key)
    first = task.reset(reset_key)

    def step(state, step_key):
        if policy_fn is None:
            action = jax.random.uniform(step_key, (task.action_size,), minval=-1.0, maxval=1.0)
        else:
            action = policy_fn(state.obs)
        state = task.step(state, action)
        return state, state

    _, rest = jax.lax.scan(step, first, jax.random.split(action_key, num_steps))
    return jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), first, rest)


def episodes(eval_env, act, reset_keys: jax.Array, episode_length: int) -> list:
    """The pipeline states (time-major, from the reset up to each episode's end) of one episode
    per key of ``reset_keys`` of a batched, non-resetting env (``acting.make_envs``' evaluation env)
    under ``act(obs) -> action``, all in one batch: one program per call (for a few recordings,
    not loops)."""

    @jax.jit
    def run(keys):
        state = eval_env.reset(keys)

        def step(state, _):
            next_state = eval_env.step(state, act(state.obs))
            return next_state, (next_state.pipeline_state, next_state.done)

        _, (trajectory, done) = jax.lax.scan(step, state, None, length=episode_length)
        states = jax.tree.map(lambda first, rest: jnp.concatenate([first[None], rest]), state.pipeline_state, trajectory)
        return states, done

    states, done = jax.device_get(run(reset_keys))
    recorded = []
    for index in range(len(reset_keys)):
        ended = done[:, index] > 0
        length = int(np.argmax(ended)) + 2 if np.any(ended) else episode_length + 1
        recorded.append(jax.tree.map(lambda x: x[:length, index], states))
    return recorded


def select_env(states, index: int, axis: int = 1):
    """The ``mjx.Data`` of env ``index`` in batched states (a State or ``mjx.Data``); ``axis`` is the env
    axis: 1 for a rollout stacked over time, (T, num_envs, ...), 0 for one batched state."""
    data = getattr(states, "pipeline_state", states)
    return jax.tree.map(lambda x: jnp.take(x, index, axis=axis), data)


def _camera(task, camera) -> mujoco.MjvCamera:
    if isinstance(camera, mujoco.MjvCamera):
        return camera
    view = mujoco.MjvCamera()
    if isinstance(camera, str):
        view.type = mujoco.mjtCamera.mjCAMERA_FIXED
        view.fixedcamid = task.name_to_id(mujoco.mjtObj.mjOBJ_CAMERA, camera)
        return view
    if camera is not None:
        raise TypeError(f"camera must be None, a camera name or a mujoco.MjvCamera, got {type(camera).__name__}")
    stat = task.mj_model.stat
    lookat, distance_m, azimuth_deg, elevation_deg = _CAMERAS.get(task.name, (stat.center, 1.6 * stat.extent, 135.0, -30.0))
    view.type = mujoco.mjtCamera.mjCAMERA_FREE
    view.lookat[:] = lookat
    view.distance, view.azimuth, view.elevation = distance_m, azimuth_deg, elevation_deg
    return view


def _gl_module(backend: str):
    """mujoco's GL module for ``backend``, imported before any frame holds a GL context: a first PyOpenGL
    import keeps its callers' frames alive, and mujoco.osmesa's GLContext raises when freed again at exit."""
    try:
        return importlib.import_module(_GL_MODULES[backend])
    except Exception as error:  # e.g. ImportError: PYOPENGL_PLATFORM names another platform
        raise RenderError(f"MUJOCO_GL={backend} cannot render here ({type(error).__name__}: {error}). {_INSTALL_HINT}") from None


def _draw(gl_module, mj_model: mujoco.MjModel, fields: dict, view: mujoco.MjvCamera, width: int, height: int) -> np.ndarray:
    """Renders the state of each time step of ``fields`` (host arrays of ``mjx.Data`` fields)."""
    context = None
    try:
        context = gl_module.GLContext(width, height)
        context.make_current()
        mjr_context = mujoco.MjrContext(mj_model, mujoco.mjtFontScale.mjFONTSCALE_100)
    except Exception as error:  # each backend fails its own way (GLError, RuntimeError, FatalError, ...)
        if context is not None:
            context.free()
        backend = gl_module.__name__.rsplit(".", 1)[1]
        raise RenderError(f"MUJOCO_GL={backend} cannot render here ({type(error).__name__}: {error}). {_INSTALL_HINT}") from None
    mj_data = mujoco.MjData(mj_model)
    scene, option, rect = mujoco.MjvScene(mj_model, maxgeom=10_000), mujoco.MjvOption(), mujoco.MjrRect(0, 0, width, height)
    rgb = np.empty((len(fields["qpos"]), height, width, 3), np.uint8)
    try:
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, mjr_context)
        for t in range(len(rgb)):
            for name, values in fields.items():
                getattr(mj_data, name)[:] = values[t]
            mujoco.mj_forward(mj_model, mj_data)
            mujoco.mjv_updateScene(mj_model, mj_data, option, None, view, mujoco.mjtCatBit.mjCAT_ALL, scene)
            mujoco.mjr_render(rect, scene, mjr_context)
            mujoco.mjr_readPixels(rgb[t], None, rect, mjr_context)
    finally:
        mjr_context.free()
        context.free()
    return np.ascontiguousarray(rgb[:, ::-1])  # GL rows run bottom-up


def frames(task, states, camera=None, width: int = 320, height: int = 240) -> np.ndarray:
    """RGB frames (T, height, width, 3) uint8 of one env: ``states`` is a State or ``mjx.Data`` stacked over
    time (e.g. from ``rollout``), or a single one (T = 1), or a dict of those fields (an evaluation's
    ``acting.EPISODE_KEY``); ``select_env`` picks one env of a batch.
    ``camera``: None (the task's default view), a camera name of the model, or a ``mujoco.MjvCamera``."""
    data = getattr(states, "pipeline_state", states)
    fields = {name: np.asarray(data[name] if isinstance(data, Mapping) else getattr(data, name)) for name in EPISODE_FIELDS}
    if fields["qpos"].ndim == 1:
        fields = {name: values[None] for name, values in fields.items()}
    if fields["qpos"].ndim != 2:
        raise ValueError(f"frames renders one env; got qpos of shape {fields['qpos'].shape}: pick an env with select_env(states, i)")
    mj_model = copy.copy(task.mj_model)  # the task's own model keeps its offscreen buffer size
    mj_model.vis.global_.offwidth = max(width, mj_model.vis.global_.offwidth)
    mj_model.vis.global_.offheight = max(height, mj_model.vis.global_.offheight)
    view = _camera(task, camera)
    return _draw(_gl_module(gl_backend()), mj_model, fields, view, width, height)


def control_fps(task) -> float:
    """Control steps per second (1 / ``task.config.ctrl_dt_s``): real-time playback of a rollout."""
    return 1.0 / task.config.ctrl_dt_s


def write_video(path, frames, fps: float) -> str:
    """Writes ``frames`` (T, H, W, 3) uint8 as an H.264 MP4 with ``imageio-ffmpeg``'s ffmpeg; as a GIF
    (Pillow) when ``path`` ends in .gif or no ffmpeg is available, then with ``.gif`` as suffix.
    Returns the path written."""
    path, frames = os.fspath(path), np.asarray(frames, np.uint8)
    if not path.lower().endswith(".gif"):
        try:
            import imageio_ffmpeg

            imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError):
            path = os.path.splitext(path)[0] + ".gif"
        else:
            # macro_block_size=2: yuv420p needs even sizes; larger blocks would rescale most frame sizes
            writer = imageio_ffmpeg.write_frames(path, (frames.shape[2], frames.shape[1]), fps=fps, macro_block_size=2)
            with warnings.catch_warnings():  # JAX warns of any fork; ffmpeg's child only runs os.setpgrp, then execs
                warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)
                writer.send(None)
            for frame in frames:
                writer.send(np.ascontiguousarray(frame))
            writer.close()
            return path
    images = [Image.fromarray(frame) for frame in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=round(1000.0 / fps), loop=0)
    return path


def filmstrip(path, frames, num: int = 6) -> str:
    """Writes ``num`` evenly spaced frames side by side, 4 px apart, as one PNG; returns the path."""
    frames = np.asarray(frames, np.uint8)
    picked = frames[np.linspace(0, len(frames) - 1, min(num, len(frames))).round().astype(int)]
    gap = np.full((frames.shape[1], 4, 3), 255, np.uint8)
    strip = np.concatenate([part for frame in picked for part in (gap, frame)][1:], axis=1)
    Image.fromarray(strip).save(os.fspath(path))
    return os.fspath(path)


def main(argv=None) -> None:
    from mjx_dex import tasks

    parser = argparse.ArgumentParser(prog="python -m mjx_dex.render", description=__doc__.splitlines()[0])
    parser.add_argument("--task", required=True, choices=tasks.list_tasks())
    parser.add_argument("--out", required=True, help=".png: the reset frame, or a filmstrip with --steps; .mp4/.gif: a video")
    parser.add_argument("--steps", type=int, default=0, help="random-action steps after reset")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--camera", default=None, help="a camera name of the model (default: the task's view)")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    args = parser.parse_args(argv)
    task = tasks.make(args.task)
    key = jax.random.PRNGKey(args.seed)
    states = jax.jit(task.reset)(key) if args.steps == 0 else rollout(task, None, key, args.steps)
    rgb = frames(task, states, args.camera, args.width, args.height)
    if not args.out.lower().endswith(".png"):
        print(write_video(args.out, rgb, control_fps(task)))
    elif len(rgb) > 1:
        print(filmstrip(args.out, rgb))
    else:
        Image.fromarray(rgb[0]).save(args.out)
        print(args.out)


if __name__ == "__main__":
    main()
