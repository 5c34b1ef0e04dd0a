"""experiments/paper/animate.py: its trajectory is drive_fn's, it writes a GIF of the frames asked for, and bad
input exits 2 with one line on stderr (`main`'s return value, which the script exits with)."""

import numpy as np
import pytest
from PIL import Image

import jaxgran
from jaxgran import evaluation, materials, physics

import experiment_scripts

GENOME = "110100001011110111010000001000"
SHORT = ["--set", "steps=600", "--set", "record_start=300"]  # window 300: w = 10 is inside [7.9, 1190]

animate = experiment_scripts.load("animate")


@pytest.mark.slow  # recorded trajectories: half a minute or more on 2 cores
@pytest.mark.parametrize("preset, case", [("physical", "11"), ("gecco2022", "01")])
def test_trajectory_is_drive_fns(preset, case):
    """Every disk recorded; the output disk's x is drive_fn's record with all pairs (Verlet list too)."""
    scene = jaxgran.preset(preset, steps=600, record_start=300, frequencies=(10.0,))
    bits = materials.validate(GENOME, scene).bits[0]
    rest = evaluation.relax(bits, scene)[0].position[0]
    k = physics.stiffness(bits.astype(scene.dtype), scene)
    amplitudes = np.array([scene.amplitude * int(b) for b in case])
    w = np.array([10.0])
    trajectory = rest + np.asarray(animate.displacements_fn(scene)(rest, k, w, amplitudes))
    assert trajectory.shape == (scene.window, scene.n_disks, 2)
    kb = physics.stiffness(bits[:, None].astype(scene.dtype), scene)
    bin0 = np.array([[scene.frequency_bin(10.0) // 1]], np.int32)
    reference = physics.drive_fn(scene.replace(candidate_shells=None), record=True)(
        rest[..., None], kb, w[:, None], amplitudes[:, None], bin0)
    np.testing.assert_allclose(trajectory[:, scene.output_disk, 0], np.asarray(reference.record)[:, 0],
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(trajectory[-1], np.asarray(reference.position)[..., 0], rtol=0, atol=1e-12)
    driven = scene.input_disks[case.index("1")]
    assert np.ptp(trajectory[:, driven, 0]) > scene.amplitude  # the driven input swings


def test_writes_a_gif(tmp_path, capsys, monkeypatch):
    out = tmp_path / "short.gif"
    code = animate.main(["--genome", GENOME, *SHORT, "--frames", "5", "--periods", "1", "--dpi", "40",
                         "--out", str(out)])
    assert code == 0
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == 5
        frames = []
        for i in range(gif.n_frames):
            gif.seek(i)
            frames.append(np.asarray(gif.convert("RGB")))
    assert not np.array_equal(frames[0], frames[2])  # it moves
    assert "5 frames" in capsys.readouterr().out
    # the run is recorded once, beside the animation: drawn again from it, nothing simulated, the same frames
    recorded = np.load(tmp_path / "short.npz")
    assert recorded["positions"].shape == (300, 30, 2) and str(recorded["case"]) == "11"
    monkeypatch.setattr(animate, "vibrate", lambda *a, **k: pytest.fail("simulated again"))
    again = tmp_path / "again.gif"
    assert animate.main(["--trajectory", str(tmp_path / "short.npz"), *SHORT, "--frames", "5", "--periods", "1",
                         "--dpi", "40", "--out", str(again)]) == 0
    with Image.open(out) as first, Image.open(again) as second:
        for i in range(5):
            first.seek(i)
            second.seek(i)
            assert np.array_equal(np.asarray(first.convert("RGB")), np.asarray(second.convert("RGB")))
    assert not (tmp_path / "again.npz").exists()


def test_a_trajectory_of_another_scene_exits_2(tmp_path, capsys):
    scene = jaxgran.physical()
    vib = animate.Vibration(np.zeros((30, 2)), np.zeros((300, 30, 2)), np.arange(300.0), np.zeros(30, np.int8), "11",
                            10.0, True, True)
    animate.save(vib, tmp_path / "v.npz")
    back = animate.load(tmp_path / "v.npz", scene.replace(steps=600, record_start=300, frequencies=(10.0,)))
    assert (back.case, back.w, back.converged) == ("11", 10.0, True) and np.array_equal(back.positions, vib.positions)
    assert animate.main(["--trajectory", str(tmp_path / "v.npz"), "--out", str(tmp_path / "v.gif")]) == 2
    err = capsys.readouterr().err
    assert "--trajectory" in err and "window" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("args, says", [
    (["--genome", GENOME[:-1]], "30 characters"),
    (["--genome", GENOME[:-1] + "2"], "'0' or '1'"),
    (["--genome", GENOME, "--case", "00"], "--case"),
    (["--genome", GENOME, "--case", "12"], "--case"),
    (["--genome", GENOME, "--frequency", "5000"], "--frequency"),
    (["--genome", GENOME, "--frequency", "0.1"], "--frequency"),
    (["--genome", GENOME, "--frames", "1"], "--frames"),
    (["--genome", GENOME, "--magnify", "-3"], "--magnify"),
    (["--genome", GENOME, "--set", "nosuch=1"], "nosuch"),
    (["--genome", GENOME, "--out", "x.png"], ".gif or .mp4"),
    (["--out", "x.gif"], "--genome"),
])
def test_bad_input_exits_2(args, says, capsys):
    argv = args if "--out" in args else args + ["--out", "x.gif"]
    assert animate.main(argv) == 2
    err = capsys.readouterr().err
    assert says in err and len(err.strip().splitlines()) == 1, err


def test_mp4_without_ffmpeg_exits_2(capsys, monkeypatch):
    monkeypatch.setattr(animate.animation.writers, "is_available", lambda name: name != "ffmpeg")
    assert animate.main(["--genome", GENOME, "--out", "x.mp4"]) == 2
    err = capsys.readouterr().err
    assert "ffmpeg" in err and len(err.strip().splitlines()) == 1

