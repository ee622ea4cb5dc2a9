//! Emission-only integrator.
