//! Volume integrators: functions from a camera ray and a sampler to an `AovSample`.

pub mod dipole;
pub mod emission;
pub mod single;
