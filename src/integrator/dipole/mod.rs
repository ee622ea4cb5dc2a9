//! Dipole subsurface integrator: pre-pass and shading.
