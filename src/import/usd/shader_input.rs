//! Connected volume-shader inputs that murk evaluates: the field reads that
//! Houdini, Karma and MaterialX authors wire into a VDF's coefficients.
//! murk's volume is coefficient × density grid, so it follows a chain that
//! ends in a field read, times constants:
//! - a field read: MaterialX `ND_geompropvalue_*` (its `geomprop` names the
//!   field) and Storm's `UsdPrimvarReader_*` (`varname`);
//! - `ND_convert_*` (a float read as a colour or vector) and `ND_dot_*`
//!   (MaterialX's pass-through; one whose note is a Karma `ray:` import is
//!   not evaluated);
//! - `ND_multiply_*`, when at most one side reads a field;
//! - Material and NodeGraph interface inputs and NodeGraph outputs.
//!
//! Node names and defaults are MaterialX's standard library
//! ("MaterialX Specification", docs/references.md#specifications-and-formats).

use super::read::Reader;
use crate::error::Result;

/// What an input evaluates to.
#[derive(Clone, Debug, PartialEq)]
pub enum Eval {
    /// Unauthored and unconnected: the shader's own default applies.
    Default,
    Constant([f32; 3]),
    /// `scale` × the grid named `field` (a field binding or grid name).
    Field {
        field: String,
        scale: [f32; 3],
    },
    /// A connection murk does not evaluate, described for the warning.
    Opaque(String),
}

/// Deeper chains than this are not a field read (and end a cycle).
const MAX_DEPTH: usize = 16;

/// `prim.inputs:name`, followed through its connections.
pub fn eval(r: &Reader, prim: &str, name: &str) -> Result<Eval> {
    attr(r, prim, &format!("inputs:{name}"), 0)
}

fn attr(r: &Reader, prim: &str, attr_name: &str, depth: usize) -> Result<Eval> {
    if depth > MAX_DEPTH {
        return Ok(Eval::Opaque(format!(
            "a connection chain deeper than {MAX_DEPTH} through {prim}"
        )));
    }
    let Some(src) = r.connection(prim, attr_name)? else {
        return Ok(match r.rgb(prim, attr_name)? {
            Some(c) => Eval::Constant(c),
            None => Eval::Default,
        });
    };
    let (sprim, sprop) = src.split_once('.').unwrap_or((&src, ""));
    match r.type_name(sprim)?.as_str() {
        // An interface input, or a NodeGraph's output.
        "Material" | "NodeGraph" => attr(r, sprim, sprop, depth + 1),
        "Shader" => node(r, sprim, depth),
        "" => Ok(Eval::Opaque(format!("{src}, which does not exist"))),
        t => Ok(Eval::Opaque(format!("{src}, a {t}"))),
    }
}

/// The output of shader `prim` (every node murk reads has one output).
fn node(r: &Reader, prim: &str, depth: usize) -> Result<Eval> {
    let id = r.token(prim, "info:id")?.unwrap_or_default();
    let input = |n: &str| attr(r, prim, &format!("inputs:{n}"), depth + 1);
    let field = |n: &str| -> Result<Eval> {
        Ok(match r.token(prim, &format!("inputs:{n}"))? {
            Some(f) if !f.is_empty() => Eval::Field {
                field: f,
                scale: [1.0; 3],
            },
            _ => Eval::Opaque(format!("{prim} ({id}) names no {n}")),
        })
    };
    if id.starts_with("ND_geompropvalue_") {
        return field("geomprop");
    }
    if id.starts_with("UsdPrimvarReader_") {
        return field("varname");
    }
    if id.starts_with("ND_convert_") {
        return input("in");
    }
    if id.starts_with("ND_dot_") {
        let note = r.token(prim, "inputs:note")?.unwrap_or_default();
        if note.starts_with("ray:") {
            return Ok(Eval::Opaque(format!("{prim}, a Karma ray import ({note})")));
        }
        return input("in");
    }
    if id.starts_with("ND_multiply_") {
        // MaterialX's defaults: in1 0, in2 1.
        let side = |e: Eval, d: f32| match e {
            Eval::Default => Eval::Constant([d; 3]),
            e => e,
        };
        return Ok(multiply(side(input("in1")?, 0.0), side(input("in2")?, 1.0)));
    }
    Ok(Eval::Opaque(format!("{prim} ({id:?})")))
}

fn multiply(a: Eval, b: Eval) -> Eval {
    let mul = |x: [f32; 3], y: [f32; 3]| [x[0] * y[0], x[1] * y[1], x[2] * y[2]];
    match (a, b) {
        (Eval::Constant(x), Eval::Constant(y)) => Eval::Constant(mul(x, y)),
        (Eval::Field { field, scale }, Eval::Constant(k))
        | (Eval::Constant(k), Eval::Field { field, scale }) => Eval::Field {
            field,
            scale: mul(scale, k),
        },
        (Eval::Field { field: f, .. }, Eval::Field { field: g, .. }) => {
            Eval::Opaque(format!("a product of two fields ({f} × {g})"))
        }
        (o @ Eval::Opaque(_), _) | (_, o @ Eval::Opaque(_)) => o,
        // Unreachable: both sides had their defaults filled in.
        (Eval::Default, _) | (_, Eval::Default) => Eval::Default,
    }
}
