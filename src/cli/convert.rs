//! `murk convert IN OUT`: the command line of `app::convert`, which does
//! the conversion (also the Python API's `murk.convert`).

pub use crate::app::convert::ConvertArgs;

use crate::app::convert::convert;
use crate::error::Result;

pub fn run(a: ConvertArgs) -> Result<i32> {
    let (msg, warnings) = convert(&a)?;
    for w in &warnings {
        super::log::warning(w);
    }
    super::log::result_line(&msg)?;
    Ok(0)
}
