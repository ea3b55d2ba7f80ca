"""The MJCF's visual elements leave the dynamics untouched; rendered frames show the vehicle; the mp4 decodes."""

import copy
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from models import MODEL_PATH, load_model
from sims.output.recording import result_rows
from sims.output.render import FlightRenderer, RenderUnavailable, frame_rows, write_video
from sims.flight.run import run_flight

from flights import spiral_config

WIDTH, HEIGHT = 160, 120

# The elements models/quadrotor.xml adds for rendering only, by kind and name.
VISUALS = {"geom": ["floor"], "light": ["sun"], "camera": ["track"], "material": ["grid"],
           "texture": ["skybox", "grid"]}


def _compile(spec: mujoco.MjSpec) -> mujoco.MjModel:
    # A Python passive callback (the plant installs one, process-wide) makes MuJoCo's compiler fail.
    passive = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(None)
    try:
        return spec.compile()
    finally:
        mujoco.set_mjcb_passive(passive)


def test_visual_elements_leave_the_dynamics_bit_identical():
    with_visuals = load_model()
    spec = mujoco.MjSpec.from_file(str(MODEL_PATH))
    for kind, names in VISUALS.items():
        for name in names:
            spec.delete(getattr(spec, kind)(name))
    without = _compile(spec)
    # The deletion happened: nothing visual is left, everything else is as it was.
    assert (without.ncam, without.nlight, without.nmat, without.ntex) == (0, 0, 0, 0)
    assert with_visuals.ncam == 1 and with_visuals.nlight == 1 and with_visuals.ngeom == without.ngeom + 1
    assert with_visuals.nq == without.nq and with_visuals.nu == without.nu
    rng = np.random.default_rng(3)
    data = [mujoco.MjData(m) for m in (with_visuals, without)]
    thrust_max = with_visuals.actuator_ctrlrange[:, 1]
    # The plant's passive callback is process-wide and belongs to its own model: lift it while stepping.
    passive = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(None)
    try:
        for _ in range(400):
            # Near hover with random differences between rotors: the vehicle climbs, tilts and spins.
            ctrl = thrust_max * rng.uniform(0.25, 0.45, size=4)
            for m, d in zip((with_visuals, without), data):
                d.ctrl[:] = ctrl
                mujoco.mj_step(m, d)
    finally:
        mujoco.set_mjcb_passive(passive)
    np.testing.assert_array_equal(data[0].qpos, data[1].qpos)
    np.testing.assert_array_equal(data[0].qvel, data[1].qvel)
    assert np.linalg.norm(data[0].qvel[3:6]) > 1.0, "the test flight must rotate, not just sit still"


@pytest.fixture(scope="module")
def flight():
    return run_flight(spiral_config(duration=1.0))


@pytest.fixture(scope="module")
def renderer():
    try:
        with FlightRenderer(width=WIDTH, height=HEIGHT) as renderer:
            yield renderer
    except RenderUnavailable as error:
        pytest.skip(f"no OpenGL for offscreen rendering here: {error}")


def _without_vehicle(model: mujoco.MjModel) -> mujoco.MjModel:
    hidden = copy.deepcopy(model)
    body = hidden.body("quadrotor").id
    hidden.geom_rgba[hidden.geom_bodyid == body, 3] = 0.0  # MuJoCo skips geoms with zero alpha
    hidden.site_rgba[hidden.site_bodyid == body, 3] = 0.0
    return hidden


@pytest.mark.parametrize("row", [0, 50])  # level at the start; rolled 34 degrees, pitched 19 at 0.5 s
def test_frames_are_not_black_and_the_vehicle_stands_out_at_the_centre(flight, renderer, row):
    state = flight.state[row]
    frame = renderer.render_state(state)
    assert frame.shape == (HEIGHT, WIDTH, 3) and frame.dtype == np.uint8
    assert frame.mean() > 60 and frame.std() > 15, "a lit scene with sky and floor, not a black frame"
    with FlightRenderer(_without_vehicle(renderer.model), width=WIDTH, height=HEIGHT) as background_renderer:
        background = background_renderer.render_state(state)
    # The vehicle is what differs between the scene with it and without it.
    mask = np.abs(frame.astype(int) - background).sum(axis=2) > 30
    share = mask.mean()
    # The 10 cm airframe fills part of the frame, not none, not all: 4.3 % level (the translucent rotor
    # discs differ little from the floor behind them), 1.9 % rolled and pitched, seen nearly edge-on.
    assert 0.01 < share < 0.4, share
    rows, cols = np.nonzero(mask)
    # "track" keeps a fixed offset from the centre of mass with its axis through it: the vehicle is centred
    # (the region sits up to 9 px low at the start, where its shadow on the floor 5 cm below is in it).
    assert abs(rows.mean() - HEIGHT / 2) < 0.1 * HEIGHT and abs(cols.mean() - WIDTH / 2) < 0.1 * WIDTH
    difference = np.abs(frame.astype(int) - background).sum(axis=2)
    # Inside the vehicle region the pixels differ strongly; outside it the frame is the background.
    assert difference[mask].mean() > 90, difference[mask].mean()
    assert difference[~mask].mean() < 1.0, difference[~mask].mean()


def test_frame_changes_when_the_vehicle_moves_and_only_then(flight, renderer):
    still = [renderer.render_state(flight.state[0]) for _ in range(2)]
    np.testing.assert_array_equal(still[0], still[1])  # rendering is deterministic
    moved = renderer.render_state(flight.state[90])  # about a metre away, tilted
    assert np.linalg.norm(flight.state[90, 0:3] - flight.state[0, 0:3]) > 0.5
    assert np.abs(moved.astype(int) - still[0]).mean() > 5.0


def test_frames_at_absolute_times_chunk_by_chunk_equal_the_whole(flight, renderer):
    times, frames = renderer.render(flight, fps=10)
    assert len(times) == 10 and frames.shape == (10, HEIGHT, WIDTH, 3)
    np.testing.assert_allclose(times, np.arange(10) / 10, atol=1e-12)  # 10 fps divides the 100 Hz rows
    # Chunks of 13 periods: frame times fall at different offsets inside each chunk.
    parts = [renderer.render(result_rows(flight, start, start + 13), fps=10) for start in range(0, 100, 13)]
    np.testing.assert_array_equal(np.concatenate([t for t, _ in parts]), times)
    np.testing.assert_array_equal(np.concatenate([f for _, f in parts]), frames)


def test_frame_rows_show_the_period_holding_each_frame_time(flight):
    rows = frame_rows(flight, 30.0)
    # k / 30 s for k = 0..29 lies in the period starting at floor(100 k / 30) / 100 s.
    np.testing.assert_array_equal(rows, [int(np.floor(100 * k / 30 + 1e-9)) for k in range(30)])
    with pytest.raises(ValueError, match="above the control rate"):
        frame_rows(flight, 200.0)
    with pytest.raises(ValueError, match="positive"):
        frame_rows(flight, 0.0)


def test_bad_camera_or_size_is_refused():
    with pytest.raises(ValueError, match="no camera 'nope'.*track"):
        FlightRenderer(camera="nope")
    with pytest.raises(ValueError, match="offscreen buffer"):
        FlightRenderer(width=4000, height=240)


def test_mp4_decodes_to_the_frames_written(flight, renderer, tmp_path):
    import imageio_ffmpeg

    times, frames = renderer.render(flight, fps=10)
    path = write_video(tmp_path / "flight.mp4", frames, fps=10)
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    decoded = np.stack([np.frombuffer(raw, dtype=np.uint8).reshape(HEIGHT, WIDTH, 3) for raw in reader])
    assert meta["codec"] == "h264" and meta["size"] == (WIDTH, HEIGHT) and meta["fps"] == 10.0
    assert decoded.shape == frames.shape
    # H.264 at CRF 20 is lossy: each decoded frame is close to its own original and farther from the others.
    error = np.abs(decoded.astype(int) - frames).mean(axis=(1, 2, 3))
    assert error.max() < 6.0, error
    assert np.abs(decoded[0].astype(int) - frames[-1]).mean() > 2 * error[0]


def test_video_needs_even_sizes(tmp_path):
    with pytest.raises(ValueError, match="even width and height"):
        write_video(tmp_path / "odd.mp4", np.zeros((3, 11, 16, 3), dtype=np.uint8), fps=10)


def test_no_gl_is_a_one_line_render_unavailable():
    """A machine whose EGL cannot give a context (here: asking for a device that does not exist)."""
    code = ("from sims.output.render import FlightRenderer, RenderUnavailable\n"
            "try:\n    FlightRenderer()\n"
            "except RenderUnavailable as e:\n    print('RenderUnavailable:', e)\n")
    # MUJOCO_GL unset, as for the CLIs: with MUJOCO_GL=egl, `import mujoco` itself fails on a bad device.
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    env |= {"MUJOCO_EGL_DEVICE_ID": "99", "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    lines = done.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("RenderUnavailable: cannot create an OpenGL context"), done
    assert "apt-get install libegl1 libopengl0 libgl1-mesa-dri" in lines[0]


@pytest.mark.parametrize("backend", ["osmesa", "glfw"])
def test_other_backends_fail_as_one_line_too(backend):
    """OSMesa without libOSMesa (its half-made context's __del__ fails) and GLFW without a display (a context
    that cannot render): RenderUnavailable, and no traceback on stderr."""
    code = ("from sims.output.render import FlightRenderer, RenderUnavailable\n"
            "try:\n    FlightRenderer().close()\n    print('rendered')\n"
            "except RenderUnavailable as e:\n    print('RenderUnavailable:', e)\n")
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env |= {"MUJOCO_GL": backend, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    if done.stdout.strip() == "rendered":
        pytest.skip(f"MUJOCO_GL={backend} renders on this machine")
    lines = done.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("RenderUnavailable: cannot "), done
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr, done.stderr


def test_recording_with_rendered_frames_holds_frames_that_are_not_black(flight, renderer, tmp_path):
    import io

    from PIL import Image
    from rerun.chunk import RrdReader

    from sims.output.recording import CAMERA_ENTITY, write_recording

    times, frames = renderer.render(flight, fps=5)
    path = write_recording(flight, tmp_path / "rendered.rrd", title="spiral, rendered", frames=(times, frames))
    blobs = [blob for chunk in RrdReader(str(path)).stream().to_chunks()
             if chunk.entity_path == f"/{CAMERA_ENTITY}" and not chunk.is_static
             for blob in chunk.to_record_batch().column("EncodedImage:blob").to_pylist()]
    decoded = np.stack([np.asarray(Image.open(io.BytesIO(bytes(b[0]))).convert("RGB")) for b in blobs])
    assert decoded.shape == frames.shape
    assert decoded.mean() > 60 and decoded.std() > 15
    assert np.abs(decoded.astype(int) - frames).mean() < 4.0  # JPEG at quality 85
