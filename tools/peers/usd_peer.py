#!/opt/murk-venv/bin/python
"""Pixar's usd-core side of murk's USD tests.

  usd_peer.py make OUTDIR VDB_A VDB_B   write the test stages into OUTDIR and
                                        OUTDIR/expected.json (usd-core's
                                        composed values for each of them)
  usd_peer.py check FILE [FRAME]        open a stage murk wrote: print JSON with
                                        its composed values, every asset path
                                        resolved, and UsdValidation's errors

VDB_A is a file with grids "density" and "heat" (../shared's
usd_densityAndHeat.vdb), VDB_B any other .vdb (the second frame of the
sequence). Matrices are printed as murk's scene file reads them: 16 numbers,
row-major, translation in the last column (USD's row-vector matrix,
transposed)."""
import json
import os
import shutil
import sys

from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, UsdUtils, UsdVol


def matrix(m):
    m = Gf.Matrix4d(m).GetTranspose()
    return [m[r][c] for r in range(4) for c in range(4)]


def world(prim, time):
    return matrix(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time))


def vec(v):
    return None if v is None else [float(x) for x in v]


def get(prim, name, time=Usd.TimeCode.Default()):
    a = prim.GetAttribute(name)
    return a.Get(time) if a and a.HasAuthoredValue() else None


# ---------------------------------------------------------------- make


def define_basic(stage, vdb_name):
    """Volume, nested mesh, camera and three lights under /World (Z-up, cm)."""
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    w = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(w.GetPrim())

    vol = UsdVol.Volume.Define(stage, "/World/Smoke")
    x = UsdGeom.XformCommonAPI(vol)
    x.SetTranslate((1.0, 2.0, 3.0))
    x.SetRotate((10.0, 20.0, 30.0))
    x.SetScale((2.0, 2.0, 2.0))
    for rel, grid in (("density", "density"), ("temperature", "heat")):
        f = UsdVol.OpenVDBAsset.Define(stage, "/World/Smoke/" + rel)
        f.CreateFilePathAttr(Sdf.AssetPath("./" + vdb_name))
        f.CreateFieldNameAttr(grid)
        vol.CreateFieldRelationship(rel, f.GetPath())
    p = vol.GetPrim()
    p.CreateAttribute("murk:sigma_a", Sdf.ValueTypeNames.Color3f).Set((0.5, 0.5, 0.5))
    p.CreateAttribute("murk:sigma_s", Sdf.ValueTypeNames.Color3f).Set((2.0, 2.0, 2.0))
    p.CreateAttribute("murk:le", Sdf.ValueTypeNames.Color3f).Set((4.0, 2.0, 1.0))
    p.CreateAttribute("murk:phase:g", Sdf.ValueTypeNames.Float).Set(0.3)
    p.CreateAttribute("murk:density_scale", Sdf.ValueTypeNames.Float).Set(1.5)
    # A heat grid bound as temperature: le x grid, not the fire rule's blackbody.
    p.CreateAttribute("murk:emission:kind", Sdf.ValueTypeNames.Token).Set("grid")

    a = UsdGeom.Xform.Define(stage, "/World/Geo")
    a.AddTranslateOp().Set((0.0, 0.0, -2.0))
    b = UsdGeom.Xform.Define(stage, "/World/Geo/Inner")
    b.AddRotateZOp().Set(45.0)
    b.AddScaleOp().Set((3.0, 3.0, 0.5))
    m = UsdGeom.Mesh.Define(stage, "/World/Geo/Inner/Box")
    m.CreatePointsAttr([(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1),
                        (-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)])
    m.CreateFaceVertexCountsAttr([4, 4, 4, 4, 4, 3, 3])
    m.CreateFaceVertexIndicesAttr([0, 3, 2, 1, 4, 5, 6, 7, 0, 1, 5, 4,
                                   1, 2, 6, 5, 2, 3, 7, 6, 3, 0, 4, 3, 4, 7])
    m.CreateExtentAttr([(-1, -1, -1), (1, 1, 1)])
    mat = UsdShade.Material.Define(stage, "/World/Looks/Red")
    sh = UsdShade.Shader.Define(stage, "/World/Looks/Red/Surface")
    sh.CreateIdAttr("UsdPreviewSurface")
    sh.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set((0.8, 0.1, 0.1))
    mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
    UsdShade.MaterialBindingAPI.Apply(m.GetPrim()).Bind(mat)

    cam = UsdGeom.Camera.Define(stage, "/World/Cam")
    cx = UsdGeom.XformCommonAPI(cam)
    cx.SetTranslate((0.0, -12.0, 3.0))
    cx.SetRotate((80.0, 0.0, 5.0))
    cam.CreateFocalLengthAttr(35.0)
    cam.CreateHorizontalApertureAttr(36.0)
    cam.CreateVerticalApertureAttr(24.0)
    cam.CreateClippingRangeAttr((0.1, 1000.0))
    cam.CreateExposureAttr(0.5)
    cam.GetExposureIsoAttr().Set(400.0)
    cam.GetExposureFStopAttr().Set(2.8)

    key = UsdLux.SphereLight.Define(stage, "/World/Key")
    key.AddTranslateOp().Set((3.0, -4.0, 6.0))
    key.CreateRadiusAttr(0.25)
    key.CreateIntensityAttr(30.0)
    key.CreateExposureAttr(1.0)
    key.CreateColorAttr((1.0, 0.9, 0.8))
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.AddRotateXYZOp().Set((-30.0, 20.0, 0.0))
    sun.CreateIntensityAttr(2.0)
    spot = UsdLux.SphereLight.Define(stage, "/World/Spot")
    spot.AddTranslateOp().Set((0.0, 0.0, 8.0))
    spot.CreateRadiusAttr(0.1)
    spot.CreateIntensityAttr(100.0)
    sh = UsdLux.ShapingAPI.Apply(spot.GetPrim())
    sh.CreateShapingConeAngleAttr(30.0)
    sh.CreateShapingConeSoftnessAttr(0.2)


def make(out, vdb_a, vdb_b):
    os.makedirs(out, exist_ok=True)
    shutil.copy(vdb_a, os.path.join(out, "densityAndHeat.vdb"))
    expected = {}

    # The basic stage in the three formats (usdz packs its VDB inside).
    stage = Usd.Stage.CreateInMemory()
    define_basic(stage, "densityAndHeat.vdb")
    for ext in ("usda", "usdc"):
        stage.GetRootLayer().Export(os.path.join(out, "basic." + ext))
    UsdUtils.CreateNewUsdzPackage(os.path.join(out, "basic.usdc"), os.path.join(out, "basic.usdz"))
    for ext in ("usda", "usdc", "usdz"):
        name = "basic." + ext
        expected[name] = describe(os.path.join(out, name), None)

    # A shot: sublayer, reference, payload, variant, time-sampled VDB sequence.
    os.makedirs(os.path.join(out, "fx", "cache"), exist_ok=True)
    shutil.copy(vdb_a, os.path.join(out, "fx", "cache", "smoke.1001.vdb"))
    shutil.copy(vdb_b, os.path.join(out, "fx", "cache", "smoke.1002.vdb"))

    lights = Usd.Stage.CreateNew(os.path.join(out, "lights.usda"))
    k = UsdLux.SphereLight.Define(lights, "/World/Key")
    k.AddTranslateOp().Set((0.0, 5.0, 5.0))
    k.CreateIntensityAttr(10.0)
    lights.GetRootLayer().Save()

    asset = Usd.Stage.CreateNew(os.path.join(out, "asset.usda"))
    g = UsdGeom.Xform.Define(asset, "/Asset")
    asset.SetDefaultPrim(g.GetPrim())
    m = UsdGeom.Mesh.Define(asset, "/Asset/Tri")
    m.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    m.CreateFaceVertexCountsAttr([3])
    m.CreateFaceVertexIndicesAttr([0, 1, 2])
    vs = g.GetPrim().GetVariantSets().AddVariantSet("look")
    for name, color in (("red", (0.9, 0.1, 0.1)), ("blue", (0.1, 0.1, 0.9))):
        vs.AddVariant(name)
        vs.SetVariantSelection(name)
        with vs.GetVariantEditContext():
            m.CreateDisplayColorAttr([color])
    vs.SetVariantSelection("red")
    asset.GetRootLayer().Save()

    for ext in ("usdc", "usda"):
        fx = Usd.Stage.CreateNew(os.path.join(out, "fx", "fx." + ext))
        v = UsdVol.Volume.Define(fx, "/Fx")
        fx.SetDefaultPrim(v.GetPrim())
        f = UsdVol.OpenVDBAsset.Define(fx, "/Fx/density")
        fp = f.CreateFilePathAttr()
        fp.Set(Sdf.AssetPath("./cache/smoke.1001.vdb"), 1001)
        fp.Set(Sdf.AssetPath("./cache/smoke.1002.vdb"), 1002)
        f.CreateFieldNameAttr("density")
        v.CreateFieldRelationship("density", f.GetPath())
        fx.GetRootLayer().Save()

    shot = Usd.Stage.CreateNew(os.path.join(out, "shot.usdc"))
    shot.GetRootLayer().subLayerPaths.append("lights.usda")
    shot.SetStartTimeCode(1001)
    shot.SetEndTimeCode(1002)
    w = UsdGeom.Xform.Define(shot, "/World")
    shot.SetDefaultPrim(w.GetPrim())
    a = shot.DefinePrim("/World/Asset")
    a.GetReferences().AddReference("asset.usda")
    a.GetVariantSets().GetVariantSet("look").SetVariantSelection("blue")
    UsdGeom.XformCommonAPI(a).SetTranslate((2.0, 0.0, 0.0))
    fxp = shot.DefinePrim("/World/Fx")
    fxp.GetPayloads().AddPayload("fx/fx.usdc")
    shot.GetRootLayer().Save()
    expected["shot.usdc"] = describe(os.path.join(out, "shot.usdc"), 1002.0)

    # The same shot with its payload as text (asset time samples in a text
    # layer: vendor/openusd/MURK-PATCHES.md).
    text = Usd.Stage.CreateNew(os.path.join(out, "shot_text.usda"))
    fxp = text.DefinePrim("/Fx")
    fxp.GetPayloads().AddPayload("fx/fx.usda")
    text.GetRootLayer().Save()

    # A stage with an equivalent murk scene file (tests/usd_render.rs).
    eq = Usd.Stage.CreateNew(os.path.join(out, "equiv.usdc"))
    UsdGeom.SetStageUpAxis(eq, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(eq, 1.0)
    w = UsdGeom.Xform.Define(eq, "/World")
    eq.SetDefaultPrim(w.GetPrim())
    cam = UsdGeom.Camera.Define(eq, "/World/Cam")
    cam.AddTranslateOp().Set((0.0, 0.5, 6.0))
    cam.CreateFocalLengthAttr(50.0)
    cam.CreateHorizontalApertureAttr(36.0)
    cam.CreateVerticalApertureAttr(24.0)
    v = UsdVol.Volume.Define(eq, "/World/Fog")
    v.AddTranslateOp().Set((0.0, 0.5, 0.0))
    p = v.GetPrim()
    p.CreateAttribute("murk:kind", Sdf.ValueTypeNames.Token).Set("homogeneous")
    p.CreateAttribute("murk:min", Sdf.ValueTypeNames.Float3).Set((-1.5, -1.0, -1.0))
    p.CreateAttribute("murk:max", Sdf.ValueTypeNames.Float3).Set((1.5, 1.0, 1.0))
    p.CreateAttribute("murk:sigma_a", Sdf.ValueTypeNames.Color3f).Set((0.2, 0.3, 0.4))
    p.CreateAttribute("murk:sigma_s", Sdf.ValueTypeNames.Color3f).Set((0.8, 0.6, 0.4))
    p.CreateAttribute("murk:phase:g", Sdf.ValueTypeNames.Float).Set(0.4)
    key = UsdLux.SphereLight.Define(eq, "/World/Key")
    key.AddTranslateOp().Set((2.0, 3.0, 2.0))
    key.CreateIntensityAttr(40.0)
    key.CreateRadiusAttr(0.5)
    sun = UsdLux.DistantLight.Define(eq, "/World/Sun")
    sun.AddRotateXOp().Set(-90.0)
    sun.CreateIntensityAttr(0.5)
    sun.CreateNormalizeAttr(True)
    rs = eq.DefinePrim("/Render/Settings", "RenderSettings")
    rs.CreateAttribute("resolution", Sdf.ValueTypeNames.Int2, variability=Sdf.VariabilityUniform).Set(Gf.Vec2i(36, 24))
    rs.CreateAttribute("murk:spp", Sdf.ValueTypeNames.Int).Set(16)
    rs.CreateAttribute("murk:step", Sdf.ValueTypeNames.Float).Set(0.05)
    eq.GetRootLayer().Save()

    with open(os.path.join(out, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1, sort_keys=True)


# ------------------------------------------------------------ describe


def describe(path, frame):
    """usd-core's composed view of the prims murk maps."""
    stage = Usd.Stage.Open(path)
    t = Usd.TimeCode(frame) if frame is not None else Usd.TimeCode(stage.GetStartTimeCode())
    out = {
        "up_axis": str(UsdGeom.GetStageUpAxis(stage)),
        "meters_per_unit": UsdGeom.GetStageMetersPerUnit(stage),
        "start_time_code": stage.GetStartTimeCode(),
        "end_time_code": stage.GetEndTimeCode(),
        "volumes": [], "meshes": [], "cameras": [], "lights": [],
    }
    for prim in stage.Traverse():
        tn = prim.GetTypeName()
        if tn == "Volume":
            v = UsdVol.Volume(prim)
            fields = []
            for name, fpath in sorted(v.GetFieldPaths().items()):
                fp = stage.GetPrimAtPath(fpath)
                a = UsdVol.OpenVDBAsset(fp)
                asset = a.GetFilePathAttr().Get(t)
                fields.append({
                    "binding": name, "path": str(fpath),
                    "file_path": asset.path,
                    "resolved": os.path.realpath(asset.resolvedPath) if "[" not in asset.resolvedPath else asset.resolvedPath,
                    "field_name": a.GetFieldNameAttr().Get(),
                })
            out["volumes"].append({"path": str(prim.GetPath()), "world": world(prim, t), "fields": fields})
        elif tn == "Mesh":
            m = UsdGeom.Mesh(prim)
            counts = list(m.GetFaceVertexCountsAttr().Get(t))
            binding = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
            color = None
            if binding:
                src = binding.ComputeSurfaceSource()[0]
                if src:
                    color = vec(src.GetInput("diffuseColor").Get())
            dc = m.GetDisplayColorAttr().Get(t)
            out["meshes"].append({
                "path": str(prim.GetPath()), "world": world(prim, t),
                "points": len(m.GetPointsAttr().Get(t)),
                "triangles": sum(c - 2 for c in counts),
                "material": str(binding.GetPath()) if binding else None,
                "diffuse_color": color,
                "display_color": vec(dc[0]) if dc else None,
            })
        elif tn == "Camera":
            c = UsdGeom.Camera(prim)
            out["cameras"].append({
                "path": str(prim.GetPath()), "world": world(prim, t),
                "focal_length": c.GetFocalLengthAttr().Get(t),
                "horizontal_aperture": c.GetHorizontalApertureAttr().Get(t),
                "vertical_aperture": c.GetVerticalApertureAttr().Get(t),
                "clipping_range": vec(c.GetClippingRangeAttr().Get(t)),
                "projection": str(c.GetProjectionAttr().Get(t)),
                "exposure": c.GetExposureAttr().Get(t),
                "linear_exposure_scale": c.ComputeLinearExposureScale(t),
            })
        elif tn in ("SphereLight", "DistantLight"):
            l = UsdLux.LightAPI(prim)
            d = {
                "path": str(prim.GetPath()), "type": str(tn), "world": world(prim, t),
                "intensity": l.GetIntensityAttr().Get(t),
                "exposure": l.GetExposureAttr().Get(t),
                "color": vec(l.GetColorAttr().Get(t)),
                "normalize": bool(l.GetNormalizeAttr().Get(t)),
            }
            if tn == "SphereLight":
                d["radius"] = UsdLux.SphereLight(prim).GetRadiusAttr().Get(t)
            else:
                d["angle"] = UsdLux.DistantLight(prim).GetAngleAttr().Get(t)
            if prim.HasAPI(UsdLux.ShapingAPI):
                s = UsdLux.ShapingAPI(prim)
                d["cone_angle"] = s.GetShapingConeAngleAttr().Get(t)
                d["cone_softness"] = s.GetShapingConeSoftnessAttr().Get(t)
            out["lights"].append(d)
    return out


# --------------------------------------------------------------- check


def check(path, frame):
    from pxr import UsdValidation
    stage = Usd.Stage.Open(path)
    out = describe(path, frame)
    out["default_prim"] = str(stage.GetDefaultPrim().GetPath()) if stage.GetDefaultPrim() else None
    out["time_codes"] = [stage.GetStartTimeCode(), stage.GetEndTimeCode()]
    # Every asset-valued attribute, default and time samples, must resolve.
    unresolved, assets = [], []
    for prim in stage.Traverse():
        for a in prim.GetAttributes():
            if a.GetTypeName() != Sdf.ValueTypeNames.Asset:
                continue
            times = a.GetTimeSamples() or [Usd.TimeCode.Default()]
            for tc in times:
                v = a.Get(tc)
                if v is None:
                    continue
                entry = {"attr": str(a.GetPath()), "time": None if isinstance(tc, Usd.TimeCode) else tc,
                         "path": v.path, "resolved": v.resolvedPath}
                assets.append(entry)
                if not v.resolvedPath:
                    unresolved.append(entry)
    out["assets"] = assets
    out["unresolved"] = unresolved
    # Extents and murk:* attributes, read back.
    out["attributes"] = {}
    for prim in stage.Traverse():
        for a in prim.GetAttributes():
            n = a.GetName()
            if n.startswith("murk:") or n in ("extent", "resolution"):
                ts = a.GetTimeSamples()
                if ts:
                    val = {str(t): json_value(a.Get(t)) for t in ts}
                else:
                    val = json_value(a.Get())
                out["attributes"][str(a.GetPath())] = val
    reg = UsdValidation.ValidationRegistry()
    validators = reg.GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    out["validation"] = [
        {"name": e.GetName(), "type": str(e.GetType()), "message": e.GetMessage()} for e in errors
    ]
    json.dump(out, sys.stdout, indent=1, sort_keys=True)


def json_value(v):
    if v is None:
        return None
    if isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, Sdf.AssetPath):
        return v.path
    try:
        return [json_value(x) for x in v]
    except TypeError:
        return str(v)


if __name__ == "__main__":
    if sys.argv[1] == "make":
        make(sys.argv[2], sys.argv[3], sys.argv[4])
    elif sys.argv[1] == "check":
        check(sys.argv[2], float(sys.argv[3]) if len(sys.argv) > 3 else None)
    else:
        sys.exit(__doc__)
