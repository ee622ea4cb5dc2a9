"""The Python API against the CLI: same pixels, same bytes, same errors."""

import json
import os
import shutil
import subprocess
import threading

import numpy as np
import pytest

import murk
from conftest import FIXTURES, need, run_cli

SMOKE = FIXTURES / "scenes" / "vdb_smoke.toml"
VDB = FIXTURES / "vdb" / "smoke_blob.vdb"
SPP = 2


def exr_planes(openexr, path):
    """Every channel of a flat EXR as float32 (H, W) arrays, by name."""
    with openexr.File(str(path), separate_channels=True) as f:
        return {name: np.asarray(ch.pixels, dtype=np.float32) for name, ch in f.channels().items()}


@pytest.fixture(scope="module")
def smoke():
    return murk.load(SMOKE, asset_root=FIXTURES)


@pytest.fixture(scope="module")
def smoke_result(smoke):
    return murk.render(smoke, spp=SPP, seed=3)


def test_arrays_equal_the_cli_exr(tmp_path, murk_bin, openexr, smoke_result):
    out = tmp_path / "cli.exr"
    run_cli(murk_bin, "render", SMOKE, "-o", out, "--spp", SPP, "--seed", 3, "--asset-root", FIXTURES)
    planes = exr_planes(openexr, out)
    res = smoke_result
    assert res["beauty"].shape == (128, 128, 4) and res["beauty"].dtype == np.float32
    for i, c in enumerate("RGBA"):
        np.testing.assert_array_equal(res["beauty"][..., i], planes[c])
    checked = 1
    for name in res.aovs:
        if name in ("beauty", "Z"):
            continue
        for i, c in enumerate("RGB"):
            np.testing.assert_array_equal(res[name][..., i], planes[f"{name}.{c}"])
        checked += 1
    assert checked >= 3, res.aovs
    if "Z" in res:
        assert res["Z"].shape == (128, 128, 1)
        np.testing.assert_array_equal(res["Z"][..., 0], planes["Z"])
    # A render that lit nothing would pass the equalities above too.
    assert float(res["beauty"][..., :3].mean()) > 0.01


def test_write_exr_gives_the_cli_bytes(tmp_path, murk_bin, smoke_result):
    cli = tmp_path / "cli.exr"
    run_cli(murk_bin, "render", SMOKE, "-o", cli, "--spp", SPP, "--seed", 3, "--asset-root", FIXTURES)
    py = tmp_path / "py.exr"
    smoke_result.write_exr(py)
    assert py.read_bytes() == cli.read_bytes()


def test_shadow_lights_are_the_cli_stats_lines(tmp_path, murk_bin, smoke_result):
    # Not run_cli: its --quiet silences --stats.
    cli = subprocess.run([str(murk_bin), "render", str(SMOKE), "-o", str(tmp_path / "s.exr"), "--spp", str(SPP),
                          "--seed", "3", "--asset-root", str(FIXTURES), "--stats"],
                         capture_output=True, text=True, check=True)
    # Each delta light's deep-map search, then each volume and light's outcome.
    heads = ("murk: stats: shadow cache light[", "murk: stats: shadow cache volume[")
    lines = [l.split("murk: stats: ", 1)[1] for l in cli.stderr.splitlines() if l.startswith(heads)]
    assert any(l.startswith("shadow cache volume[") for l in lines)
    assert smoke_result.stats["shadow_lights"] == lines


def test_motion_false_is_no_motion(tmp_path, murk_bin, smoke):
    text = SMOKE.read_text().replace(
        "[camera]\n",
        '[camera]\nshutter = [0, 1]\ntransform = [{ t = 0 }, { t = 1, translate = [0.5, 0, 0] }]\n', 1)
    moving = tmp_path / "moving.toml"
    moving.write_text(text.replace("../vdb/", str(FIXTURES / "vdb") + "/"))
    scene = murk.load(moving, asset_root=FIXTURES)
    blurred = murk.render(scene, spp=1, seed=2)["beauty"]
    still = murk.render(scene, spp=1, seed=2, motion=False)["beauty"]
    np.testing.assert_array_equal(still, murk.render(smoke, spp=1, seed=2)["beauty"])
    assert not np.array_equal(blurred, still)
    cli = tmp_path / "cli.exr"
    run_cli(murk_bin, "render", moving, "-o", cli, "--spp", 1, "--seed", 2, "--no-motion",
            "--asset-root", FIXTURES)
    out = tmp_path / "py.exr"
    murk.render(scene, spp=1, seed=2, motion=False).write_exr(out)
    assert out.read_bytes() == cli.read_bytes()


def test_motion_vectors_are_the_cli_motion_channels(tmp_path, murk_bin, openexr):
    text = SMOKE.read_text().replace(
        "[camera]\n",
        '[camera]\nshutter = [0, 1]\ntransform = [{ t = 0 }, { t = 1, translate = [0.5, 0, 0] }]\n', 1)
    text = text.replace("[film]\n", "[film]\nmotion_vectors = true\n", 1)
    assert "motion_vectors = true" in text
    moving = tmp_path / "moving.toml"
    moving.write_text(text.replace("../vdb/", str(FIXTURES / "vdb") + "/"))
    res = murk.render(murk.load(moving, asset_root=FIXTURES), spp=1, seed=2)
    mv = res["motion"]
    assert mv.shape == (128, 128, 2)
    cli = tmp_path / "cli.exr"
    run_cli(murk_bin, "render", moving, "-o", cli, "--spp", 1, "--seed", 2, "--asset-root", FIXTURES)
    planes = exr_planes(openexr, cli)
    np.testing.assert_array_equal(mv[..., 0], planes["motion.u"])
    np.testing.assert_array_equal(mv[..., 1], planes["motion.v"])
    # The camera slides: the smoke it sees moves, so not every vector is 0.
    assert float(np.abs(mv[..., 0]).max()) > 0.1


def test_shutter_and_motion_vectors_arguments_are_the_scene_keys(tmp_path):
    keys = '[camera]\ntransform = [{ t = 0 }, { t = 1, translate = [0.5, 0, 0] }]\n'
    base = SMOKE.read_text().replace("../vdb/", str(FIXTURES / "vdb") + "/")
    plain = tmp_path / "keys.toml"
    plain.write_text(base.replace("[camera]\n", keys, 1))
    keyed = tmp_path / "open.toml"
    keyed.write_text(base.replace("[camera]\n", keys + "shutter = [0, 1]\n", 1)
                     .replace("[film]\n", "[film]\nmotion_vectors = true\n", 1))
    by_args = murk.render(murk.load(plain, asset_root=FIXTURES, shutter=(0, 1)), spp=1, seed=2,
                          motion_vectors=True)
    by_file = murk.render(murk.load(keyed, asset_root=FIXTURES), spp=1, seed=2)
    assert "motion" in by_args.aovs
    for name in ("beauty", "motion"):
        np.testing.assert_array_equal(by_args[name], by_file[name])
    off = murk.render(murk.load(keyed, asset_root=FIXTURES), spp=1, seed=2, motion_vectors=False)
    assert "motion" not in off.aovs
    with pytest.raises(murk.MurkError, match="shutter"):
        murk.load(plain, asset_root=FIXTURES, shutter=(1, 0))
    with pytest.raises(ValueError, match="shutter"):
        murk.load(plain, asset_root=FIXTURES, shutter=(0, 1, 2))


def test_arrays_are_not_copied_twice(smoke_result):
    a, b = smoke_result["beauty"], smoke_result["beauty"]
    assert a is b and a.flags["C_CONTIGUOUS"]
    # The buffer is the Rust vector's, kept alive by its container: numpy
    # did not allocate (and copy into) memory of its own.
    assert not a.flags["OWNDATA"] and a.base is not None


def test_same_seed_same_image_at_any_thread_count(smoke):
    one = murk.render(smoke, spp=1, seed=5, threads=1)["beauty"]
    two = murk.render(smoke, spp=1, seed=5, threads=2)["beauty"]
    other = murk.render(smoke, spp=1, seed=6, threads=2)["beauty"]
    np.testing.assert_array_equal(one, two)
    assert not np.array_equal(one, other)


def test_crop_and_aov_selection(smoke, smoke_result):
    res = murk.render(smoke, spp=SPP, seed=3, crop=(0.25, 0.75, 0.5, 1.0), aovs=["beauty", "transmittance"])
    assert res.aovs == ["beauty", "transmittance"]
    assert res["beauty"].shape == (64, 64, 4)
    assert res.stats["data_window"] == (32, 96, 64, 128)
    np.testing.assert_array_equal(res["beauty"], smoke_result["beauty"][64:128, 32:96])
    with pytest.raises(KeyError):
        res["emission"]
    with pytest.raises(murk.MurkError, match="not an AOV"):
        murk.render(smoke, spp=1, aovs=["nope"])


def test_progress_reports_and_false_cancels(smoke):
    calls = []

    def progress(done, total):
        calls.append((done, total))

    murk.render(smoke, spp=SPP, progress=progress)
    assert calls and calls[-1] == (128 * 128, 128 * 128)
    assert all(a[0] <= b[0] for a, b in zip(calls, calls[1:]))

    with pytest.raises(murk.MurkError, match="cancelled"):
        murk.render(smoke, spp=256, progress=lambda d, t: False)


def test_an_exception_in_the_callback_cancels_and_propagates(smoke):
    class Stop(Exception):
        pass

    def progress(done, total):
        raise Stop("from the callback")

    with pytest.raises(Stop):
        murk.render(smoke, spp=256, progress=progress)


def test_the_gil_is_released_while_rendering(smoke):
    ticks = []
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks.append(1)
            stop.wait(0.005)

    t = threading.Thread(target=tick)
    t.start()
    try:
        murk.render(smoke, spp=16, threads=1)
    finally:
        stop.set()
        t.join()
    assert len(ticks) > 5


def test_errors_are_the_cli_line(tmp_path, murk_bin):
    missing = tmp_path / "missing.toml"
    cli = run_cli(murk_bin, "render", missing, "-o", tmp_path / "x.exr", check=False)
    assert cli.returncode == 2
    line = cli.stderr.strip().splitlines()[-1].removeprefix("murk: error: ")
    with pytest.raises(murk.MurkError) as e:
        murk.load(missing)
    assert str(e.value) == line
    bad = tmp_path / "bad.toml"
    bad.write_text(SMOKE.read_text().replace("spp = 8", "spp = 8\nspp_typo = 1"))
    with pytest.raises(murk.MurkError, match="spp_typo"):
        murk.load(bad, asset_root=FIXTURES)
    assert not (tmp_path / "x.exr").exists()


def test_info_is_the_cli_json(murk_bin):
    cli = run_cli(murk_bin, "info", VDB, "--json", "--stats")
    assert murk.info(VDB, stats=True) == json.loads(cli.stdout)
    grids = murk.info(VDB)["grids"]
    assert any(g["name"] == "density" for g in grids)


def test_info_reads_assets_under_asset_root():
    with pytest.raises(murk.MurkError, match="asset-root"):
        murk.info(SMOKE)
    assert murk.info(SMOKE, asset_root=FIXTURES)["volumes"] == 1


def test_convert_writes_and_lists_its_files(tmp_path):
    raw = tmp_path / "smoke.raw"
    written = murk.convert(VDB, raw)
    assert written == [str(raw), str(raw) + ".json"]
    assert all(os.path.getsize(p) > 0 for p in written)
    back = tmp_path / "back.vdb"
    assert murk.convert(raw, back) == [str(back)]
    a = murk.info(VDB, stats=True)["grids"][0]
    b = murk.info(back, stats=True)["grids"][0]
    assert a["active_voxels"] == b["active_voxels"]


def test_a_stage_in_memory_renders_as_its_export(tmp_path, murk_bin, pxr_usd):
    from pxr import Gf, Sdf, UsdGeom, UsdVol

    Usd = pxr_usd
    shutil.copy(VDB, tmp_path / "smoke.vdb")
    stage_path = tmp_path / "shot.usda"
    stage = Usd.Stage.CreateNew(str(stage_path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    vol = UsdVol.Volume.Define(stage, "/World/Smoke")
    field = UsdVol.OpenVDBAsset.Define(stage, "/World/Smoke/density")
    field.CreateFilePathAttr().Set(Sdf.AssetPath("./smoke.vdb"))
    field.CreateFieldNameAttr().Set("density")
    vol.CreateFieldRelationship("density", field.GetPath())
    vol.GetPrim().CreateAttribute("murk:sigma_s", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(4, 4, 4))
    cam = UsdGeom.Camera.Define(stage, "/World/Cam")
    cam.AddTranslateOp().Set(Gf.Vec3d(0, 1, 6))
    stage.GetRootLayer().Save()
    # A session-layer edit the file on disk does not have.
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        vol.GetPrim().GetAttribute("murk:sigma_s").Set(Gf.Vec3f(1, 1, 1))
    mem = murk.render(stage, spp=1, crop=(0.25, 0.75, 0.25, 0.75))
    disk = murk.render(stage_path, spp=1, crop=(0.25, 0.75, 0.25, 0.75))
    exported = tmp_path / "exported.usda"
    stage.Export(str(exported))
    exp = murk.render(murk.load(exported, asset_root=tmp_path), spp=1, crop=(0.25, 0.75, 0.25, 0.75))
    np.testing.assert_array_equal(mem["beauty"], exp["beauty"])
    assert not np.array_equal(mem["beauty"], disk["beauty"]), "the session layer's edit was lost"
    assert float(mem["transmittance"].min()) < 0.99, "the volume is not in view"


def test_convert_to_usda_opens_in_usd(tmp_path, pxr_usd):
    shutil.copy(VDB, tmp_path / "smoke.vdb")
    out = tmp_path / "smoke.usda"
    assert murk.convert(tmp_path / "smoke.vdb", out) == [str(out)]
    stage = pxr_usd.Stage.Open(str(out))
    assert stage, out
    vols = [p for p in stage.Traverse() if p.GetTypeName() == "Volume"]
    assert len(vols) == 1
    back = murk.render(out, spp=1, crop=(0.4, 0.6, 0.4, 0.6))
    assert back["beauty"].shape == (back.stats["data_window"][3] - back.stats["data_window"][2],
                                    back.stats["data_window"][1] - back.stats["data_window"][0], 4)


def test_wrong_arguments_are_type_and_value_errors(smoke):
    with pytest.raises(TypeError, match="spp"):
        murk.render(smoke, spp="four")
    with pytest.raises(ValueError, match="spp"):
        murk.render(smoke, spp=0)
    with pytest.raises(ValueError, match="threads"):
        murk.render(smoke, threads=-2)
    with pytest.raises(ValueError, match="crop"):
        murk.render(smoke, crop=(0, 1))
    with pytest.raises(TypeError, match="progress"):
        murk.render(smoke, progress=3)
    with pytest.raises(TypeError):
        murk.render(smoke, samples=4)  # an unknown keyword
    with pytest.raises(TypeError, match="frame"):
        murk.load(SMOKE, frame="first")
    with pytest.raises(murk.MurkError, match="crop"):
        murk.render(smoke, crop=(0.5, 0.25, 0, 1))


def test_a_built_wheel_installs_into_a_clean_venv_and_renders(tmp_path):
    """.ci/run builds the wheel (maturin build) and names it in MURK_WHEEL."""
    import glob
    import subprocess
    import sys

    wheel = os.environ.get("MURK_WHEEL", "")
    need("a built wheel (MURK_WHEEL, set by .ci/run)", bool(wheel) and bool(glob.glob(wheel)))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", glob.glob(wheel)[0]], check=True)
    code = (
        "import murk, sys; "
        f"r = murk.render({str(FIXTURES / 'scenes' / 'emissive_box.toml')!r}, spp=1, crop=(0.25, 0.75, 0.25, 0.75)); "
        "b = r['beauty']; assert b.shape == (128, 128, 4), b.shape; "
        "assert float(b[..., :3].mean()) > 0; print(murk.__file__)"
    )
    out = subprocess.run([str(py), "-c", code], check=True, capture_output=True, text=True, cwd=tmp_path)
    assert str(venv) in out.stdout, out.stdout
