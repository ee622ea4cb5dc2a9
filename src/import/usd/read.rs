//! Reading values off a composed openusd stage: typed getters at the render
//! time, errors that name the authoring layer and the prim, world
//! transforms, and asset paths resolved against the layer that authored
//! them. Schema fallbacks are applied by the callers: openusd 0.6 has no
//! schema registry, so an unauthored attribute reads as `None`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::DMat4;
use openusd::ar::{self, Resolver};
use openusd::schemas::geom::{Imageable, Xformable};
use openusd::sdf::{self, Value};
use openusd::usd;

use crate::error::{Error, Result};

/// Any prim seen as `UsdGeomXformable`, so openusd composes its op stack.
struct AnyXformable(usd::Prim);

impl usd::SchemaBase for AnyXformable {
    const KIND: usd::SchemaKind = usd::SchemaKind::ConcreteTyped;
    fn prim(&self) -> &usd::Prim {
        &self.0
    }
}
impl Imageable for AnyXformable {}
impl Xformable for AnyXformable {}

/// An asset-valued attribute at the render time, resolved.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Asset {
    /// The path as authored (`@./cache/smoke.1001.vdb@`).
    pub authored: String,
    /// What the resolver found: a file path, or `pkg.usdz[inner]`.
    pub resolved: String,
    /// The layer it was resolved against.
    pub layer: String,
    /// True when the value came from time samples.
    pub time_sampled: bool,
}

/// A stage being read at one time code.
pub struct Reader {
    pub stage: usd::Stage,
    /// The root layer, named in errors about the stage as a whole.
    pub root: PathBuf,
    pub time: f64,
    /// The stage's `metersPerUnit` (UsdGeom's fallback: 0.01).
    pub meters_per_unit: f64,
    resolver: ar::DefaultResolver,
    worlds: HashMap<String, DMat4>,
    pub warnings: Vec<String>,
    /// Where resolved assets may lie (`import::assets`).
    pub assets: crate::import::assets::AssetRoot,
    /// Which of openusd 0.6's limits this stage met (`mod::USD_READER_NOTES`).
    pub met: ReaderLimits,
}

/// The openusd 0.6 limits a stage's reading ran into, so that `murk info`
/// notes only those that apply to it.
#[derive(Clone, Copy, Debug, Default)]
pub struct ReaderLimits {
    /// A time-sampled asset path resolved by murk against its layer.
    pub sampled_asset: bool,
    /// A world transform composed over a parent with a transform of its own.
    pub parent_transform: bool,
}

fn path(s: &str) -> sdf::Path {
    sdf::Path::new(s).unwrap_or_else(|_| sdf::Path::abs_root())
}

impl Reader {
    pub fn new(stage: usd::Stage, root: PathBuf, time: f64) -> Self {
        Reader {
            stage,
            root,
            time,
            meters_per_unit: 0.01,
            resolver: ar::DefaultResolver::new(),
            worlds: HashMap::new(),
            warnings: Vec::new(),
            assets: crate::import::assets::AssetRoot::any(),
            met: ReaderLimits::default(),
        }
    }

    /// The layer holding the strongest opinion about a prim or property.
    pub fn layer_of(&self, at: &str) -> PathBuf {
        let p = path(at);
        let stack = if p.is_property_path() {
            self.stage.attribute(p.clone()).property_stack().ok()
        } else {
            self.stage.prim(p.clone()).prim_stack().ok()
        };
        stack
            .and_then(|s| s.into_iter().next())
            .map_or_else(|| self.root.clone(), |(layer, _)| PathBuf::from(layer))
    }

    /// `<layer>: <prim or property path>: message`.
    pub fn err(&self, at: &str, message: impl Into<String>) -> Error {
        Error::invalid(self.layer_of(at), at, message)
    }

    /// One warning line naming the layer and the prim.
    pub fn warn(&mut self, at: &str, message: impl std::fmt::Display) {
        let line = format!("{}: {at}: {message}", self.layer_of(at).display());
        if !self.warnings.contains(&line) {
            self.warnings.push(line);
        }
    }

    fn attr_path(&self, prim: &str, name: &str) -> Result<sdf::Path> {
        path(prim)
            .append_property(name)
            .map_err(|e| self.err(prim, format!("{name}: {e}")))
    }

    /// The composed value of `prim.name` at the render time (None: unauthored).
    pub fn value(&self, prim: &str, name: &str) -> Result<Option<Value>> {
        let p = self.attr_path(prim, name)?;
        self.stage
            .attribute(p.clone())
            .get_at::<Value>(usd::TimeCode::new(self.time))
            .map_err(|e| self.err(p.as_str(), format!("{e:#}")))
    }

    fn wrong(&self, prim: &str, name: &str, want: &str, v: &Value) -> Error {
        let kind: &'static str = v.into();
        self.err(
            &format!("{prim}.{name}"),
            format!("must be {want}, got a {kind} value"),
        )
    }

    pub fn f64(&self, prim: &str, name: &str) -> Result<Option<f64>> {
        Ok(match self.value(prim, name)? {
            None => None,
            Some(v) => Some(scalar(&v).ok_or_else(|| self.wrong(prim, name, "a number", &v))?),
        })
    }

    /// A number, finite: every murk coefficient and camera value is one.
    pub fn f32(&self, prim: &str, name: &str) -> Result<Option<f32>> {
        match self.f64(prim, name)? {
            Some(x) if !x.is_finite() => Err(self.err(
                &format!("{prim}.{name}"),
                format!("must be finite, got {x}"),
            )),
            x => Ok(x.map(|x| x as f32)),
        }
    }

    /// A 3-vector (float3, double3, color3f, point3f, ...), finite.
    pub fn vec3(&self, prim: &str, name: &str) -> Result<Option<[f32; 3]>> {
        let Some(v) = self.value(prim, name)? else {
            return Ok(None);
        };
        let a = vec3(&v).ok_or_else(|| self.wrong(prim, name, "a 3-vector", &v))?;
        if a.iter().any(|x| !x.is_finite()) {
            return Err(self.err(
                &format!("{prim}.{name}"),
                format!("must be finite, got {a:?}"),
            ));
        }
        Ok(Some(a.map(|x| x as f32)))
    }

    /// An RGB colour: a 3-vector, or one number for grey.
    pub fn rgb(&self, prim: &str, name: &str) -> Result<Option<[f32; 3]>> {
        if let Some(Value::Float(_) | Value::Double(_) | Value::Half(_) | Value::Int(_)) =
            self.value(prim, name)?
        {
            return Ok(self.f32(prim, name)?.map(|x| [x; 3]));
        }
        self.vec3(prim, name)
    }

    /// A token or string.
    pub fn token(&self, prim: &str, name: &str) -> Result<Option<String>> {
        Ok(match self.value(prim, name)? {
            None => None,
            Some(Value::Token(t)) => Some(t.as_str().to_string()),
            Some(Value::String(s)) => Some(s),
            Some(v) => return Err(self.wrong(prim, name, "a token", &v)),
        })
    }

    pub fn bool(&self, prim: &str, name: &str) -> Result<Option<bool>> {
        Ok(match self.value(prim, name)? {
            None => None,
            Some(Value::Bool(b)) => Some(b),
            Some(v) => Some(scalar(&v).ok_or_else(|| self.wrong(prim, name, "a bool", &v))? != 0.0),
        })
    }

    pub fn int(&self, prim: &str, name: &str) -> Result<Option<i64>> {
        Ok(match self.value(prim, name)? {
            None => None,
            Some(Value::Int(i)) => Some(i as i64),
            Some(Value::Int64(i)) => Some(i),
            Some(Value::Uint(i)) => Some(i as i64),
            Some(v) => return Err(self.wrong(prim, name, "an int", &v)),
        })
    }

    /// `int[]`.
    pub fn ints(&self, prim: &str, name: &str) -> Result<Option<Vec<i64>>> {
        Ok(match self.value(prim, name)? {
            None => None,
            Some(Value::IntVec(v)) => Some(v.into_iter().map(i64::from).collect()),
            Some(Value::Int64Vec(v)) => Some(v),
            Some(Value::UintVec(v)) => Some(v.into_iter().map(i64::from).collect()),
            Some(v) => return Err(self.wrong(prim, name, "an int[]", &v)),
        })
    }

    /// `point3f[]`, `normal3f[]`, `color3f[]`, ... as f32 triples, finite.
    pub fn vec3s(&self, prim: &str, name: &str) -> Result<Option<Vec<[f32; 3]>>> {
        let out: Vec<[f32; 3]> = match self.value(prim, name)? {
            None => return Ok(None),
            Some(Value::Vec3fVec(v)) => v.into_iter().map(|p| [p.x, p.y, p.z]).collect(),
            Some(Value::Vec3dVec(v)) => v
                .into_iter()
                .map(|p| [p.x as f32, p.y as f32, p.z as f32])
                .collect(),
            Some(Value::Vec3hVec(v)) => v
                .into_iter()
                .map(|p| [p.x.to_f32(), p.y.to_f32(), p.z.to_f32()])
                .collect(),
            Some(v) => return Err(self.wrong(prim, name, "a 3-vector array", &v)),
        };
        if let Some(i) = out.iter().position(|p| p.iter().any(|x| !x.is_finite())) {
            return Err(self.err(
                &format!("{prim}.{name}"),
                format!("element {i} is not finite: {:?}", out[i]),
            ));
        }
        Ok(Some(out))
    }

    /// A metadata field of attribute `prim.name` (`interpolation`, ...).
    pub fn metadata(&self, prim: &str, name: &str, key: &str) -> Result<Option<Value>> {
        let p = self.attr_path(prim, name)?;
        self.stage
            .attribute(p.clone())
            .get_metadata::<Value>(key)
            .map_err(|e| self.err(p.as_str(), format!("{key}: {e:#}")))
    }

    /// The targets of relationship `prim.name`.
    pub fn targets(&self, prim: &str, name: &str) -> Result<Vec<String>> {
        let p = self.attr_path(prim, name)?;
        let t = self
            .stage
            .relationship(p.clone())
            .targets()
            .map_err(|e| self.err(p.as_str(), format!("{e:#}")))?;
        Ok(t.iter().map(|t| t.as_str().to_string()).collect())
    }

    /// The source of an attribute connection (`outputs:surface.connect`).
    pub fn connection(&self, prim: &str, name: &str) -> Result<Option<String>> {
        let p = self.attr_path(prim, name)?;
        let c = self
            .stage
            .attribute(p.clone())
            .connections()
            .map_err(|e| self.err(p.as_str(), format!("{e:#}")))?;
        Ok(c.first().map(|t| t.as_str().to_string()))
    }

    pub fn type_name(&self, prim: &str) -> Result<String> {
        let t = self
            .stage
            .prim(path(prim))
            .type_name()
            .map_err(|e| self.err(prim, format!("{e:#}")))?;
        Ok(t.map(|t| t.as_str().to_string()).unwrap_or_default())
    }

    pub fn api_schemas(&self, prim: &str) -> Result<Vec<String>> {
        let a = self
            .stage
            .prim(path(prim))
            .api_schemas()
            .map_err(|e| self.err(prim, format!("{e:#}")))?;
        Ok(a.iter().map(|t| t.as_str().to_string()).collect())
    }

    pub fn property_names(&self, prim: &str) -> Result<Vec<String>> {
        let a = self
            .stage
            .prim(path(prim))
            .property_names()
            .map_err(|e| self.err(prim, format!("{e:#}")))?;
        Ok(a.iter().map(|t| t.as_str().to_string()).collect())
    }

    /// Prim → world at the render time, as a column-vector matrix (glam's
    /// convention; USD's row-vector matrix transposed). The parent chain is
    /// composed here: openusd 0.6 offers only local-to-parent matrices.
    pub fn world(&mut self, prim: &str) -> Result<DMat4> {
        if let Some(m) = self.worlds.get(prim) {
            return Ok(*m);
        }
        let p = path(prim);
        if p == sdf::Path::abs_root() {
            return Ok(DMat4::IDENTITY);
        }
        let (local, resets) = self.local(prim)?;
        let m = match p.parent() {
            Some(parent) if !resets => {
                let up = self.world(parent.as_str())?;
                self.met.parent_transform |= up != DMat4::IDENTITY;
                up * local
            }
            _ => local,
        };
        if !m.is_finite() {
            return Err(self.err(prim, "its transform is not finite"));
        }
        self.worlds.insert(prim.to_string(), m);
        Ok(m)
    }

    /// `world` at time code `time` rather than the render time (a moving
    /// prim's shutter samples); the render time's cache is kept.
    pub fn world_at(&mut self, prim: &str, time: f64) -> Result<DMat4> {
        let saved = (self.time, std::mem::take(&mut self.worlds));
        self.time = time;
        let m = self.world(prim);
        (self.time, self.worlds) = saved;
        m
    }

    /// The time codes strictly inside (`open`, `close`) at which an
    /// `xformOp:*` of `prim` or of an ancestor has a time sample, sorted:
    /// where a moving transform's keys must be taken besides the shutter's
    /// ends.
    pub fn xform_times_within(&self, prim: &str, open: f64, close: f64) -> Vec<f64> {
        let mut times = Vec::new();
        let mut p = Some(path(prim));
        while let Some(at) = p.filter(|q| *q != sdf::Path::abs_root()) {
            for a in self.stage.prim(at.clone()).attributes().unwrap_or_default() {
                if !a.path().as_str().contains(".xformOp:") {
                    continue;
                }
                let inside = a.time_sample_times().unwrap_or_default();
                times.extend(inside.into_iter().filter(|t| *t > open && *t < close));
            }
            p = at.parent();
        }
        times.sort_by(f64::total_cmp);
        times.dedup();
        times
    }

    /// The time codes strictly inside (`open`, `close`) at which one of
    /// `names` of `prim` has a time sample, sorted.
    pub fn attr_times_within(
        &self,
        prim: &str,
        names: &[&str],
        open: f64,
        close: f64,
    ) -> Result<Vec<f64>> {
        let mut times = Vec::new();
        for n in names {
            let a = self.stage.attribute(self.attr_path(prim, n)?);
            let inside = a.time_sample_times().unwrap_or_default();
            times.extend(inside.into_iter().filter(|t| *t > open && *t < close));
        }
        times.sort_by(f64::total_cmp);
        times.dedup();
        Ok(times)
    }

    /// Over the shutter [`open`, `close`] (time codes from the frame), the
    /// prim → world matrices at its ends and at the xformOp time samples
    /// between them, as (time from the frame, matrix): a moving prim's
    /// keys, as pbrt samples a moving transform at its keys. Empty over a
    /// closed shutter or when every matrix equals `at_frame` (still).
    pub fn motion_samples(
        &mut self,
        prim: &str,
        [open, close]: [f32; 2],
        at_frame: DMat4,
    ) -> Result<Vec<(f64, DMat4)>> {
        let (open, close) = (open as f64, close as f64);
        if open.is_nan() || close.is_nan() || close <= open {
            return Ok(Vec::new());
        }
        let frame = self.time;
        let inner = self.xform_times_within(prim, frame + open, frame + close);
        let mut out = Vec::with_capacity(inner.len() + 2);
        for t in std::iter::once(frame + open)
            .chain(inner)
            .chain(std::iter::once(frame + close))
        {
            out.push((t - frame, self.world_at(prim, t)?));
        }
        if out.iter().all(|(_, m)| *m == at_frame) {
            out.clear();
        }
        Ok(out)
    }

    /// Prim → parent at the render time (column-vector), and whether the
    /// prim resets the transform stack (`!resetXformStack!`).
    pub fn local(&self, prim: &str) -> Result<(DMat4, bool)> {
        let x = AnyXformable(self.stage.prim(path(prim)));
        let local = x
            .local_to_parent_transform(usd::TimeCode::new(self.time))
            .map_err(|e| self.err(prim, format!("xformOpOrder: {e:#}")))?;
        let resets = x
            .resets_xform_stack()
            .map_err(|e| self.err(prim, format!("xformOpOrder: {e:#}")))?;
        // USD's row-major, row-vector matrix read as columns is glam's.
        Ok((DMat4::from_cols_array(&local.0), resets))
    }

    /// An asset-valued attribute at the render time, resolved: openusd's own
    /// resolution when it gives one, else (time samples, openusd 0.6) the
    /// authored path anchored to the layer whose opinion supplied the value.
    pub fn asset(&mut self, prim: &str, name: &str) -> Result<Option<Asset>> {
        let p = self.attr_path(prim, name)?;
        let at = p.as_str().to_string();
        let a = match self.value(prim, name)? {
            None => return Ok(None),
            Some(Value::AssetPath(a)) => a,
            Some(v) => return Err(self.wrong(prim, name, "an asset path", &v)),
        };
        let attr = self.stage.attribute(p.clone());
        let time_sampled = attr.num_time_samples().unwrap_or(0) > 0;
        let layer = self.authoring_layer(&attr, time_sampled);
        let authored = a.asset_path().to_string();
        if authored.is_empty() {
            return Err(self.err(&at, "is an empty asset path"));
        }
        let resolved = match a.resolved_path().filter(|r| !r.is_empty()) {
            Some(r) => r.to_string(),
            None => {
                self.met.sampled_asset |= time_sampled;
                let anchor = ar::ResolvedPath::new(&layer);
                let id = self.resolver.create_identifier(&authored, Some(&anchor));
                match self.resolver.resolve(&id) {
                    Some(r) => r.to_string_lossy().into_owned(),
                    None => {
                        return Err(Error::invalid(
                            &layer,
                            at,
                            format!("@{authored}@ not found (looked for {id})"),
                        ))
                    }
                }
            }
        };
        // Inside the asset root, a regular file (a packaged `pkg.usdz[inner]`
        // is checked by its package).
        let file = resolved.split('[').next().unwrap_or(&resolved);
        self.assets
            .resolve(Path::new(""), Path::new(file), Path::new(&layer), &at)?;
        Ok(Some(Asset {
            authored,
            resolved,
            layer,
            time_sampled,
        }))
    }

    /// The layer of the strongest site with a default (or time samples).
    fn authoring_layer(&self, attr: &usd::Attribute, time_sampled: bool) -> String {
        let root = self.root.to_string_lossy().into_owned();
        let Ok(stack) = attr.property_stack() else {
            return root;
        };
        for (id, spec_path) in &stack {
            let Some(layer) = self.stage.layer(id) else {
                continue;
            };
            let Some(spec) = layer.attribute(spec_path.clone()) else {
                continue;
            };
            let has = if time_sampled {
                spec.time_samples().is_some_and(|s| !s.is_empty())
            } else {
                spec.default().is_some()
            };
            if has {
                return id.clone();
            }
        }
        stack.into_iter().next().map_or(root, |(id, _)| id)
    }

    /// The bytes of a resolved asset (a file, or a file inside a .usdz).
    pub fn read_asset(&self, at: &str, a: &Asset) -> Result<Vec<u8>> {
        let fail = |e: std::io::Error| {
            Error::invalid(
                &a.layer,
                at,
                format!("@{}@ ({}): {e}", a.authored, a.resolved),
            )
        };
        let mut f = self
            .resolver
            .open_asset(&ar::ResolvedPath::new(&a.resolved))
            .map_err(fail)?;
        f.read_all().map_err(fail)
    }
}

impl Reader {
    /// The bytes of a loaded layer (for the scene hash).
    pub fn layer_bytes(&self, id: &str) -> Result<Vec<u8>> {
        let fail = |e: std::io::Error| Error::io(id, e);
        let mut f = self
            .resolver
            .open_asset(&ar::ResolvedPath::new(id))
            .map_err(fail)?;
        f.read_all().map_err(fail)
    }
}

pub fn scalar(v: &Value) -> Option<f64> {
    Some(match v {
        Value::Float(x) => *x as f64,
        Value::Double(x) => *x,
        Value::Half(x) => x.to_f64(),
        Value::Int(x) => *x as f64,
        Value::Int64(x) => *x as f64,
        Value::Uint(x) => *x as f64,
        _ => return None,
    })
}

pub fn vec3(v: &Value) -> Option<[f64; 3]> {
    Some(match v {
        Value::Vec3f(a) => [a.x as f64, a.y as f64, a.z as f64],
        Value::Vec3d(a) => [a.x, a.y, a.z],
        Value::Vec3h(a) => [a.x.to_f64(), a.y.to_f64(), a.z.to_f64()],
        Value::Vec3i(a) => [a.x as f64, a.y as f64, a.z as f64],
        _ => return None,
    })
}
