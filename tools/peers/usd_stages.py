"""Stages as DCCs write them, made with Pixar's usd-core for murk's tests
(tests/it/usd_stage.rs). Each stage has one camera, one normalized distant
light and a small RenderSettings, so a scene file can say the same thing.

usage: usd_stages.py KIND OUT.usda VDB [more...]
"""

import sys

from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, UsdVol


def base(path, width=32, height=24):
    """Y-up, metres; camera at +Z looking down -Z; sun straight down."""
    st = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(st, 1.0)
    w = UsdGeom.Xform.Define(st, "/World")
    st.SetDefaultPrim(w.GetPrim())
    cam = UsdGeom.Camera.Define(st, "/World/Cam")
    cam.AddTranslateOp().Set((0.0, 0.0, 8.0))
    cam.CreateFocalLengthAttr(25.0)
    cam.CreateHorizontalApertureAttr(36.0)
    cam.CreateVerticalApertureAttr(27.0)
    sun = UsdLux.DistantLight.Define(st, "/World/Sun")
    sun.AddRotateXOp().Set(-90.0)
    sun.CreateIntensityAttr(2.0)
    sun.CreateNormalizeAttr(True)
    rs = st.DefinePrim("/Render/Settings", "RenderSettings")
    rs.CreateAttribute("resolution", Sdf.ValueTypeNames.Int2,
                       variability=Sdf.VariabilityUniform).Set(Gf.Vec2i(width, height))
    rs.CreateAttribute("murk:spp", Sdf.ValueTypeNames.Int).Set(4)
    rs.CreateAttribute("murk:step", Sdf.ValueTypeNames.Float).Set(0.05)
    return st


def field(st, path, vdb, grid="density"):
    f = UsdVol.OpenVDBAsset.Define(st, path)
    f.CreateFilePathAttr(Sdf.AssetPath(vdb))
    f.CreateFieldNameAttr(grid)
    return f


def shared(out, vdb):
    """Two Volumes bound to one field prim that lives elsewhere, with a
    transform of its own (ignored); hidden, guide, proxy and inactive
    Volumes bound to it too."""
    st = base(out)
    f = field(st, "/World/Fields/density", vdb)
    f.AddTranslateOp().Set((0.0, 5.0, 0.0))
    for name, x in (("Left", -1.2), ("Right", 1.2)):
        v = UsdVol.Volume.Define(st, "/World/Fx/" + name)
        v.AddTranslateOp().Set((x, 0.0, 0.0))
        v.CreateFieldRelationship("density", f.GetPath())
    # A render-purpose Volume under a proxy-purpose Xform still renders.
    g = UsdGeom.Xform.Define(st, "/World/Proxy")
    g.CreatePurposeAttr(UsdGeom.Tokens.proxy)
    v = UsdVol.Volume.Define(st, "/World/Proxy/Render")
    v.CreatePurposeAttr(UsdGeom.Tokens.render)
    v.AddTranslateOp().Set((0.0, -1.2, 0.0))
    v.CreateFieldRelationship("density", f.GetPath())
    for name, how in (("Hidden", "invisible"), ("Guide", "guide"),
                      ("Proxy", "proxy"), ("Off", "inactive"),
                      ("UnderHidden", "parent")):
        parent = "/World/Skip"
        if how == "parent":
            h = UsdGeom.Xform.Define(st, "/World/HiddenGroup")
            h.CreateVisibilityAttr(UsdGeom.Tokens.invisible)
            parent = "/World/HiddenGroup"
        v = UsdVol.Volume.Define(st, parent + "/" + name)
        v.AddTranslateOp().Set((0.0, 1.2, 0.0))
        v.CreateFieldRelationship("density", f.GetPath())
        if how == "invisible":
            v.CreateVisibilityAttr(UsdGeom.Tokens.invisible)
        elif how in ("guide", "proxy"):
            v.CreatePurposeAttr(how)
        elif how == "inactive":
            v.GetPrim().SetActive(False)
    st.GetRootLayer().Save()


def instanced(out, vdb):
    """The shared stage's two Volumes as instances of one instanceable
    prototype (a class), each instance its own transform."""
    st = base(out)
    proto = UsdGeom.Xform.Define(st, "/Protos/Cloud")
    v = UsdVol.Volume.Define(st, "/Protos/Cloud/Smoke")
    f = field(st, "/Protos/Cloud/Smoke/density", vdb)
    v.CreateFieldRelationship("density", f.GetPath())
    st.GetPrimAtPath("/Protos").SetSpecifier(Sdf.SpecifierClass)
    for name, x in (("Left", -1.2), ("Right", 1.2)):
        p = st.DefinePrim("/World/Fx/" + name)
        p.GetReferences().AddInternalReference(proto.GetPath())
        p.SetInstanceable(True)
        UsdGeom.Xformable(p).AddTranslateOp().Set((x, 0.0, 0.0))
    st.GetRootLayer().Save()


def shader(st, path, id_, inputs):
    sh = UsdShade.Shader.Define(st, path)
    sh.CreateIdAttr(id_)
    for name, (kind, value) in inputs.items():
        sh.CreateInput(name, kind).Set(value)
    return sh


def material(st, path, terminal, sh, output="out"):
    m = UsdShade.Material.Define(st, path)
    m.CreateOutput(terminal, Sdf.ValueTypeNames.Token).ConnectToSource(
        sh.ConnectableAPI(), output)
    return m


def materials(out, vdb):
    """One Volume per volume shader murk maps, each bound its own way, and
    one bound to a shader murk does not know."""
    st = base(out, 48, 24)
    F, C, V = Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Color3f, Sdf.ValueTypeNames.Vector3f
    f = field(st, "/World/Fields/density", vdb)
    vols = {}
    for name, x, y in (("Arnold", -3.0, 0.0), ("Pxr", -1.0, 0.0), ("Mtlx", 1.0, 0.0),
                       ("Storm", 3.0, 0.0), ("Unknown", 0.0, -2.0)):
        g = UsdGeom.Xform.Define(st, "/World/Fx/" + name)
        v = UsdVol.Volume.Define(st, "/World/Fx/" + name + "/Vol")
        v.AddTranslateOp().Set((x, y, 0.0))
        v.CreateFieldRelationship("density", f.GetPath())
        vols[name] = v
    # Arnold, through a collection binding on /World.
    sh = shader(st, "/World/Looks/Arnold/Vol", "arnold:standard_volume", {
        "density": (F, 2.0), "scatter_color": (C, (0.8, 0.6, 0.4)),
        "scatter_anisotropy": (F, 0.3)})
    arnold = material(st, "/World/Looks/Arnold", "arnold:volume", sh)
    world = st.GetPrimAtPath("/World")
    coll = Usd.CollectionAPI.Apply(world, "smoke")
    coll.CreateIncludesRel().AddTarget("/World/Fx/Arnold")
    UsdShade.MaterialBindingAPI.Apply(world).Bind(
        coll, arnold, "smoke", UsdShade.Tokens.weakerThanDescendants, UsdShade.Tokens.allPurpose)
    # RenderMan, bound for the full purpose; a preview binding loses to it.
    sh = shader(st, "/World/Looks/Pxr/Vol", "PxrVolume", {
        "densityFloat": (F, 1.5), "diffuseColor": (C, (0.5, 0.7, 0.9)),
        "anisotropy": (F, -0.2)})
    pxr = material(st, "/World/Looks/Pxr", "ri:volume", sh)
    sh = shader(st, "/World/Looks/Nope/Vol", "MyStudioVolume", {})
    nope = material(st, "/World/Looks/Nope", "volume", sh)
    api = UsdShade.MaterialBindingAPI.Apply(vols["Pxr"].GetPrim())
    api.Bind(pxr, UsdShade.Tokens.weakerThanDescendants, UsdShade.Tokens.full)
    api.Bind(nope, UsdShade.Tokens.weakerThanDescendants, UsdShade.Tokens.preview)
    # MaterialX, bound on the Volume's parent Xform.
    vdf = shader(st, "/World/Looks/Mtlx/vdf", "ND_anisotropic_vdf", {
        "absorption": (V, (0.1, 0.2, 0.3)), "scattering": (V, (0.9, 0.8, 0.7)),
        "anisotropy": (F, 0.5)})
    edf = shader(st, "/World/Looks/Mtlx/edf", "ND_uniform_edf", {
        "color": (C, (0.05, 0.02, 0.0))})
    vol = shader(st, "/World/Looks/Mtlx/volume", "ND_volume", {})
    vol.CreateInput("vdf", Sdf.ValueTypeNames.Token).ConnectToSource(vdf.ConnectableAPI(), "out")
    vol.CreateInput("edf", Sdf.ValueTypeNames.Token).ConnectToSource(edf.ConnectableAPI(), "out")
    vm = shader(st, "/World/Looks/Mtlx/Vol", "ND_volumematerial", {})
    vm.CreateInput("volumeshader", Sdf.ValueTypeNames.Token).ConnectToSource(
        vol.ConnectableAPI(), "out")
    mtlx = material(st, "/World/Looks/Mtlx", "mtlx:volume", vm)
    UsdShade.MaterialBindingAPI.Apply(st.GetPrimAtPath("/World/Fx/Mtlx")).Bind(mtlx)
    # Storm-style primvars on the Volume itself.
    p = vols["Storm"].GetPrim()
    p.CreateAttribute("primvars:albedo", C).Set((0.3, 0.5, 0.7))
    p.CreateAttribute("primvars:densityScale", F).Set(0.5)
    # A shader murk does not map: one warning, the default volume.
    UsdShade.MaterialBindingAPI.Apply(vols["Unknown"].GetPrim()).Bind(nope)
    st.GetRootLayer().Save()


def bad_materials(out, vdb):
    """Bindings murk cannot follow: to a missing prim, and a loop."""
    st = base(out)
    f = field(st, "/World/Fields/density", vdb)
    for name in ("Missing", "Loop"):
        v = UsdVol.Volume.Define(st, "/World/" + name)
        v.CreateFieldRelationship("density", f.GetPath())
    api = UsdShade.MaterialBindingAPI.Apply(st.GetPrimAtPath("/World/Missing"))
    api.GetDirectBindingRel().AddTarget("/World/Looks/Gone")
    m = UsdShade.Material.Define(st, "/World/Looks/Loop")
    g = UsdShade.NodeGraph.Define(st, "/World/Looks/Loop/Graph")
    go = g.CreateOutput("out", Sdf.ValueTypeNames.Token)
    gi = g.CreateOutput("back", Sdf.ValueTypeNames.Token)
    go.ConnectToSource(gi)
    gi.ConnectToSource(go)
    m.CreateOutput("arnold:volume", Sdf.ValueTypeNames.Token).ConnectToSource(go)
    UsdShade.MaterialBindingAPI.Apply(st.GetPrimAtPath("/World/Loop")).Bind(m)
    st.GetRootLayer().Save()


def instancer(out, vdb, bad=False):
    """A PointInstancer of a Volume prototype and a Mesh prototype (both
    under it, so only their instances render): four instances, one hidden
    by invisibleIds, one turned and one scaled; positions time-sampled."""
    st = base(out)
    st.SetStartTimeCode(1)
    st.SetEndTimeCode(2)
    pi = UsdGeom.PointInstancer.Define(st, "/World/Scatter")
    pi.AddTranslateOp().Set((0.0, -0.5, 0.0))
    v = UsdVol.Volume.Define(st, "/World/Scatter/Protos/Cloud")
    v.AddTranslateOp().Set((-0.5, 0.0, 0.0))
    f = field(st, "/World/Scatter/Protos/Cloud/density", vdb)
    v.CreateFieldRelationship("density", f.GetPath())
    m = UsdGeom.Mesh.Define(st, "/World/Scatter/Protos/Tri")
    m.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    m.CreateFaceVertexCountsAttr([3])
    m.CreateFaceVertexIndicesAttr([0, 1, 2])
    pi.CreatePrototypesRel().SetTargets([v.GetPath(), m.GetPath()])
    pi.CreateProtoIndicesAttr([0, 0, 0, 1, 0] if not bad else [0, 2])
    pos = pi.CreatePositionsAttr()
    pos.Set([(-2.0, 0, 0), (0.0, 0, 0), (2.0, 0, 0), (0, -2.0, 0), (0, 2.0, 0)], 1)
    pos.Set([(-2.5, 0, 0), (0.0, 0, 0), (2.0, 0, 0), (0, -2.0, 0), (0, 2.0, 0)], 2)
    h = Gf.Quath(0.7071068, 0.0, 0.0, 0.7071068)  # 90° about +Z
    pi.CreateOrientationsAttr([Gf.Quath(1, 0, 0, 0), h, Gf.Quath(1, 0, 0, 0),
                               Gf.Quath(1, 0, 0, 0), Gf.Quath(1, 0, 0, 0)])
    pi.CreateScalesAttr([(1, 1, 1), (1, 1, 1), (0.5, 0.5, 0.5), (1, 1, 1), (1, 1, 1)])
    pi.CreateInvisibleIdsAttr([4])
    st.GetRootLayer().Save()


def karma(out, vdb, fire_vdb=None):
    """Volume materials as Houdini writes them for Karma: coefficients wired
    to field reads (MaterialX's ND_geompropvalue through ND_convert and
    ND_multiply, a Material interface input), a kma_volume, and a Karma
    Pyro Shader, which Houdini exports as a NodeGraph. With FIRE_VDB, a
    pyro with fire on over that file's temperature grid, out of frame."""
    st = base(out, 48, 24)
    F, C, V = Sdf.ValueTypeNames.Float, Sdf.ValueTypeNames.Color3f, Sdf.ValueTypeNames.Vector3f
    T, S = Sdf.ValueTypeNames.Token, Sdf.ValueTypeNames.String
    f = field(st, "/World/Fields/density", vdb)
    vols = {}
    for name, x in (("Mtlx", -3.0), ("Kma", -1.0), ("Pyro", 1.0)):
        v = UsdVol.Volume.Define(st, "/World/Fx/" + name)
        v.AddTranslateOp().Set((x, 0.0, 0.0))
        v.CreateFieldRelationship("density", f.GetPath())
        vols[name] = v

    def read(m, name, kind="vector3", usd=V):
        g = shader(st, m + "/" + name, "ND_geompropvalue_float", {})
        g.CreateInput("geomprop", S).Set("density")
        g.CreateOutput("out", F)
        c = shader(st, m + "/" + name + "3", "ND_convert_float_" + kind, {})
        c.CreateInput("in", F).ConnectToSource(g.ConnectableAPI(), "out")
        c.CreateOutput("out", usd)
        return c

    def connect(sh, name, kind, src, output="out"):
        sh.CreateInput(name, kind).ConnectToSource(src.ConnectableAPI(), output)

    # MaterialX as Karma's examples author it: ND_volume on the terminal,
    # scattering = density, absorption = 0.25 × density.
    m = "/World/Looks/Mtlx"
    vdf = shader(st, m + "/vdf", "ND_anisotropic_vdf", {"anisotropy": (F, 0.3)})
    connect(vdf, "scattering", V, read(m, "density"))
    mul = shader(st, m + "/quarter", "ND_multiply_vector3FA", {"in2": (F, 0.25)})
    connect(mul, "in1", V, read(m, "density_a"))
    connect(vdf, "absorption", V, mul)
    vol = shader(st, m + "/volume", "ND_volume", {})
    connect(vol, "vdf", T, vdf)
    mat = material(st, m, "mtlx:volume", vol)
    UsdShade.MaterialBindingAPI.Apply(vols["Mtlx"].GetPrim()).Bind(mat)
    # kma_volume: scattering = smoke_density (a Material input, 2) × density.
    m = "/World/Looks/Kma"
    mat = UsdShade.Material.Define(st, m)
    k = mat.CreateInput("smoke_density", F)
    k.Set(2.0)
    mul = shader(st, m + "/scale", "ND_multiply_color3FA", {})
    connect(mul, "in1", C, read(m, "density", "color3", C))
    mul.CreateInput("in2", F).ConnectToSource(k)
    vk = shader(st, m + "/vol", "kma_volume", {"anisotropy": (F, -0.2)})
    connect(vk, "scattering", C, mul)
    mat.CreateOutput("kma:volume", T).ConnectToSource(vk.ConnectableAPI(), "out")
    UsdShade.MaterialBindingAPI.Apply(vols["Kma"].GetPrim()).Bind(mat)
    # The Karma Pyro Shader: a NodeGraph whose interface murk reads; its
    # inner graph (here a ray import murk could not evaluate) is not read.
    def pyro(m, inputs):
        mat = UsdShade.Material.Define(st, m)
        g = UsdShade.NodeGraph.Define(st, m + "/kma_pyroshader1")
        for name, (kind, value) in inputs.items():
            g.CreateInput(name, kind).Set(value)
        dot = shader(st, m + "/kma_pyroshader1/shadow", "ND_dot_color3", {})
        dot.CreateInput("note", S).Set("ray:isshadowray")
        inner = shader(st, m + "/kma_pyroshader1/vol", "kma_volume", {})
        connect(inner, "scattering", C, dot)
        go = g.CreateOutput("volume", T)
        go.ConnectToSource(inner.ConnectableAPI(), "out")
        mat.CreateOutput("kma:volume", T).ConnectToSource(go)
        return mat

    mat = pyro("/World/Looks/Pyro", {"densityscale": (F, 1.5), "smokecolor": (C, (0.9, 0.6, 0.3)),
                                     "anisotropy": (F, 0.2)})
    UsdShade.MaterialBindingAPI.Apply(vols["Pyro"].GetPrim()).Bind(mat)
    if fire_vdb:
        v = UsdVol.Volume.Define(st, "/World/Fx/Fire")
        v.AddTranslateOp().Set((20.0, 0.0, 0.0))  # out of frame
        v.CreateFieldRelationship("density", field(st, "/World/Fields/fire_density", fire_vdb).GetPath())
        v.CreateFieldRelationship("temperature",
                                  field(st, "/World/Fields/temperature", fire_vdb, "temperature").GetPath())
        I = Sdf.ValueTypeNames.Int
        mat = pyro("/World/Looks/Fire", {"enablefire": (I, 1), "firecolormode": (I, 1),
                                         "fireintscale": (F, 4.0)})
        UsdShade.MaterialBindingAPI.Apply(v.GetPrim()).Bind(mat)
    st.GetRootLayer().Save()


def nested(out, vdb, flat=False):
    """Nested instancing: an outer PointInstancer (x = ±1.5, the second
    turned 90° about +Z) of a prototype Xform (y + 0.25) that holds an
    inner PointInstancer (y = ±1) of a Volume. FLAT: the same four
    volumes from one instancer."""
    st = base(out)
    outer = UsdGeom.PointInstancer.Define(st, "/World/Rows")
    turn = Gf.Quath(0.7071068, 0.0, 0.0, 0.7071068)
    if flat:
        v = UsdVol.Volume.Define(st, "/World/Rows/Protos/Cloud")
        v.CreateFieldRelationship("density", field(st, "/World/Rows/Protos/Cloud/density", vdb).GetPath())
        outer.CreatePrototypesRel().SetTargets([v.GetPath()])
        outer.CreateProtoIndicesAttr([0, 0, 0, 0])
        # Turned 90°: the row's (0, y + 0.25) goes to (−(y + 0.25), 0).
        outer.CreatePositionsAttr([(-1.5, -0.75, 0), (-1.5, 1.25, 0), (2.25, 0, 0), (0.25, 0, 0)])
        outer.CreateOrientationsAttr([Gf.Quath(1, 0, 0, 0), Gf.Quath(1, 0, 0, 0), turn, turn])
    else:
        row = UsdGeom.Xform.Define(st, "/World/Rows/Protos/Row")
        row.AddTranslateOp().Set((0.0, 0.25, 0.0))
        inner = UsdGeom.PointInstancer.Define(st, "/World/Rows/Protos/Row/Pair")
        v = UsdVol.Volume.Define(st, "/World/Rows/Protos/Row/Pair/Protos/Cloud")
        v.CreateFieldRelationship("density", field(st, "/World/Fields/density", vdb).GetPath())
        inner.CreatePrototypesRel().SetTargets([v.GetPath()])
        inner.CreateProtoIndicesAttr([0, 0])
        inner.CreatePositionsAttr([(0, -1.0, 0), (0, 1.0, 0)])
        outer.CreatePrototypesRel().SetTargets([row.GetPath()])
        outer.CreateProtoIndicesAttr([0, 0])
        outer.CreatePositionsAttr([(-1.5, 0, 0), (1.5, 0, 0)])
        outer.CreateOrientationsAttr([Gf.Quath(1, 0, 0, 0), turn])
    st.GetRootLayer().Save()


def main():
    kind, out, vdbs = sys.argv[1], sys.argv[2], sys.argv[3:]
    kinds = {"shared": shared, "instanced": instanced, "materials": materials,
             "bad_materials": bad_materials, "karma": karma,
             "nested": nested, "nested_flat": lambda o, v: nested(o, v, flat=True), "instancer": instancer,
             "bad_instancer": lambda o, v: instancer(o, v, bad=True)}
    kinds[kind](out, *vdbs)


if __name__ == "__main__":
    main()
