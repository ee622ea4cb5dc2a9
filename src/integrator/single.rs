//! Single-scattering integrator.
