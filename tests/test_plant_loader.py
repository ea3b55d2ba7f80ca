"""models.loader: what each argument compiles into the model, its errors, and the cache of the packaged model.

Files other than the packaged one are never cached, so a copy of models/quadrotor.xml in a temporary folder
is compiled afresh on every load: these tests see the compiler's work, not a cached copy.
"""

from __future__ import annotations

import shutil

import mujoco
import numpy as np
import pytest

from models import loader
from models.loader import MODEL_PATH, PAYLOAD_BODY, ModelLoadError, load_model


@pytest.fixture
def model_copy(tmp_path):
    path = tmp_path / "quadrotor.xml"
    shutil.copyfile(MODEL_PATH, path)
    return path


def test_the_defaults_compile_the_file_as_written(model_copy):
    plain = mujoco.MjModel.from_xml_path(str(model_copy))
    model = load_model(model_copy)
    assert (model.nuserdata, model.nbody, model.nu) == (plain.nuserdata, plain.nbody, plain.nu)
    with pytest.raises(KeyError):
        model.body(PAYLOAD_BODY)
    assert load_model(model_copy, reserve_userdata=0).nuserdata == plain.nuserdata


@pytest.mark.parametrize("reserve", [1, 7])
def test_reserved_userdata_follows_the_files_own(tmp_path, reserve):
    path = tmp_path / "own_userdata.xml"
    path.write_text("<mujoco><size nuserdata='3'/><worldbody><body name='quadrotor'><freejoint name='root'/>"
                    "<geom size='0.1'/></body></worldbody></mujoco>")
    assert load_model(path).nuserdata == 3
    assert load_model(path, reserve_userdata=reserve).nuserdata == 3 + reserve


def test_a_negative_reservation_is_refused_naming_it(model_copy):
    with pytest.raises(ValueError, match=r"^reserve_userdata must be >= 0 doubles, got -1$"):
        load_model(model_copy, reserve_userdata=-1)


@pytest.mark.parametrize("reserve", [0, 5])
@pytest.mark.parametrize("mass, position", [(0.012, (0.01, -0.02, -0.03)), (1.0, (0.0, 0.0, -0.05))])
def test_a_payload_is_a_point_mass_child_of_the_quadrotor_where_it_was_put(model_copy, reserve, mass, position):
    plain = mujoco.MjModel.from_xml_path(str(model_copy))
    model = load_model(model_copy, reserve_userdata=reserve, payload_mass=mass, payload_position=position)
    assert model.nbody == plain.nbody + 1 and model.nuserdata == plain.nuserdata + reserve
    body = model.body(PAYLOAD_BODY)
    assert body.parentid[0] == model.body("quadrotor").id
    assert body.mass[0] == mass
    np.testing.assert_array_equal(body.pos, position)
    np.testing.assert_array_equal(body.ipos, 0.0)  # the mass sits at pos, not at pos again
    np.testing.assert_array_equal(body.inertia, 0.0)  # a point mass
    # the vehicle's whole mass: m_q + m_p
    quad = model.body("quadrotor").id
    assert model.body_subtreemass[quad] == pytest.approx(plain.body_subtreemass[quad] + mass, rel=1e-12)


def test_a_zero_payload_adds_no_body(model_copy):
    plain = mujoco.MjModel.from_xml_path(str(model_copy))
    assert load_model(model_copy, reserve_userdata=4, payload_mass=0.0).nbody == plain.nbody


def test_a_malformed_file_gives_mujocos_message_on_one_line_after_the_path(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco><worldbody><body><geom typ='sphere'/></body></worldbody></mujoco>")
    # compiled as written (from_xml_path) or with userdata reserved (MjSpec): each MuJoCo message, on one line
    for reserve, compile_ in ((0, mujoco.MjModel.from_xml_path), (3, lambda p: mujoco.MjSpec.from_file(p).compile())):
        with pytest.raises(ValueError) as raw:
            compile_(str(path))
        assert "typ" in str(raw.value)  # MuJoCo names the bad attribute
        with pytest.raises(ModelLoadError) as error:
            load_model(path, reserve_userdata=reserve)
        assert str(error.value) == f"cannot load quadrotor model {path}: {' '.join(str(raw.value).split())}"
        assert "\n" not in str(error.value)


def test_the_packaged_model_is_compiled_once_per_set_of_arguments(monkeypatch):
    compiled = []
    compile_ = loader._compile
    monkeypatch.setattr(loader, "_COMPILED", {})
    monkeypatch.setattr(loader, "_compile", lambda *args: compiled.append(args[1:]) or compile_(*args))
    first = load_model(reserve_userdata=4)
    second = load_model(reserve_userdata=4)
    assert len(compiled) == 1 and second is not first and second.nuserdata == first.nuserdata
    load_model(reserve_userdata=4, payload_mass=0.02)
    load_model(reserve_userdata=4, payload_mass=0.02)
    assert compiled == [(4, 0.0, (0.0, 0.0, 0.0)), (4, 0.02, (0.0, 0.0, 0.0))]


def test_other_files_are_compiled_on_every_load(monkeypatch, model_copy):
    compiled = []
    compile_ = loader._compile
    monkeypatch.setattr(loader, "_COMPILED", {})
    monkeypatch.setattr(loader, "_compile", lambda *args: compiled.append(args[0]) or compile_(*args))
    load_model(model_copy)
    load_model(model_copy)
    assert compiled == [model_copy, model_copy] and loader._COMPILED == {}


def test_the_cache_holds_at_most_its_size(monkeypatch):
    monkeypatch.setattr(loader, "_COMPILED", {})
    sizes = []
    for k in range(loader._CACHE_SIZE + 1):
        load_model(reserve_userdata=k)
        sizes.append(len(loader._COMPILED))
    assert sizes == [*range(1, loader._CACHE_SIZE + 1), 1]  # full: cleared before the next one goes in
