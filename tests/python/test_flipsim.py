"""The Python module (src/python): scenes, a frame loop that writes what `flipsim run` writes, particle
and obstacle edits, and run() with on_frame. Run by ctest (label "python") as
    PYTHONPATH=build/python FLIPSIM_BIN=build/flipsim /usr/bin/python3 -m pytest tests/python
"""
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import flipsim

FLIPSIM_BIN = os.environ.get("FLIPSIM_BIN", "build/flipsim")
SOURCE_DIR = pathlib.Path(__file__).resolve().parents[2]

# A small dam break with attributes (ids, colours) and APIC, so the particle files carry every
# kind of channel; a paddle obstacle for the pose test comes in separately.
SCENE = {
    "domain": {"min": [0, 0, 0], "max": [1, 1, 1], "resolution": 20},
    "solver": {"transfer": "apic"},
    "liquids": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.6, 1], "color": [0.2, 0.4, 0.9]}],
    "output": {"fps": 30, "frames": 6, "particle_attributes": ["id", "age", "color"], "preview": {"enabled": False}},
}


def write_scene(tmp_path, scene=SCENE, name="s.json"):
    path = tmp_path / name
    path.write_text(json.dumps(scene))
    return path


def cli(*args):
    return subprocess.run([FLIPSIM_BIN, *map(str, args)], capture_output=True, text=True)


def particle_files(out, frames):
    return [(pathlib.Path(out) / "particles" / ("frame_%04d.ply" % k)).read_bytes() for k in range(frames + 1)]


def test_scene_round_trip(tmp_path):
    scene = flipsim.Scene.from_file(SOURCE_DIR / "scenes" / "dam_break.json", {"solver.flip_ratio": 0.6,
                                                                               "liquids.0.velocity": [1, 0, 0]})
    text = scene.to_json()
    again = flipsim.Scene.from_json(text, name="dam_break.json")
    assert again.to_json() == text
    data = json.loads(text)
    assert data["solver"]["flip_ratio"] == 0.6
    assert data["liquids"][0]["velocity"] == [1, 0, 0]
    assert scene.name == "dam_break" and scene.frames == data["output"]["frames"]


def test_bad_input_raises_value_error_naming_the_key(tmp_path):
    with pytest.raises(ValueError, match="domian"):
        flipsim.Scene.from_json('{"domian": {}}')
    with pytest.raises(ValueError, match="flip_ratio"):
        flipsim.Scene.from_file(write_scene(tmp_path), {"solver.flip_ratio": 7})
    with pytest.raises(ValueError, match="nonexistent.json"):
        flipsim.Scene.from_file(tmp_path / "nonexistent.json")
    sim = flipsim.Simulation(flipsim.Scene.from_file(write_scene(tmp_path)))
    with pytest.raises(ValueError, match="shape"):
        sim.set_particles(np.zeros((4, 2), np.float32), np.zeros((4, 3), np.float32))
    with pytest.raises(ValueError, match="finite"):
        sim.set_particles(np.full((1, 3), np.nan, np.float32), np.zeros((1, 3), np.float32))
    with pytest.raises(ValueError, match="outside the domain"):
        sim.set_particles(np.full((1, 3), 2.0, np.float32), np.zeros((1, 3), np.float32))
    with pytest.raises(ValueError, match="obstacle 5"):
        sim.set_obstacle_pose(5, [0, 0, 0])


def test_a_python_loop_writes_the_particle_files_of_flipsim_run(tmp_path):
    path = write_scene(tmp_path)
    r = cli("run", path, "--out", tmp_path / "cli", "-q")
    assert r.returncode == 0, r.stderr
    reference = particle_files(tmp_path / "cli", 6)
    sim = flipsim.Simulation(flipsim.Scene.from_file(path))
    assert sim.particle_ply() == reference[0]
    for k in range(1, 7):
        stats = sim.advance_frame()
        assert stats["frame"] == k and sim.frame == k
        assert sim.particle_ply() == reference[k], "frame %d" % k
    # The stats dict has stats.csv's columns, in its order.
    header = (tmp_path / "cli" / "stats.csv").read_text().splitlines()[0].split(",")
    assert list(stats) == header
    # flipsim.run writes the same files as the CLI, byte for byte.
    assert flipsim.run(flipsim.Scene.from_file(path), str(tmp_path / "py")) == 0
    assert particle_files(tmp_path / "py", 6) == reference


def test_positions_are_the_files_order_and_set_particles_takes_half(tmp_path):
    sim = flipsim.Simulation(flipsim.Scene.from_file(write_scene(tmp_path)), threads=2)
    sim.advance_frame()
    pos, vel = sim.positions, sim.velocities
    assert pos.shape == vel.shape == (sim.particle_count, 3) and pos.dtype == np.float32
    sim.set_particles(pos[::2], vel[::2])
    assert sim.particle_count == (len(pos) + 1) // 2
    for _ in range(3):
        sim.advance_frame()
    p = sim.positions
    assert np.isfinite(p).all()
    assert (p > 0).all() and (p < 1).all()


def test_set_obstacle_pose_moves_a_paddle_that_pushes_the_liquid(tmp_path):
    scene = dict(SCENE)
    scene["liquids"] = [{"shape": "box", "min": [0, 0, 0], "max": [1, 0.4, 1]}]
    scene["obstacles"] = [{"shape": "box", "min": [0.1, 0.0, 0.0], "max": [0.16, 0.6, 1.0]}]
    scene["output"] = dict(SCENE["output"], particle_attributes=[])

    def mean_vx(move):
        sim = flipsim.Simulation(flipsim.Scene.from_json(json.dumps(scene)))
        for k in range(1, 5):
            if move:
                sim.set_obstacle_pose(0, [0.05 * k, 0, 0])  # 1.5 m/s along +x
            sim.advance_frame()
        v = sim.velocities
        return float(v[:, 0].mean()), float(np.abs(v).max())

    still, _ = mean_vx(False)
    pushed, top = mean_vx(True)
    assert abs(still) < 0.01
    assert pushed > 0.05 and top > 0.5
    # Only static and keyframed obstacles take a pose.
    scene["obstacles"][0]["motion"] = {"type": "rigid", "density": 500}
    sim = flipsim.Simulation(flipsim.Scene.from_json(json.dumps(scene)))
    with pytest.raises(ValueError, match="rigid body"):
        sim.set_obstacle_pose(0, [0.1, 0, 0])


def test_on_frame_false_leaves_a_checkpoint_that_resume_continues_bit_for_bit(tmp_path):
    path = write_scene(tmp_path)
    r = cli("run", path, "--out", tmp_path / "whole", "-q")
    assert r.returncode == 0, r.stderr
    seen = []

    def on_frame(frame, stats):
        seen.append((frame, stats["frame"]))
        return frame < 3

    assert flipsim.run(flipsim.Scene.from_file(path), str(tmp_path / "o"), on_frame=on_frame) == 3
    assert seen == [(1, 1), (2, 2), (3, 3)]
    assert (tmp_path / "o" / "checkpoint" / "frame_0003.ckpt").exists()
    assert not (tmp_path / "o" / "particles" / "frame_0004.ply").exists()
    r = cli("run", "--resume", tmp_path / "o", "-q")
    assert r.returncode == 0, r.stderr
    assert particle_files(tmp_path / "o", 6) == particle_files(tmp_path / "whole", 6)


def test_an_exception_in_on_frame_stops_the_run_and_is_raised(tmp_path):
    def on_frame(frame, stats):
        raise KeyError("from on_frame")

    with pytest.raises(KeyError, match="from on_frame"):
        flipsim.run(flipsim.Scene.from_file(write_scene(tmp_path)), str(tmp_path / "o"), frames=3, on_frame=on_frame)
    assert (tmp_path / "o" / "checkpoint" / "frame_0001.ckpt").exists()


def test_sweep_runs_each_combination_as_flipsim_run_does(tmp_path):
    scene = dict(SCENE, output=dict(SCENE["output"], frames=2))
    path = write_scene(tmp_path, scene)
    rows = flipsim.sweep(path, vary={"solver.seed": [1, 2]}, out=tmp_path / "sw", jobs=2, flipsim=FLIPSIM_BIN)
    assert [r["status"] for r in rows] == ["done", "done"]
    assert [r["run"] for r in rows] == ["seed=1", "seed=2"]
    assert rows[1]["solver.seed"] == "2"
    assert (tmp_path / "sw" / "jobs.txt").read_text().count(" run ") == 2
    flipsim.run(flipsim.Scene.from_file(path, {"solver.seed": 2}), tmp_path / "by_hand")
    assert particle_files(tmp_path / "sw" / "seed=2", 2) == particle_files(tmp_path / "by_hand", 2)
    with pytest.raises(ValueError, match="did you mean"):
        flipsim.sweep(path, vary={"solver.sed": [1, 2]}, out=tmp_path / "bad", flipsim=FLIPSIM_BIN)
