"""Ray-free numerics: CR3BP dynamics, propagation, periodic orbits, target sets, ACT, samplers, screening."""
