"""Rerun files read back equal the trace; the blueprint and entity paths are as documented."""

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from smcsim import scenarios as sc
from smcsim import viz
from smcsim.cli import main
from smcsim.sim.engine import simulate
from smcsim.viz.rerun_log import lyapunov


@pytest.fixture(autouse=True)
def strict_rerun():
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


@pytest.fixture
def no_spawn(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a viewer was spawned")

    monkeypatch.setattr(rr, "spawn", refuse)
    monkeypatch.setattr(rr.RecordingStream, "spawn", refuse)


def read(path):
    """{entity path: [record batches]} of the file's recording."""
    out: dict[str, list] = {}
    reader = RrdReader(str(path))
    for chunk in reader.stream().to_chunks():
        out.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return out, reader


def column(batches, name):
    """Concatenated (time, values) of one component over a path's temporal chunks."""
    times, values = [], []
    for rb in batches:
        if "sim_time" not in rb.schema.names or name not in rb.schema.names:
            continue
        times += (rb.column("sim_time").cast(pa.int64()).to_numpy() * 1e-9).tolist()
        values += rb.column(name).to_pylist()
    return np.array(times), values


def swingup_trace(tmp_path):
    config = sc.load("cartpole-swingup", {"duration": 4.0})
    setup = sc.build(config, "swingup")
    result = simulate(setup.spec, setup.controller)
    path = tmp_path / "swingup.rrd"
    with viz.open_recording(rrd=path) as recording:
        viz.log_run(recording.stream, result, label="swingup", model=setup.plant.model)
        recording.stream.send_blueprint(viz.blueprint("mujoco", "cart-pole (3-D)"))
        assert recording.url is None
        assert not path.exists()  # the file appears whole, when the recording closes
    return result, path


def test_logged_arrays_equal_the_trace(tmp_path, no_spawn):
    result, path = swingup_trace(tmp_path)
    data, _ = read(path)
    checks = {
        "/states/swingup/output": result.output[0],
        "/states/swingup/cart_position": result.state_of("cart_position_m")[0],
        "/error/swingup/e": result.error[0],
        "/sliding/swingup/s": result.sliding[0],
        "/control/swingup/u": result.control[0],
        "/control/swingup/u_eq": result.control_eq[0],
        "/control/swingup/applied": result.applied[0],
        "/lyapunov/swingup/V": lyapunov(result)[0],
    }
    for entity, expected in checks.items():
        t, values = column(data[entity], "Scalars:scalars")
        finite = np.isfinite(expected)
        np.testing.assert_allclose(t, result.time[finite], atol=1e-9, err_msg=entity)
        got = np.array([v[0] for v in values])
        np.testing.assert_allclose(got, expected[finite], rtol=1e-6, atol=1e-6, err_msg=entity)
    # the cart moves with the trace: its transform is the slider position
    t, translation = column(data["/scene/swingup/cart"], "Transform3D:translation")
    np.testing.assert_allclose(np.array(translation)[:, 0, 0], result.state[0, :, 0], atol=1e-5)
    assert len(t) == result.time.size
    t, quat = column(data["/scene/swingup/pole"], "Transform3D:quaternion")
    quat = np.array(quat)[:, 0]
    angle = 2 * np.arctan2(quat[:, 1], quat[:, 3])  # about +y
    np.testing.assert_allclose(np.cos(angle), np.cos(result.state[0, :, 1]), atol=1e-5)


def test_phase_portrait_and_events(tmp_path, no_spawn):
    result, path = swingup_trace(tmp_path)
    data, _ = read(path)
    t, positions = column(data["/phase/swingup/state"], "Points2D:positions")
    ok = np.isfinite(result.error_rate[0])
    np.testing.assert_allclose(
        np.array(positions)[:, 0],
        np.stack([result.error[0][ok], -result.error_rate[0][ok]], 1),
        rtol=1e-6,
        atol=1e-6,
    )
    assert "/phase/swingup/sliding_line" in data
    t, texts = column(data["/events/swingup"], "TextLog:text")
    texts = [text[0] for text in texts]
    assert texts[0] == "swingup: start in swing-up"
    assert "swingup: swing-up -> capture" in texts and "swingup: capture -> balance" in texts
    switch = t[texts.index("swingup: swing-up -> capture")]
    k = round(switch / result.control_period)
    assert result.mode[0, k] == 1 and result.mode[0, k - 1] == 0


def test_entity_paths_and_blueprint_are_present(tmp_path, no_spawn):
    _, path = swingup_trace(tmp_path)
    data, reader = read(path)
    roots = {p.split("/")[1] for p in data if p != "/__properties"}
    assert roots == set(viz.ENTITY_ROOTS)
    for entity in (
        "/sliding/swingup/phi_upper",
        "/control/limits/upper",
        "/states/track/upper",
        "/scene/world/rail",
        "/scene/swingup/pole/pole",
        "/scene/swingup/cart/cart",
        "/scene/world/track_limits",
        "/disturbance/swingup/d",
        "/lyapunov/swingup/V_dot",
        "/error/swingup/e_dot",
    ):
        assert entity in data, entity
    assert len(reader.blueprints()) == 1


def test_compare_overlays_each_controller(tmp_path, capsys, no_spawn):
    path = tmp_path / "cmp.rrd"
    assert main(["compare", "vdp-track", "--set", "duration=1", "--rrd", str(path)]) == 0
    assert f"wrote {path}" in capsys.readouterr().out
    data, reader = read(path)
    for controller in ("pid", "smc", "pid-smc-eq", "pid-smc"):
        assert f"/states/{controller}/output" in data
        assert f"/control/{controller}/u" in data
    assert "/scene/pid-smc/state" in data and len(reader.blueprints()) == 1


def test_tank_picture(tmp_path, no_spawn):
    path = tmp_path / "tank.rrd"
    assert main(["run", "tank-leak", "--set", "duration=20", "--rrd", str(path)]) == 0
    data, _ = read(path)
    assert "/scene/tank/outline" in data
    _, strips = column(data["/scene/pid-smc/level"], "LineStrips2D:strips")
    assert len(strips) == 2000  # one level line per control period (0.01 s)
    assert "/scene/pid-smc/inflow" in data


def test_headless_run_writes_and_returns(tmp_path, capsys, no_spawn):
    path = tmp_path / "run.rrd"
    assert main(["run", "cartpole-swingup", "--set", "duration=3", "--rrd", str(path)]) in (0, 1)
    assert path.stat().st_size > 0


def test_bad_sinks_are_clear_errors(tmp_path, capsys, no_spawn):
    assert main(["run", "vdp-track", "--rrd", str(tmp_path / "missing" / "x.rrd")]) == 2
    assert "folder" in capsys.readouterr().err
    # nothing listens on this port
    assert main(["run", "vdp-track", "--connect", "rerun+http://127.0.0.1:9/proxy"]) == 2
    assert "no Rerun viewer listening" in capsys.readouterr().err


def test_cartpole_scene_needs_the_model():
    result = sc.run(sc.load("cartpole-balance", {"duration": 0.1}))
    rec = rr.RecordingStream("test")
    with pytest.raises(ValueError, match="needs the compiled MuJoCo model"):
        viz.log_scene(rec, result, label="x")
