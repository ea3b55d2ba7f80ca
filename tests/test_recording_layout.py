"""What a recording shows besides the flight's values: its layout (the blueprint, read back from the file), the
static labels, colours and geometry, and the checks of the frames and sinks it is given (tests/test_recording_*
hold the values; these hold the rest)."""

import dataclasses
import inspect
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

import sims.output.recording as recording
from acnfc.interface import AXIS_ORDER
from models import QuadrotorParams
from models.loader import load_model
from sims.config.tree import FlightConfig
from sims.config.options import unflatten
from sims.output.recording import CAMERA_ENTITY, Recorder, ViewerUnavailable, result_rows, write_recording
from sims.output.render import DEFAULT_CAMERA
from sims.flight.run import run_flight

_real_spawn = rr._spawn._spawn_viewer  # before any test replaces it

PARAMS = QuadrotorParams()
TITLE = "layout test"
# The README's description of the layout: a 3-D view beside tabs of time series.
TABS = ["Tracking", "Attitude", "Actuation"]
# Each plotted entity's unit (SI, as everywhere inside the project).
UNITS = {"/position": "m", "/error": "m", "/attitude": "rad", "/rotor_speeds": "rad/s", "/controls/U1": "N",
         "/controls": "N m", "/disturbance": "N m", "/measured/position": "m", "/measured/attitude": "rad",
         "/wind": "m/s"}


@pytest.fixture(scope="module")
def flight():
    """0.3 s with every optional signal: learning (the ACNFC), sensor noise and wind."""
    return run_flight(unflatten({"duration": 0.3, "seed": 1, "realism.sensor_noise.position_std": 0.01,
                                 "realism.wind.steady": [1.0, 0.0, 0.0]}, FlightConfig))


def plain(flight):
    """The same flight as a non-learning controller without realism would return it."""
    return dataclasses.replace(flight, critic_signal=None, learning_rate=None, consequent_norm=None,
                               measured_state=None, wind_velocity=None)


def _chunks(path: Path, kind: str):
    reader = RrdReader(str(path))
    (store,) = reader.blueprints() if kind == "blueprint" else reader.recordings()
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        yield chunk, {name: batch.column(name).to_pylist() for name in batch.schema.names if ":" in name}, batch


def layout(path: Path) -> dict:
    """The blueprint stored in ``path`` as a tree: {"kind", "name", "shares", "children"} for containers,
    {"kind" ("3D", "2D", "TimeSeries"), "name", "origin", "query", "overrides"} for views."""
    components: dict[str, dict] = {}
    for chunk, columns, _ in _chunks(path, "blueprint"):
        entity = components.setdefault(chunk.entity_path.lstrip("/"), {})
        for name, rows in columns.items():
            entity[name] = rows[-1]
    kinds = {int(kind.value): kind.name for kind in rr.blueprint.components.ContainerKind}

    def node(entity: str) -> dict:
        values = components[entity]
        first = lambda name: values[name][0] if values.get(name) else None  # noqa: E731
        if entity.startswith("container/"):
            shares = values.get("ContainerBlueprint:col_shares") or values.get("ContainerBlueprint:row_shares")
            return {"kind": kinds[first("ContainerBlueprint:container_kind")],
                    "name": first("ContainerBlueprint:display_name"), "shares": shares,
                    "children": [node(child) for child in values["ContainerBlueprint:contents"]]}
        overrides = {key[len(entity) + len("/ViewContents/overrides"):-len("/visualizers")]: value
                     for key, items in components.items()
                     if key.startswith(entity + "/ViewContents/overrides/")
                     for value in items.values()}
        return {"kind": first("ViewBlueprint:class_identifier"), "name": first("ViewBlueprint:display_name"),
                "origin": first("ViewBlueprint:space_origin"),
                "query": components.get(entity + "/ViewContents", {}).get("ViewContents:query"),
                "overrides": overrides}

    (root,) = components["viewport"]["ViewportBlueprint:root_container"]
    import uuid
    return node(f"container/{uuid.UUID(bytes=bytes(root))}")


def store(path: Path) -> tuple[dict, dict]:
    """(static {(entity, component): value}, temporal {entity: {component: [rows]}}) of the recording."""
    static, temporal = {}, {}
    for chunk, columns, batch in _chunks(path, "recording"):
        for name, rows in columns.items():
            if chunk.is_static:
                static[(chunk.entity_path, name)] = rows[-1]
            else:
                temporal.setdefault(chunk.entity_path, {}).setdefault(name, []).extend(rows)
    return static, temporal


def views(node: dict) -> list[dict]:
    return [node] if "children" not in node else [v for child in node["children"] for v in views(child)]


def rgba(packed: int) -> tuple[int, int, int, int]:
    return tuple(int(packed).to_bytes(4, "big"))


def _write(flight, tmp_path, name="r.rrd", **kwargs) -> Path:
    return write_recording(flight, tmp_path / name, **kwargs)


def _frames(n=3):
    images = np.zeros((n, 16, 24, 3), dtype=np.uint8)
    images[..., 0] = np.arange(n, dtype=np.uint8)[:, None, None] * 60
    return np.arange(n) * 0.1, images


@pytest.mark.parametrize("learning", [False, True])
@pytest.mark.parametrize("realism", [False, True])
@pytest.mark.parametrize("camera", [False, True])
def test_the_layout_is_the_3d_view_beside_the_tabs_the_readme_names(flight, tmp_path, learning, realism, camera):
    result = plain(flight)
    if learning:
        result = dataclasses.replace(result, critic_signal=flight.critic_signal, learning_rate=flight.learning_rate,
                                     consequent_norm=flight.consequent_norm)
    if realism:
        result = dataclasses.replace(result, wind_velocity=flight.wind_velocity)
    title = TITLE if camera else None  # the title names the 3-D view; without one it is "Flight"
    path = _write(result, tmp_path, title=title, frames=_frames() if camera else None)
    root = layout(path)
    # Three fifths of the width for the 3-D view (docs/watching.md), the tabs beside it.
    assert root["kind"] == "Horizontal" and root["shares"] == [3.0, 2.0]
    flight_view, tabs = root["children"]
    assert tabs["kind"] == "Tabs"
    assert [tab["name"] for tab in tabs["children"]] == TABS + ["Realism"] * realism + ["Learning"] * learning
    assert all(tab["kind"] == "Vertical" for tab in tabs["children"])
    if camera:  # the camera's 2-D view under the 3-D view, three fifths of the height for the 3-D view
        assert flight_view["kind"] == "Vertical" and flight_view["shares"] == [3.0, 2.0]
        flight_view, camera_view = flight_view["children"]
        assert camera_view["kind"] == "2D" and camera_view["origin"] == f"/{CAMERA_ENTITY}"
        assert camera_view["name"] == f"Camera ({DEFAULT_CAMERA})"  # the camera sims.output.render draws from
    assert flight_view["kind"] == "3D" and flight_view["origin"] == "/world"
    assert flight_view["name"] == (TITLE if camera else "Flight")
    # The flown path is shown from the start (no lower bound) up to the time cursor (offset 0).
    assert flight_view["overrides"] == {"/world/flown_path": [{"timeline": "sim_time",
                                                               "range": {"start": None, "end": 0}}]}


def test_every_plotted_entity_is_in_one_view_titled_with_its_series_and_unit(flight, tmp_path):
    path = _write(flight, tmp_path, title=TITLE)
    static, temporal = store(path)
    plotted = {entity for entity, columns in temporal.items() if "Scalars:scalars" in columns}
    series = [view for view in views(layout(path)) if view["kind"] == "TimeSeries"]
    shown: list[str] = []
    for view in series:
        origin = view["origin"]
        if view["query"] == ["$origin/**"]:
            inside = [e for e in plotted if e == origin or e.startswith(origin + "/")]
        else:  # a view of some of its origin's children
            inside = list(view["query"])
            assert all(e.startswith(origin + "/") for e in inside)
        assert inside, f"{view['name']}: nothing recorded under {origin}"
        shown += inside
        unit = next((UNITS[k] for k in sorted(UNITS, key=len, reverse=True) if origin.startswith(k)), None)
        names = static.get((origin, "SeriesLines:names"))
        if origin.startswith(("/position/", "/attitude/")):  # flown against reference: "x vs x_d (m)"
            assert view["name"] == f"{names[0]} vs {names[1]} ({unit})"
        elif unit is not None:
            assert view["name"].endswith(f" ({unit})") and len(view["name"]) > len(unit) + 3, view["name"]
    assert sorted(shown) == sorted(plotted)  # every plotted entity, each in one view
    # The learning tab cites where each signal is defined in the paper.
    learning = {view["origin"]: view["name"] for view in series if view["origin"].lstrip("/") in
                ("critic_signal", "consequent_norm", "learning_rate")}
    assert learning == {"/critic_signal": "Critic signal r (Eq. 13)", "/consequent_norm": "Consequent norm |(a, b, c)|",
                        "/learning_rate": "Learning rate (Table 7)"}
    assert {view["name"] for view in series if view["origin"] in ("/error", "/rotor_speeds", "/disturbance",
                                                                  "/controls", "/controls/U1")} == {
        "Tracking error (m)", "Rotor speeds and Omega_max (rad/s)", "Disturbance m_x (N m)", "U2, U3, U4 (N m)",
        "U1 (N)"}
    assert {view["name"] for view in series if view["origin"].startswith(("/measured", "/wind"))} == {
        "Measured minus true position (m)", "Measured minus true attitude (rad)", "Wind velocity (m/s)"}


def test_each_series_is_named_once_per_column_and_coloured_by_what_it_is(flight, tmp_path):
    static, temporal = store(_write(flight, tmp_path))
    width = {entity: len(columns["Scalars:scalars"][0]) for entity, columns in temporal.items()
             if "Scalars:scalars" in columns}
    expected = {**{f"/position/{a}": [a, f"{a}_d"] for a in "xyz"},
                **{f"/attitude/{n}": [n, f"{n}_d"] for n in ("phi", "theta", "psi")},
                **{f"/controls/U{i}": [f"U{i}"] for i in range(1, 5)},
                "/error/position": ["e_x", "e_y", "e_z"],
                "/rotor_speeds": [f"Omega_{i}" for i in range(1, 5)] + ["Omega_max"],
                "/disturbance/m_x": ["m_x"], "/wind": ["w_x", "w_y", "w_z"],
                "/measured/position": ["x", "y", "z"], "/measured/attitude": ["phi", "theta", "psi"]}
    for entity, names in expected.items():
        assert static[(entity, "SeriesLines:names")] == names, entity
        assert width[entity] == len(names), entity  # one name a column
    blue = rgba(static[("/world/flown_path", "LineStrips3D:colors")][0])
    grey = lambda c: c[0] == c[1] == c[2]  # noqa: E731
    assert not grey(blue) and blue[2] == max(blue[:3])
    for entity in [f"/position/{a}" for a in "xyz"] + [f"/attitude/{n}" for n in ("phi", "theta", "psi")]:
        flown, reference = map(rgba, static[(entity, "SeriesLines:colors")])
        assert flown == blue and grey(reference) and reference[0] > 0, entity  # flown blue, reference grey
    for entity in ("/error/position", "/wind", "/measured/position", "/measured/attitude"):
        colours = [rgba(c)[:3] for c in static[(entity, "SeriesLines:colors")]]
        assert [int(np.argmax(c)) for c in colours] == [0, 1, 2], entity  # x red, y green, z blue
    for entity in ("/world/reference_path", "/world/quadrotor/frame"):
        colour = rgba(static[(entity, "LineStrips3D:colors")][0])
        assert grey(colour) and 0 < colour[0] < 255, entity
    for entity in ("/world/reference_path", "/world/flown_path", "/world/quadrotor/frame"):
        (radius,) = static[(entity, "LineStrips3D:radii")]
        assert 0.01 <= radius <= 0.05, entity  # a few cm: thin beside a path of metres, visible


def test_the_airframe_and_its_thrust_arrows_sit_on_the_rotors_twenty_times_enlarged(flight, tmp_path):
    model = load_model()
    rotors = np.array([model.site(f"rotor{i}").pos for i in range(1, 5)]) * 20.0  # README: drawn 20x
    static, temporal = store(_write(flight, tmp_path))
    strips = np.array(static[("/world/quadrotor/frame", "LineStrips3D:strips")])
    # the frame is the two diagonals joining opposite rotors (1-4 and 2-3, as in the XML)
    diagonals = {frozenset(map(tuple, np.round(s, 5))) for s in strips}
    assert diagonals == {frozenset({tuple(np.round(rotors[0], 5)), tuple(np.round(rotors[3], 5))}),
                         frozenset({tuple(np.round(rotors[1], 5)), tuple(np.round(rotors[2], 5))})}
    origins = np.array(temporal["/world/quadrotor/thrust"]["Arrows3D:origins"], dtype=float)
    assert origins.shape == (flight.n_periods, 4, 3)
    np.testing.assert_allclose(origins, np.broadcast_to(rotors, origins.shape), rtol=1e-6)  # float32
    # the world is z-up (MuJoCo's gravity along -z), right-handed
    assert np.asarray(model.opt.gravity)[2] < 0
    directions = rr.components.ViewCoordinates.RIGHT_HAND_Z_UP.coordinates
    assert [d.name for d in directions] == ["Right", "Forward", "Up"]  # x right, y forward, z up
    assert static[("/world", "ViewCoordinates:xyz")] == [[int(d.value) for d in directions]]
    ref = np.array(static[("/world/reference_path", "LineStrips3D:strips")][0])
    np.testing.assert_allclose(ref, flight.reference_position, rtol=1e-6, atol=1e-7)  # the flight's, by default
    other = flight.reference_position[::2] + 1.0
    static, _ = store(_write(flight, tmp_path, "other.rrd", reference_path=other))
    np.testing.assert_allclose(np.array(static[("/world/reference_path", "LineStrips3D:strips")][0]), other,
                               rtol=1e-6)


def test_parameters_scale_the_drawing_and_the_rotor_limit(flight, tmp_path):
    params = dataclasses.replace(PARAMS, arm_moment=2 * PARAMS.arm_moment, thrust_coefficient=3 * PARAMS.thrust_coefficient,
                                 rotor_speed_max_rpm=PARAMS.rotor_speed_max_rpm / 2)
    static, temporal = store(_write(flight, tmp_path, params=params))
    strips = np.array(static[("/world/quadrotor/frame", "LineStrips3D:strips")])
    np.testing.assert_allclose(np.abs(strips[..., :2]), 20 * params.arm_moment, rtol=1e-6)
    vectors = np.array(temporal["/world/quadrotor/thrust"]["Arrows3D:vectors"], dtype=float)
    np.testing.assert_allclose(vectors[:, :, 2], params.thrust_coefficient * flight.rotor_speeds**2 * 10.0, rtol=1e-6)
    speeds = np.array(temporal["/rotor_speeds"]["Scalars:scalars"], dtype=float)
    np.testing.assert_array_equal(speeds[:, 4], params.rotor_speed_max)
    assert params.rotor_speed_max != PARAMS.rotor_speed_max


def test_a_recording_without_learning_or_realism_holds_no_such_entity(flight, tmp_path):
    static, temporal = store(_write(plain(flight), tmp_path))
    groups = ("/critic_signal", "/consequent_norm", "/learning_rate", "/measured", "/wind")
    assert not [e for e in temporal if e.startswith(groups)]
    assert not [key for key in static if key[0].startswith(groups)]
    static, temporal = store(_write(flight, tmp_path, "all.rrd"))
    assert {f"/{g}/{a}" for g in ("critic_signal", "consequent_norm", "learning_rate") for a in AXIS_ORDER} <= set(temporal)


def test_the_title_names_the_recording_and_an_application_id_can_be_given(flight, tmp_path):
    path = _write(flight, tmp_path, title=TITLE, application_id="other_app")
    static, _ = store(path)
    assert static[("/__properties", "RecordingInfo:name")] == [TITLE]
    (entry,) = RrdReader(str(path)).recordings()
    assert entry.application_id == "other_app"
    (entry,) = RrdReader(str(_write(flight, tmp_path, "default.rrd"))).recordings()
    assert entry.application_id == recording.APPLICATION_ID
    static, _ = store(tmp_path / "default.rrd")
    assert ("/__properties", "RecordingInfo:name") not in static  # no title: no name sent


def test_a_recorder_writes_its_layout_title_and_application(flight, tmp_path):
    path = tmp_path / "rec.rrd"
    with Recorder(title=TITLE, learning=True, realism=True, reference_path=flight.reference_position.tolist(),
                  path=str(path), camera=True, application_id="recorder_app") as recorder:
        recorder.log(result_rows(flight, 0, 10))
        recorder.log(result_rows(flight, 10, 10))  # an empty chunk is nothing: the next may start anywhere after
        recorder.log(result_rows(flight, 10, flight.n_periods))
        recorder.log_frames(*_frames())
    recorder.close()  # a second close does nothing
    root = layout(path)
    assert [tab["name"] for tab in root["children"][1]["children"]] == TABS + ["Realism", "Learning"]
    flight_view, camera_view = root["children"][0]["children"]
    assert flight_view["name"] == TITLE and camera_view["origin"] == f"/{CAMERA_ENTITY}"
    static, temporal = store(path)
    assert static[("/__properties", "RecordingInfo:name")] == [TITLE]
    assert (RrdReader(str(path)).recordings()[0]).application_id == "recorder_app"
    assert len(temporal["/position/x"]["Scalars:scalars"]) == flight.n_periods
    np.testing.assert_allclose(np.array(static[("/world/reference_path", "LineStrips3D:strips")][0]),
                               flight.reference_position, rtol=1e-6, atol=1e-7)
    with pytest.raises(RuntimeError, match="^this Recorder is closed$"):
        recorder.log_frames(*_frames())


def test_a_recorder_without_learning_realism_or_camera_shows_only_the_flight_tabs(flight, tmp_path):
    path = tmp_path / "rec.rrd"
    with Recorder(title=TITLE, learning=False, realism=False, reference_path=flight.reference_position,
                  path=path) as recorder:
        recorder.log(plain(flight))
    root = layout(path)
    assert root["children"][0]["kind"] == "3D"
    assert [tab["name"] for tab in root["children"][1]["children"]] == TABS
    assert (RrdReader(str(path)).recordings()[0]).application_id == recording.APPLICATION_ID


def test_out_of_order_chunks_are_refused_with_both_times(flight, tmp_path):
    with Recorder(title=TITLE, learning=True, realism=True, reference_path=flight.reference_position,
                  path=tmp_path / "r.rrd") as recorder:
        recorder.log(result_rows(flight, 10, 20))
        message = (f"chunk starts at t = {flight.time[19]:g} s, not after the last one logged "
                   f"(t = {flight.time[19]:g} s): log each period once, in order")
        with pytest.raises(ValueError) as error:
            recorder.log(result_rows(flight, 19, 25))  # its first period was logged already
        assert str(error.value) == message
        recorder.log(result_rows(flight, 20, 25))  # the next period is fine


@pytest.mark.parametrize(("images", "message"), [
    (np.zeros((2, 8, 8), np.uint8), r"^frames must be \(m, H, W, 3\) uint8 RGB, got \(2, 8, 8\) uint8$"),
    (np.zeros((2, 8, 8, 4), np.uint8), r"got \(2, 8, 8, 4\) uint8$"),
    (np.zeros((2, 8, 8, 3), np.float32), r"got \(2, 8, 8, 3\) float32$"),
    (np.zeros((3, 8, 8, 3), np.uint8), r"^need one time per frame, got \(2,\) times for 3 frames$"),
])
def test_malformed_frames_are_refused(flight, tmp_path, images, message):
    with Recorder(title=TITLE, learning=False, realism=False, reference_path=flight.reference_position,
                  path=tmp_path / "r.rrd", camera=True) as recorder:
        with pytest.raises(ValueError, match=message):
            recorder.log_frames([0.0, 0.1], images)


def test_no_frames_log_nothing_and_frame_times_are_seconds(flight, tmp_path):
    path = tmp_path / "r.rrd"
    with Recorder(title=TITLE, learning=False, realism=False, reference_path=flight.reference_position,
                  path=path, camera=True) as recorder:
        recorder.log_frames(np.zeros(0), np.zeros((0, 8, 8, 3), np.uint8))
    assert not [key for key in store(path)[1] if key.startswith(f"/{CAMERA_ENTITY}")]
    path = tmp_path / "f.rrd"
    with Recorder(title=TITLE, learning=False, realism=False, reference_path=flight.reference_position,
                  path=path, camera=True) as recorder:
        recorder.log_frames([0, 1], _frames(2)[1])  # integer seconds
    times = []
    for chunk, columns, batch in _chunks(path, "recording"):
        if chunk.entity_path == f"/{CAMERA_ENTITY}":
            times += batch.column("sim_time").cast(pa.int64()).to_pylist()
            assert columns["EncodedImage:media_type"] == [["image/jpeg"]] * 2
    assert times == [0, 1_000_000_000]


# ------------------------------------------------------------------------------------- spawning a viewer
@pytest.fixture
def fake_spawn(monkeypatch):
    """rerun's spawn replaced: records its arguments and returns the pid the test sets."""
    calls = []

    def spawn(**kwargs):
        calls.append(kwargs)
        return fake_spawn_pid[0]

    fake_spawn_pid = [None]
    import rerun._spawn
    monkeypatch.setattr(rerun._spawn, "_spawn_viewer", spawn)
    monkeypatch.setenv("DISPLAY", ":99")
    return calls, fake_spawn_pid


def test_a_viewer_is_spawned_on_rerun_s_port_with_the_venv_s_viewer(fake_spawn, monkeypatch):
    calls, pid = fake_spawn
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        pid[0] = sleeper.pid
        recording._spawn_viewer()  # a viewer that keeps running: no error
    finally:
        sleeper.kill()
        sleeper.wait()
    (call,) = calls
    default_port = inspect.signature(_real_spawn).parameters["port"].default
    assert call["port"] == default_port == recording.SPAWN_PORT  # Rerun's default port
    beside = Path(sys.executable).with_name("rerun")
    assert call["executable_path"] == (str(beside) if beside.is_file() else None)
    assert call["hide_welcome_screen"] is True
    monkeypatch.setattr(sys, "executable", "/nonexistent/python")
    pid[0] = None  # rerun found no viewer to start: nothing to wait for
    recording._spawn_viewer()
    assert calls[-1]["executable_path"] is None


def test_a_viewer_that_exits_at_start_is_one_line_and_wayland_counts_as_a_display(fake_spawn, monkeypatch):
    calls, pid = fake_spawn
    monkeypatch.delenv("DISPLAY")
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    done = subprocess.Popen([sys.executable, "-c", "pass"])
    while done.poll() is None:  # poll reaps it: its pid is no longer a process
        pass
    pid[0] = done.pid
    with pytest.raises(ViewerUnavailable, match=r"^the Rerun viewer exited at start \(no usable display\?\); on a "):
        recording._spawn_viewer()


def test_exited_tells_a_finished_child_from_a_running_one():
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        assert recording._exited(child.pid) is False
    finally:
        child.kill()
        child.wait()  # reaped: the pid exists no more
    assert recording._exited(child.pid) is True
    quick = subprocess.Popen([sys.executable, "-c", "pass"])
    for _ in range(500):  # our child, once it has exited: waitpid reaps it and says so (within 5 s)
        if recording._exited(quick.pid):
            break
        time.sleep(0.01)
    else:
        pytest.fail("an exited child was never seen as exited")
    # A process that is not our child (a grandchild whose parent has exited) and is alive: asked with
    # signal 0, which checks without delivering anything (the sleeper survives the question).
    parent = subprocess.run([sys.executable, "-c", "import subprocess, sys; print(subprocess.Popen("
                             "[sys.executable, '-c', 'import time; time.sleep(30)'], stdin=subprocess.DEVNULL, "
                             "stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True).pid)"],
                            capture_output=True, text=True, check=True)
    grandchild = int(parent.stdout)
    state = lambda: Path(f"/proc/{grandchild}/stat").read_text().rsplit(")", 1)[1].split()[0]  # noqa: E731
    try:
        assert recording._exited(grandchild) is False
        time.sleep(0.2)
        assert state() in "SR"  # still sleeping (or running): the question delivered no signal (SIGHUP kills)
    finally:
        import os
        import signal
        os.kill(grandchild, signal.SIGKILL)


_real_spawn = __import__("rerun._spawn", fromlist=["_spawn_viewer"])._spawn_viewer


class _FakeGrpcSink:
    """Stands for ``rr.GrpcSink`` (which would connect): remembers its URL."""

    def __init__(self, url):
        self.url = url


@pytest.fixture
def network_sinks(monkeypatch, tmp_path):
    """The gRPC sinks a Recorder asks for, by URL; the stream gets a file sink in their place."""
    urls = []
    original = rr.RecordingStream.set_sinks

    def set_sinks(self, *sinks, **kwargs):
        files = [s for s in sinks if not isinstance(s, _FakeGrpcSink)]
        urls.extend(s.url for s in sinks if isinstance(s, _FakeGrpcSink))
        return original(self, *(files or [rr.FileSink(str(tmp_path / "network.rrd"))]), **kwargs)

    monkeypatch.setattr(recording.rr, "GrpcSink", _FakeGrpcSink)
    monkeypatch.setattr(rr.RecordingStream, "set_sinks", set_sinks)
    return urls


@pytest.mark.parametrize("url", ["rerun://127.0.0.1:9/proxy", "rerun+http://127.0.0.1:9/proxy",
                                 "rerun+https://example.org/proxy"])
def test_connect_streams_to_the_url_given_in_each_rerun_scheme(flight, network_sinks, url):
    Recorder(title=TITLE, learning=False, realism=False, reference_path=flight.reference_position,
             connect=url).close()
    assert network_sinks == [url]


def test_spawn_streams_to_the_spawned_viewer_and_a_file_as_well(flight, network_sinks, fake_spawn, tmp_path):
    calls, _ = fake_spawn
    path = tmp_path / "both.rrd"
    with Recorder(title=TITLE, learning=False, realism=False, reference_path=flight.reference_position,
                  path=path, spawn=True) as recorder:
        recorder.log(plain(flight))
    assert network_sinks == [f"rerun+http://127.0.0.1:{recording.SPAWN_PORT}/proxy"] and len(calls) == 1
    assert len(store(path)[1]["/position/x"]["Scalars:scalars"]) == flight.n_periods


def test_recorder_messages_in_full(flight):
    with pytest.raises(ValueError, match=r"^a Recorder needs at least one sink: a path, spawn=True or a connect "
                                         r"URL$"):
        Recorder(title=TITLE, learning=False, realism=False, reference_path=flight.reference_position)
    with pytest.raises(ValueError, match=r"^connect URL must look like rerun\+http://127.0.0.1:9876/proxy, got "
                                         r"'http://h:1'$"):
        Recorder(title=TITLE, learning=False, realism=False, reference_path=flight.reference_position,
                 connect="http://h:1")


def test_a_recorder_draws_with_the_parameters_given(flight, tmp_path):
    params = dataclasses.replace(PARAMS, arm_moment=3 * PARAMS.arm_moment)
    path = tmp_path / "p.rrd"
    with Recorder(title=TITLE, learning=False, realism=False, reference_path=flight.reference_position,
                  path=path, params=params) as recorder:
        recorder.log(plain(flight))
    strips = np.array(store(path)[0][("/world/quadrotor/frame", "LineStrips3D:strips")])
    np.testing.assert_allclose(np.abs(strips[..., :2]), 20 * params.arm_moment, rtol=1e-6)


def test_each_recording_has_its_own_id(flight, tmp_path):
    """Two recordings open side by side in one viewer must not merge: each gets a fresh recording id."""
    ids = {RrdReader(str(_write(plain(flight), tmp_path, f"{i}.rrd"))).recordings()[0].recording_id
           for i in range(2)}
    for i in range(2):
        with Recorder(title=TITLE, learning=False, realism=False, reference_path=flight.reference_position,
                      path=tmp_path / f"r{i}.rrd") as recorder:
            recorder.log(plain(flight))
        ids.add(RrdReader(str(tmp_path / f"r{i}.rrd")).recordings()[0].recording_id)
    assert len(ids) == 4


def test_labels_are_sent_once_and_the_first_segment_is_a_point(flight, tmp_path):
    """Streamed in chunks, each static label (the realism tab's too) is sent once, not once a chunk; the
    flown path's first segment joins the first position to itself."""
    path = tmp_path / "c.rrd"
    with Recorder(title=TITLE, learning=True, realism=True, reference_path=flight.reference_position,
                  path=path) as recorder:
        for start in range(0, flight.n_periods, 7):
            recorder.log(result_rows(flight, start, start + 7))
    sent: dict[str, int] = {}
    for chunk, columns, _ in _chunks(path, "recording"):
        if chunk.is_static and "SeriesLines:names" in columns:
            sent[chunk.entity_path] = sent.get(chunk.entity_path, 0) + len(columns["SeriesLines:names"])
    assert sent["/wind"] == 1 and sent["/measured/position"] == 1 and sent["/measured/attitude"] == 1
    assert set(sent.values()) == {1}
    segments = np.array(store(path)[1]["/world/flown_path"]["LineStrips3D:strips"], dtype=float)
    np.testing.assert_allclose(segments[0, 0], [flight.position[0]] * 2, rtol=1e-6)
    assert np.abs(flight.position[1] - flight.position[0]).max() > 1e-6  # the second position is elsewhere


def test_frames_are_jpegs_at_quality_85(flight, tmp_path):
    """docs/watching.md: JPEG at quality 85. libjpeg scales its standard luminance table (DC entry 16) by
    200 - 2 q percent for q >= 50: 30 % at 85, so the DC quantiser is (16 * 30 + 50) // 100 = 5."""
    import io

    from PIL import Image

    path = _write(plain(flight), tmp_path, frames=_frames(1))
    (blob,) = [rows[0] for chunk, columns, _ in _chunks(path, "recording")
               if chunk.entity_path == f"/{CAMERA_ENTITY}" for rows in columns["EncodedImage:blob"]]
    image = Image.open(io.BytesIO(bytes(blob)))
    assert image.format == "JPEG" and image.quantization[0][0] == (16 * (200 - 2 * 85) + 50) // 100


def test_the_side_panels_open_collapsed_so_the_views_fill_the_window(flight, tmp_path):
    path = _write(plain(flight), tmp_path)
    states = {}
    for chunk, columns, _ in _chunks(path, "blueprint"):
        for name in ("PanelBlueprint:state", "TimePanelBlueprint:state"):
            if name in columns:
                states[chunk.entity_path] = columns[name][-1]
    collapsed = int(rr.blueprint.components.PanelState.Collapsed.value)
    assert states == {"/blueprint_panel": [collapsed], "/selection_panel": [collapsed], "/time_panel": [collapsed]}


def test_every_label_belongs_to_an_entity_that_holds_data(flight, tmp_path):
    """No static label (series names, colours) for an entity the recording sends nothing to."""
    static, temporal = store(_write(flight, tmp_path))
    labelled = {entity for entity, component in static if component.startswith("SeriesLines:")}
    assert labelled <= set(temporal), sorted(labelled - set(temporal))
    assert {e for e in temporal if "Scalars:scalars" in temporal[e]} - labelled == {
        f"/{g}/{a}" for g in ("critic_signal", "consequent_norm", "learning_rate") for a in AXIS_ORDER}
