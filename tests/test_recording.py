"""The Rerun recorder: what a recording holds, read back from the .rrd file."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from mobman_mj.chunks import allocate
from mobman_mj.dims import TWO_LINK, Dims
from mobman_mj.loop import Event
from mobman_mj.paper import SURFACE_SCENE, run_paper
from mobman_mj.plant import Plant
from mobman_mj.recording import POSE_EVERY, Recorder, entity_paths, plots, series

#: the seed's robot's (these tests run its scenes)
ENTITY_PATHS, PLOTS, SERIES = entity_paths(TWO_LINK), plots(TWO_LINK), series(TWO_LINK)

CHUNK = 500


@pytest.fixture(scope="module")
def run2s():
    """A real 2 s paper run: its rows (full arrays) and the plant."""
    tr, _ = run_paper("adaptive_robust", duration_s=2.0)
    rows = {k: v[: tr.steps].copy() for k, v in tr.arrays.items()}
    return rows, tr.steps, tr.dt, Plant.from_mjcf(SURFACE_SCENE)


@pytest.fixture(autouse=True)
def strict():
    was = rr.strict_mode()
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(was)


def feed(rec: Recorder, rows: dict, start: int, stop: int, chunk: int = CHUNK) -> None:
    for s in range(start, stop, chunk):
        e = min(s + chunk, stop)
        # views of a scratch copy, overwritten after the call as the loop's chunk buffer is
        scratch = {k: v[s:e].copy() for k, v in rows.items()}
        rec.write(scratch, s)
        for v in scratch.values():
            v.fill(0)


def read(path: Path) -> dict[str, list]:
    """entity path -> its chunks (rerun.chunk.Chunk), temporal and static."""
    store = RrdReader(path).stream().collect()
    out: dict[str, list] = {}
    for c in store.stream():
        out.setdefault(c.entity_path.lstrip("/"), []).append(c)
    return out


def temporal(chunks: list, column: str) -> tuple[np.ndarray, np.ndarray, list]:
    """(step, sim_time ns, values) of one component over an entity's temporal chunks, sorted by step."""
    steps, times, vals = [], [], []
    for c in chunks:
        if c.is_static:
            continue
        rb = c.to_record_batch()
        steps.append(rb.column("step").to_numpy())
        times.append(rb.column("sim_time").cast("int64").to_numpy())
        vals.extend(rb.column(column).to_pylist())
    step, t = np.concatenate(steps), np.concatenate(times)
    order = np.argsort(step, kind="stable")
    return step[order], t[order], [vals[i] for i in order]


@pytest.fixture(scope="module")
def recording(run2s, tmp_path_factory):
    rows, n, dt, plant = run2s
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    rec = Recorder(path, plant=plant, title="test run", dims=TWO_LINK)
    rec.begin(dt=dt, total_steps=n)
    feed(rec, rows, 0, n)
    rec.event(Event(0.25, 250, "contact_lost", "synthetic: the tip left the surface"))
    rec.event(Event(0.30, 300, "saturation_start", "synthetic: torque clipped"))
    rec.end(status="completed", reason="")
    return read(path), rows, n, plant


def test_entity_paths(recording):
    ents, _, _, _ = recording
    expected = {ENTITY_PATHS[k] for k in ("contact_point", "contact_force", "events", "summary")}
    expected |= set(PLOTS)
    for b in ("platform", "wheel_R", "wheel_L", "link1", "link2"):
        expected.add(ENTITY_PATHS["body"].format(body=b))
    expected |= {"world/robot/link2/tip", "world/robot/link1/link1", "world/robot/platform/chassis"}
    expected |= {"world/scene/floor", "world/scene/surface"}
    missing = expected - set(ents)
    assert not missing, missing


def test_one_row_per_step_and_values(recording):
    ents, rows, n, _ = recording
    for (path, k), (col, i) in SERIES.items():
        step, t, vals = temporal(ents[path], "Scalars:scalars")
        assert np.array_equal(step, np.arange(n)), path
        assert np.array_equal(t, np.round(rows["t"] * 1e9).astype(np.int64)), path
        assert all(len(x) == len(PLOTS[path]) for x in vals), path
        v = np.array([x[k] for x in vals])
        if col == "e_zeta":
            ref = rows["zeta"][:, i] - rows["zeta_d"][:, i]
        else:
            ref = rows[col] if i is None else rows[col][:, i]
        np.testing.assert_array_equal(v, ref, err_msg=f"{path}[{k}]")
    # one picked step, by hand
    step, _, vals = temporal(ents["plots/zeta/y"], "Scalars:scalars")
    assert vals[1234][0] == rows["zeta"][1234, 0] and vals[1234][1] == rows["zeta_d"][1234, 0]


def test_both_timelines(recording):
    ents, _, _, _ = recording
    for path in ("plots/zeta/y", "world/robot/platform", "world/contact/force", "events"):
        for c in ents[path]:
            if not c.is_static:
                assert set(c.timeline_names) >= {"sim_time", "step"}, path


def test_body_poses_follow_qpos(recording):
    """The 3D scene every POSE_EVERY steps: the platform's pose is its free joint's qpos, and link 2's is
    MuJoCo's kinematics at that step (Rerun stores translations and quaternions as float32)."""
    ents, rows, n, plant = recording
    poses = np.arange(0, n, POSE_EVERY)
    step, _, trans = temporal(ents["world/robot/platform"], "Transform3D:translation")
    _, _, quat = temporal(ents["world/robot/platform"], "Transform3D:quaternion")
    assert np.array_equal(step, poses)
    np.testing.assert_allclose(np.array(trans)[:, 0], rows["qpos"][poses, :3], rtol=1e-6, atol=1e-7)
    q = rows["qpos"][poses, 3:7] / np.linalg.norm(rows["qpos"][poses, 3:7], axis=1, keepdims=True)
    np.testing.assert_allclose(np.array(quat)[:, 0], q[:, [1, 2, 3, 0]], atol=1e-7)
    m = plant.model
    d = mujoco.MjData(m)
    step, _, trans = temporal(ents["world/robot/link2"], "Transform3D:translation")
    b = m.body("link2").id
    for i in (0, len(step) // 2, len(step) - 1):
        d.qpos[:] = rows["qpos"][step[i]]
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(np.array(trans[i][0]), d.xpos[b], rtol=1e-6, atol=1e-6)


def test_contact_arrow_only_in_contact(recording):
    ents, rows, n, _ = recording
    poses = np.arange(0, n, POSE_EVERY)
    step, _, vec = temporal(ents["world/contact/force"], "Arrows3D:vectors")
    _, _, orig = temporal(ents["world/contact/force"], "Arrows3D:origins")
    assert np.array_equal(step, poses)
    inc = rows["in_contact"][poses]
    assert [len(v) for v in vec] == [int(x) for x in inc]
    k = int(np.flatnonzero(inc)[len(np.flatnonzero(inc)) // 2])
    np.testing.assert_allclose(orig[k][0], rows["contact_pos"][poses[k]])
    assert vec[k][0][2] == pytest.approx(0.05 * rows["lambda_h"][poses[k]])  # along the surface normal +z


def test_events_as_text(recording):
    ents, _, n, _ = recording
    step, _, text = temporal(ents["events"], "TextLog:text")
    flat = [x[0] for x in text]
    assert "contact_lost: synthetic: the tip left the surface" in flat
    assert "saturation_start: synthetic: torque clipped" in flat
    assert flat[-1] == "end: completed"
    assert step[flat.index("contact_lost: synthetic: the tip left the surface")] == 250
    assert step[-1] == n - 1
    summary = [c for c in ents["run/summary"] if c.is_static][-1].to_record_batch()
    assert "status: completed" in summary.column("TextDocument:text").to_pylist()[-1][0]


def test_exception_mid_run_leaves_a_readable_file(run2s, tmp_path):
    rows, n, dt, plant = run2s
    path = tmp_path / "crash.rrd"
    sent = 3 * CHUNK

    def doomed(rec: Recorder) -> None:
        rec.begin(dt=dt, total_steps=n)
        feed(rec, rows, 0, sent)
        raise RuntimeError("boom")

    rec = Recorder(path, plant=plant, send_rows=700, dims=TWO_LINK)  # some rows sent, some still buffered at the raise
    with pytest.raises(RuntimeError, match="boom"):
        try:
            doomed(rec)
        finally:
            rec.end(status="aborted", reason="RuntimeError: boom")
    rec.end(status="aborted", reason="again")  # a second end is a no-op
    ents = read(path)
    step, _, vals = temporal(ents["plots/zeta/y"], "Scalars:scalars")
    assert np.array_equal(step, np.arange(sent))
    np.testing.assert_array_equal([v[0] for v in vals], rows["zeta"][:sent, 0])
    _, _, text = temporal(ents["events"], "TextLog:text")
    assert text[-1][0] == "end: aborted (RuntimeError: boom)"


def test_context_manager_and_straddling_chunks(run2s, tmp_path):
    rows, n, dt, plant = run2s
    path = tmp_path / "ctx.rrd"
    with pytest.raises(ValueError, match="bad"), Recorder(path, plant=plant, send_rows=400, dims=TWO_LINK) as rec:
        rec.begin(dt=dt, total_steps=n)
        feed(rec, rows, 0, 1300, chunk=300)  # chunks straddle the buffer's 400-row sends
        raise ValueError("bad")
    ents = read(path)
    step, _, vals = temporal(ents["plots/torque"], "Scalars:scalars")
    assert np.array_equal(step, np.arange(1300))
    np.testing.assert_array_equal(np.array(vals), rows["tau"][:1300])
    _, _, text = temporal(ents["events"], "TextLog:text")
    assert text[-1][0] == "end: error (ValueError: bad)"


def test_end_without_begin_and_bad_send_rows(run2s, tmp_path):
    _, _, _, plant = run2s
    Recorder(tmp_path / "never.rrd", plant=plant, dims=TWO_LINK).end(status="aborted", reason="failed before begin")
    assert not (tmp_path / "never.rrd").exists()
    with pytest.raises(ValueError, match="send_rows"):
        Recorder(tmp_path / "x.rrd", plant=plant, send_rows=0, dims=TWO_LINK)


# -- any robot: one series per zeta coordinate and actuator named from dims; the scene from the model's bodies ----

SEVEN = Dims(arm=tuple(f"arm_{i}" for i in range(1, 8)), dependent=3, along="x")


def test_paths_and_plots_are_built_once_per_robot():
    assert entity_paths(TWO_LINK) is entity_paths(TWO_LINK) and plots(TWO_LINK) is plots(TWO_LINK)
    assert [p for p in plots(SEVEN) if p.startswith("plots/zeta/")] == [f"plots/zeta/{c}" for c in SEVEN.zeta_names]


@pytest.fixture(scope="module")
def tiago_recording(tmp_path_factory):
    """A recording of synthetic 7-joint rows on TIAGo's MuJoCo model: the arm's joints and the platform move."""
    from mobman_mj.robots import get
    from mobman_mj.robots.mujoco_model import arm_qpos_addresses, build_model

    desc = get("tiago")
    model = build_model(desc)
    n = 1200
    rows = allocate(n, model.nq, 0, SEVEN)
    t = np.arange(n) * 1e-3
    rows["t"][:] = t
    rows["qpos"][:] = model.qpos0
    rows["qpos"][:, 0] = 0.2 * t  # the free joint's x
    arm = arm_qpos_addresses(model, desc)
    rows["qpos"][:, arm] = 0.3 * np.sin(np.outer(t, np.arange(1, 8)))
    rows["zeta_d"][:] = np.sin(np.outer(t, np.arange(1, SEVEN.nz + 1)))
    rows["zeta"][:] = rows["zeta_d"] + 0.01 * np.arange(1, SEVEN.nz + 1)
    rows["tau"][:] = np.cos(np.outer(t, np.arange(1, SEVEN.ntau + 1)))
    rows["lambda_h"][:] = 5.0
    rows["in_contact"][:] = True
    rows["contact_pos"][:] = [0.25, -0.6, 0.72]
    rows["c_hat"][:] = np.nan
    rows["delta"][:] = np.nan
    path = tmp_path_factory.mktemp("rec7") / "tiago.rrd"
    rec = Recorder(path, plant=SimpleNamespace(model=model), title="tiago", dims=SEVEN, send_rows=500)
    rec.begin(dt=1e-3, total_steps=n)
    feed(rec, rows, 0, n, chunk=300)
    rec.end(status="completed", reason="")
    return read(path), rows, n, model


def test_a_seven_joint_recording_reads_back_with_its_names(tiago_recording):
    ents, rows, n, _model = tiago_recording
    paths = entity_paths(SEVEN)
    assert {paths[f"zeta_{c}"] for c in SEVEN.zeta_names} <= set(ents)
    assert "plots/zeta/y" not in ents and "plots/zeta/arm_4" not in ents  # no 2-link name; arm_4 is dependent
    for (path, k), (col, i) in series(SEVEN).items():
        if path.startswith("plots/adapt/"):
            assert all(c.is_static for c in ents[path])  # NaN estimates: only their style sent
            continue
        step, _, vals = temporal(ents[path], "Scalars:scalars")
        assert np.array_equal(step, np.arange(n)), path
        v = np.array([x[k] for x in vals])
        ref = (
            rows["zeta"][:, i] - rows["zeta_d"][:, i]
            if col == "e_zeta"
            else rows[col]
            if i is None
            else rows[col][:, i]
        )
        np.testing.assert_array_equal(v, ref, err_msg=f"{path}[{k}]")
    _, _, vals = temporal(ents["plots/torque"], "Scalars:scalars")
    assert all(len(x) == SEVEN.ntau for x in vals)
    names = next(c for c in ents["plots/torque"] if c.is_static).to_record_batch().column("SeriesLines:names")
    assert names.to_pylist()[0] == list(SEVEN.tau_names)


def test_a_seven_joint_scene_is_the_models_bodies_meshes_included(tiago_recording):
    ents, rows, n, model = tiago_recording
    for b in ("base_footprint", "wheel_right_link", "arm_1_link", "arm_7_link", "wrist_ft_link"):
        assert f"world/robot/{b}" in ents, b
    assert {"world/scene/floor", "world/scene/surface", "world/robot/wrist_ft_link/tip"} <= set(ents)
    meshes = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    assert meshes  # the platform's collision mesh
    for g in meshes:
        body = model.body(model.geom_bodyid[g]).name
        path = f"world/robot/{body}/{model.geom(g).name or f'geom{g}'}"
        rb = next(c for c in ents[path] if c.is_static).to_record_batch()
        verts = np.array(rb.column("Mesh3D:vertex_positions").to_pylist()[0])
        faces = np.array(rb.column("Mesh3D:triangle_indices").to_pylist()[0])
        k = model.geom_dataid[g]
        assert verts.shape == (model.mesh_vertnum[k], 3) and faces.shape == (model.mesh_facenum[k], 3)
        assert faces.min() == 0 and faces.max() == len(verts) - 1
    # the last arm link's pose is MuJoCo's kinematics at each pose step; the force arrow along the table's +z
    d = mujoco.MjData(model)
    step, _, trans = temporal(ents["world/robot/arm_7_link"], "Transform3D:translation")
    assert np.array_equal(step, np.arange(0, n, POSE_EVERY))
    for i in (0, len(step) - 1):
        d.qpos[:] = rows["qpos"][step[i]]
        mujoco.mj_kinematics(model, d)
        np.testing.assert_allclose(np.array(trans[i][0]), d.xpos[model.body("arm_7_link").id], rtol=1e-6, atol=1e-6)
    _, _, vec = temporal(ents["world/contact/force"], "Arrows3D:vectors")
    np.testing.assert_allclose(vec[0][0], [0.0, 0.0, 5.0 * 0.05], atol=1e-6)


def test_a_recorder_refuses_rows_of_another_robot(run2s, tmp_path):
    rows, n, dt, plant = run2s
    rec = Recorder(tmp_path / "x.rrd", plant=plant, dims=SEVEN)
    rec.begin(dt=dt, total_steps=n)
    with pytest.raises(ValueError, match="zeta"):
        rec.write({k: v[:10] for k, v in rows.items()}, 0)
    rec.end(status="aborted", reason="wrong robot")
